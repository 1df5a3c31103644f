// The path tracer of pathtrace.h. Embree 3 finds the closest surface along a ray and answers
// shadow rays; everything else (sampling, weights, sums) is double precision here.
#include "reference/pathtrace.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "bspray/embree_rays.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/random.h"
#include "light/light.h"

namespace baker {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr uint64_t kChunk = 1024;  // paths summed together, in a fixed order

// A unit vector about n with density cos / pi (Malley's method: a uniform disc point lifted).
glm::dvec3 cosineDirection(const glm::dvec3& n, double u1, double u2) {
  const glm::dvec3 t = glm::normalize(std::abs(n.x) < 0.6 ? glm::cross(n, glm::dvec3(1, 0, 0))
                                                          : glm::cross(n, glm::dvec3(0, 1, 0)));
  const glm::dvec3 b = glm::cross(n, t);
  const double r = std::sqrt(u1), phi = 2.0 * kPi * u2;
  const double x = r * std::cos(phi), y = r * std::sin(phi);
  return x * t + y * b + std::sqrt(std::max(0.0, 1.0 - u1)) * n;
}

// A point uniform by area over triangles with cumulative areas `cdf` (weights, any scale):
// the triangle and its barycentric (u, v).
uint32_t sampleTriangle(const std::vector<double>& cdf, const std::vector<uint32_t>& tris, Rng& rng,
                        double* u, double* v) {
  const double pick = rng.next() * cdf.back();
  const size_t i = std::min<size_t>(
      size_t(std::upper_bound(cdf.begin(), cdf.end(), pick) - cdf.begin()), tris.size() - 1);
  *u = rng.next();
  *v = rng.next();
  if (*u + *v > 1.0) {
    *u = 1.0 - *u;
    *v = 1.0 - *v;
  }
  return tris[i];
}

double maxComponent(const glm::dvec3& v) { return std::max({v.x, v.y, v.z}); }
double meanComponent(const glm::dvec3& v) { return (v.x + v.y + v.z) / 3.0; }

struct Sums {
  glm::dvec3 h{0.0}, h2{0.0}, b{0.0}, b2{0.0}, e{0.0}, rho{0.0};
  uint64_t n = 0, rays = 0;
  void add(const Sums& o) {
    h += o.h;
    h2 += o.h2;
    b += o.b;
    b2 += o.b2;
    e += o.e;
    rho += o.rho;
    n += o.n;
    rays += o.rays;
  }
};

// Mean and standard error of the mean from a sum and a sum of squares of n samples.
Estimate estimate(const glm::dvec3& sum, const glm::dvec3& sum2, uint64_t n) {
  Estimate e;
  if (n == 0) return e;
  e.mean = sum / double(n);
  if (n > 1) {
    const glm::dvec3 var =
        glm::max(sum2 / double(n) - e.mean * e.mean, glm::dvec3(0.0)) * (double(n) / double(n - 1));
    e.stderr_ = glm::sqrt(var / double(n));
  }
  return e;
}

}  // namespace

struct PathTracer::Impl {
  const Level& level;
  double maxReflectance;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  glm::dvec3 centre{0.0};
  double offset = 0.0, far = 0.0;
  // Per level triangle.
  std::vector<glm::dvec3> p0, e1, e2, normal;
  std::vector<double> area;
  // Emitting triangles, sampled by area times mean emission factor: cumulative weights.
  std::vector<uint32_t> emitters;
  std::vector<double> emitterCdf;
  std::vector<double> emitterWeight;  // per level triangle: its weight (0 if it does not emit)
  double emitterTotal = 0.0;
  // Per node: its triangles and their cumulative area.
  std::vector<std::vector<uint32_t>> nodeTriangles;
  std::vector<std::vector<double>> nodeCdf;

  Impl(const Level& l, double maxRho) : level(l), maxReflectance(maxRho) {}
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  void build();

  const Material& material(uint32_t t) const { return level.materials[level.triangleMaterial[t]]; }

  glm::dvec2 uvAt(uint32_t t, uint32_t set, double u, double v) const {
    const std::vector<glm::dvec2>& uv = level.cornerUV[set];
    if (uv.empty()) return glm::dvec2(0.0);
    return (1.0 - u - v) * uv[3 * t] + u * uv[3 * t + 1] + v * uv[3 * t + 2];
  }
  glm::dvec3 textured(uint32_t t, const glm::dvec3& factor, const TextureRef& ref, double u,
                      double v) const {
    if (ref.texture == kInvalidId) return factor;
    return factor * sampleTexture(level.textures[ref.texture], uvAt(t, ref.texCoord, u, v));
  }
  glm::dvec3 reflectanceAt(uint32_t t, double u, double v) const {
    const Material& m = material(t);
    return glm::min(textured(t, m.reflectance, m.reflectanceTexture, u, v),
                    glm::dvec3(maxReflectance));
  }
  glm::dvec3 emissionAt(uint32_t t, double u, double v) const {
    const Material& m = material(t);
    return textured(t, m.emission, m.emissionTexture, u, v);
  }

  struct Hit {
    bool found = false;
    uint32_t tri = 0;
    double t = 0.0, u = 0.0, v = 0.0;
  };
  Hit closest(const glm::dvec3& o, const glm::dvec3& d) const {
    const RTCRayHit rh = embreeClosest(scene, o, centre, d, float(offset));
    Hit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
    h.found = true;
    h.tri = rh.hit.primID;
    h.t = rh.ray.tfar;
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    return h;
  }
  // Something strictly between o and o + dist d (ends pulled in by the offset).
  bool occluded(const glm::dvec3& o, const glm::dvec3& d, double dist) const {
    if (dist <= 2.0 * offset) return false;
    return embreeOccluded(scene, o, centre, d, float(offset), float(dist - offset));
  }

  glm::dvec3 pointOn(uint32_t t, double u, double v) const { return p0[t] + u * e1[t] + v * e2[t]; }

  // Direct light at p (normal n) from every punctual light, with visibility.
  glm::dvec3 punctualAt(const glm::dvec3& p, const glm::dvec3& n, uint64_t* rays) const;
  // One estimate of H at x with normal n (see pathtrace.h).
  glm::dvec3 irradiance(const glm::dvec3& x, const glm::dvec3& n, Rng& rng, uint64_t* rays) const;
};

void PathTracer::Impl::build() {
  device = rtcNewDevice("verbose=0");
  if (!device) throw ComputeError(level.path, "Embree could not create a device");
  scene = rtcNewScene(device);
  // Watertight: a ray through the shared edge of two triangles hits one of them, never slips
  // between (a path that escaped a closed room there would take its light with it).
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  const size_t n = level.triangleCount();
  centre = 0.5 * (level.boundsMin + level.boundsMax);
  offset = eps::kRayOffsetRelative * level.size();
  far = 2.0 * level.size() + 1.0;
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* vb =
      static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                  3 * sizeof(float), std::max<size_t>(3, 3 * n)));
  uint32_t* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), std::max<size_t>(1, n)));
  std::fill(vb, vb + 9, 0.0f);
  std::fill(ib, ib + 3, 0u);
  p0.resize(n);
  e1.resize(n);
  e2.resize(n);
  normal.resize(n);
  area.resize(n);
  emitterWeight.assign(n, 0.0);
  nodeTriangles.assign(level.nodes.size(), {});
  nodeCdf.assign(level.nodes.size(), {});
  for (size_t t = 0; t < n; ++t) {
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 r = level.cornerPosition[3 * t + k] - centre;
      vb[9 * t + 3 * k] = float(r.x);
      vb[9 * t + 3 * k + 1] = float(r.y);
      vb[9 * t + 3 * k + 2] = float(r.z);
      ib[3 * t + k] = uint32_t(3 * t + k);
    }
    p0[t] = level.cornerPosition[3 * t];
    e1[t] = level.cornerPosition[3 * t + 1] - p0[t];
    e2[t] = level.cornerPosition[3 * t + 2] - p0[t];
    const glm::dvec3 c = glm::cross(e1[t], e2[t]);
    const double twice = glm::length(c);
    area[t] = 0.5 * twice;
    normal[t] = twice > 0.0 ? c / twice : glm::dvec3(0.0);
    const Material& m = material(uint32_t(t));
    const double sides = m.doubleSided ? 2.0 : 1.0;
    const double w = area[t] * sides * meanComponent(m.emission);
    if (w > 0.0) {
      emitters.push_back(uint32_t(t));
      emitterTotal += w;
      emitterCdf.push_back(emitterTotal);
      emitterWeight[t] = w;
    }
    const NodeId node = level.triangleNode[t];
    if (node < nodeTriangles.size() && area[t] > 0.0) {
      nodeTriangles[node].push_back(uint32_t(t));
      const double prev = nodeCdf[node].empty() ? 0.0 : nodeCdf[node].back();
      nodeCdf[node].push_back(prev + area[t] * sides);
    }
  }
  rtcCommitGeometry(g);
  rtcAttachGeometry(scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(scene);
}

glm::dvec3 PathTracer::Impl::punctualAt(const glm::dvec3& p, const glm::dvec3& n,
                                        uint64_t* rays) const {
  glm::dvec3 sum(0.0);
  for (const PunctualLight& l : level.lights) {
    glm::dvec3 dir(0.0);
    double dist = 0.0;
    glm::dvec3 e(0.0);
    if (l.throughSky) {  // a Quake sun (light/sun.cpp): no falloff, its angle factor, sky only
      dir = -l.direction;
      const double c = glm::dot(n, dir);
      if (c <= 0.0) continue;
      ++*rays;
      const Hit h = closest(p, dir);
      if (!h.found || !material(h.tri).sky) continue;
      sum += l.intensity * l.color * ((1.0 - l.angleScale) + l.angleScale * c);
      continue;
    }
    e = punctualIrradiance(l, p, n, &dir, &dist);
    if (e == glm::dvec3(0.0)) continue;
    ++*rays;
    if (!occluded(p, dir, std::isfinite(dist) ? dist : far)) sum += e;
  }
  return sum;
}

glm::dvec3 PathTracer::Impl::irradiance(const glm::dvec3& x, const glm::dvec3& nx, Rng& rng,
                                        uint64_t* rays) const {
  glm::dvec3 total(0.0);
  glm::dvec3 beta(1.0);  // path throughput so far
  glm::dvec3 f(1.0);     // the vertex's "BRDF": 1 at x (H = integral of L cos), rho / pi after
  glm::dvec3 p = x, n = nx;
  for (;;) {
    // Next-event estimation: punctual lights (delta: no MIS), then one emitter point.
    total += beta * f * punctualAt(p, n, rays);
    if (emitterTotal > 0.0) {
      double u = 0.0, v = 0.0;
      const uint32_t t = sampleTriangle(emitterCdf, emitters, rng, &u, &v);
      const glm::dvec3 y = pointOn(t, u, v);
      const glm::dvec3 w = y - p;
      const double d2 = glm::dot(w, w), d = std::sqrt(d2);
      const glm::dvec3 dir = w / d;
      const double cosP = glm::dot(n, dir);
      double cosL = -glm::dot(normal[t], dir);
      if (material(t).doubleSided) cosL = std::abs(cosL);
      if (cosP > 0.0 && cosL > 0.0 && d > 0.0) {
        ++*rays;
        if (!occluded(p, dir, d)) {
          // Per unit area of the triangle: a doubleSided one is picked for both its sides, but
          // a receiver sees one of them at a time.
          const double pdfA = emitterWeight[t] / (emitterTotal * area[t]);
          const double pdfW = pdfA * d2 / cosL;
          const double pdfB = cosP / kPi;
          const double wL = pdfW * pdfW / (pdfW * pdfW + pdfB * pdfB);
          total += beta * f * (emissionAt(t, u, v) / kPi) * (cosP / pdfW) * wL;
        }
      }
    }
    // Continue by cosine sampling: weight f cos / (cos / pi) = f pi.
    const glm::dvec3 dir = cosineDirection(n, rng.next(), rng.next());
    beta *= f * kPi;
    ++*rays;
    const Hit h = closest(p, dir);
    if (!h.found) break;  // leaves the level: nothing comes from outside
    const uint32_t t = h.tri;
    const Material& m = material(t);
    const bool front = glm::dot(normal[t], dir) < 0.0;
    if (!front && !m.doubleSided) break;  // a black back absorbs
    const glm::dvec3 nh = front ? normal[t] : -normal[t];
    if (emitterWeight[t] > 0.0) {
      const double cosL = -glm::dot(nh, dir);
      const double pdfW = emitterWeight[t] / (emitterTotal * area[t]) * h.t * h.t / cosL;
      const double pdfB = glm::dot(n, dir) / kPi;
      const double wB = pdfB * pdfB / (pdfB * pdfB + pdfW * pdfW);
      total += beta * (emissionAt(t, h.u, h.v) / kPi) * wB;
    }
    const glm::dvec3 rho = reflectanceAt(t, h.u, h.v);
    // Russian roulette with survival = the largest reflectance: beta rho / q keeps a grey
    // path's weight constant (an analog walk), and it is unbiased for any rho.
    const double q = maxComponent(rho);
    if (!(q > 0.0) || rng.next() >= q) break;
    f = rho / (kPi * q);
    p = pointOn(t, h.u, h.v);
    n = nh;
  }
  return total;
}

PathTracer::PathTracer(const Level& level, double maxReflectance)
    : impl_(std::make_unique<Impl>(level, maxReflectance)) {
  impl_->build();
}

PathTracer::~PathTracer() = default;

namespace {

// Per node, the sums of its samples [first, last) in chunks of kChunk, reduced in chunk order.
template <class Impl>
std::vector<Sums> nodeSums(const Impl& I, const std::vector<uint64_t>& first,
                           const std::vector<uint64_t>& last, uint64_t seed, unsigned threads,
                           const ProgressFn& progress) {
  const size_t nodes = first.size();
  struct Job {
    size_t node;
    uint64_t begin, end;
  };
  std::vector<Job> jobs;
  for (size_t node = 0; node < nodes; ++node)
    if (!I.nodeTriangles[node].empty())
      for (uint64_t k = first[node]; k < last[node]; k += kChunk)
        jobs.push_back({node, k, std::min(last[node], k + kChunk)});
  std::vector<Sums> chunks(jobs.size());
  parallelFor(
      jobs.size(), threads,
      [&](size_t c, unsigned) {
        const Job& job = jobs[c];
        const std::vector<uint32_t>& tris = I.nodeTriangles[job.node];
        const std::vector<double>& cdf = I.nodeCdf[job.node];
        Sums s;
        for (uint64_t k = job.begin; k < job.end; ++k) {
          Rng rng(seed, 1 + job.node, k);
          double u = 0.0, v = 0.0;
          const uint32_t t = sampleTriangle(cdf, tris, rng, &u, &v);
          // A doubleSided triangle is two surfaces: either side, by a coin.
          const bool back = I.material(t).doubleSided && rng.next() < 0.5;
          const glm::dvec3 n = back ? -I.normal[t] : I.normal[t];
          const glm::dvec3 H = I.irradiance(I.pointOn(t, u, v), n, rng, &s.rays);
          const glm::dvec3 rho = I.reflectanceAt(t, u, v), E = I.emissionAt(t, u, v);
          const glm::dvec3 B = E + rho * H;
          s.h += H;
          s.h2 += H * H;
          s.b += B;
          s.b2 += B * B;
          s.e += E;
          s.rho += rho;
          ++s.n;
        }
        chunks[c] = s;
      },
      progress);
  std::vector<Sums> out(nodes);
  for (size_t c = 0; c < jobs.size(); ++c) out[jobs[c].node].add(chunks[c]);
  return out;
}

// The largest relative standard error of a node's B over its channels (of H where B is 0).
double relativeError(const Sums& s) {
  const Estimate b = estimate(s.b, s.b2, s.n), h = estimate(s.h, s.h2, s.n);
  double worst = 0.0;
  for (int c = 0; c < 3; ++c) {
    if (b.mean[c] > 0.0)
      worst = std::max(worst, b.stderr_[c] / b.mean[c]);
    else if (h.mean[c] > 0.0)
      worst = std::max(worst, h.stderr_[c] / h.mean[c]);
  }
  return worst;
}

}  // namespace

ReferenceResult resultOf(const PathTracer::Impl& I, const std::vector<Sums>& sums) {
  ReferenceResult r;
  r.nodes.resize(sums.size());
  for (size_t node = 0; node < sums.size(); ++node) {
    const Sums& s = sums[node];
    NodeReference& out = r.nodes[node];
    out.area = I.nodeCdf[node].empty() ? 0.0 : I.nodeCdf[node].back();
    out.samples = s.n;
    if (s.n) {
      out.emission = s.e / double(s.n);
      out.reflectance = s.rho / double(s.n);
    }
    out.irradiance = estimate(s.h, s.h2, s.n);
    out.radiosity = estimate(s.b, s.b2, s.n);
    r.paths += s.n;
    r.rays += s.rays;
  }
  return r;
}

ReferenceResult PathTracer::traceNodes(uint64_t samples, uint64_t seed, unsigned threads,
                                       const ProgressFn& progress) const {
  const size_t nodes = impl_->nodeTriangles.size();
  return resultOf(*impl_, nodeSums(*impl_, std::vector<uint64_t>(nodes, 0),
                                   std::vector<uint64_t>(nodes, samples), seed, threads, progress));
}

ReferenceResult PathTracer::traceNodesTo(double relativeStderr, uint64_t pilot, uint64_t cap,
                                         uint64_t seed, unsigned threads,
                                         const ProgressFn& progress) const {
  const size_t nodes = impl_->nodeTriangles.size();
  const std::vector<uint64_t> zero(nodes, 0), first(nodes, pilot);
  std::vector<Sums> sums = nodeSums(*impl_, zero, first, seed, threads, {});
  // The standard error falls as 1 / sqrt(n): n = pilot (e / target)^2 paths reach the target.
  std::vector<uint64_t> last(nodes, pilot);
  for (size_t node = 0; node < nodes; ++node) {
    const double e = relativeError(sums[node]);
    const double need = double(pilot) * (e / relativeStderr) * (e / relativeStderr);
    last[node] = uint64_t(std::clamp(std::ceil(need * 1.05), double(pilot), double(cap)));
  }
  const std::vector<Sums> more = nodeSums(*impl_, first, last, seed, threads, progress);
  for (size_t node = 0; node < nodes; ++node) sums[node].add(more[node]);
  return resultOf(*impl_, sums);
}

std::vector<Estimate> PathTracer::tracePoints(const std::vector<ReferencePoint>& points,
                                              uint64_t samples, uint64_t seed, unsigned threads,
                                              const ProgressFn& progress) const {
  const Impl& I = *impl_;
  std::vector<Estimate> out(points.size());
  parallelFor(
      points.size(), threads,
      [&](size_t i, unsigned) {
        Sums s;
        for (uint64_t k = 0; k < samples; ++k) {
          Rng rng(seed, ~uint64_t(i), k);  // streams apart from the nodes' (1 + node)
          const glm::dvec3 H = I.irradiance(points[i].position, points[i].normal, rng, &s.rays);
          s.h += H;
          s.h2 += H * H;
          ++s.n;
        }
        out[i] = estimate(s.h, s.h2, s.n);
      },
      progress);
  return out;
}

Estimate PathTracer::traceArea(const std::function<bool(double, double, glm::dvec3*)>& pointAt,
                               const glm::dvec3& n, uint64_t samples, uint64_t seed,
                               uint64_t stream, uint64_t* rays) const {
  Sums s;
  for (uint64_t k = 0; k < samples; ++k) {
    Rng rng(seed, stream, k);
    glm::dvec3 x(0.0);
    bool inside = false;
    for (int attempt = 0; attempt < 64 && !inside; ++attempt) {
      const double u1 = rng.next(), u2 = rng.next();
      inside = pointAt(u1, u2, &x);
    }
    if (!inside) continue;
    const glm::dvec3 H = impl_->irradiance(x, n, rng, &s.rays);
    s.h += H;
    s.h2 += H * H;
    ++s.n;
  }
  *rays += s.rays;
  return estimate(s.h, s.h2, s.n);
}

}  // namespace baker
