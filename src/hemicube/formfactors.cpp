// Shared form-factor machinery: method selection, the full matrix (rows in parallel), sample
// points on patches, hemicube frames, and Lambert's contour integral.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "common/error.h"
#include "common/polygon2.h"
#include "hemicube/engine_common.h"

namespace baker {

const char* toString(FormFactorMethod m) {
  switch (m) {
    case FormFactorMethod::Hemicube: return "hemicube";
    case FormFactorMethod::OSMesa: return "osmesa";
    default: return "raycast";
  }
}

FormFactorMethod parseFormFactorMethod(const std::string& s) {
  if (s == "hemicube") return FormFactorMethod::Hemicube;
  if (s == "osmesa") return FormFactorMethod::OSMesa;
  if (s == "raycast") return FormFactorMethod::Raycast;
  throw UsageError("unknown form-factor method '" + s + "' (use hemicube, osmesa or raycast)");
}

PatchGeometry::PatchGeometry(const Patches& p, double L) : patches(p), sceneSize(L) {
  center = p.centroid;
  radius.resize(p.size());
  for (PatchId j = 0; j < p.size(); ++j) {
    double r = 0.0;
    for (uint32_t q = p.pieceOffsets[j]; q < p.pieceOffsets[j + 1]; ++q)
      for (uint32_t v = p.vertexOffsets[q]; v < p.vertexOffsets[q + 1]; ++v)
        r = std::max(r, glm::length(p.vertices[v] - center[j]));
    radius[j] = r * (1.0 + 1e-9);  // rounding of the lengths must not cull a touching piece
  }
}

double hashUniform(uint64_t seed, uint64_t a, uint64_t b) {
  auto mix = [](uint64_t z) {
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  };
  const uint64_t h = mix(mix(mix(seed) ^ a) ^ b);
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

HemicubeFrame hemicubeFrame(const glm::dvec3& n, const FormFactorSettings& s, PatchId i, int sample) {
  // Duff, Burgess, Christensen, Hery, Kensler, Liani, Villemin 2017, "Building an orthonormal
  // basis, revisited" (JCGT 6(1)): continuous except at the sign flip, no normalisation needed.
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double bb = n.x * n.y * a;
  glm::dvec3 t(1.0 + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  glm::dvec3 b(bb, sign + n.y * n.y * a, -n.y);
  if (s.rotate) {
    const double angle = 2.0 * std::numbers::pi * hashUniform(s.seed, i, uint64_t(sample));
    const double c = std::cos(angle), sn = std::sin(angle);
    const glm::dvec3 t2 = c * t + sn * b;
    b = glm::cross(n, t2);
    t = t2;
  }
  return {t, b, n};
}

int subSampleGrid(int samples) {
  const int k = int(std::lround(std::sqrt(double(std::max(samples, 1)))));
  if (k * k != samples || k > 16)
    throw UsageError(fmt::format("--samples {} must be a square from 1 to 256 (1, 4, 9, 16, ...): "
                                 "the hemicubes sit on a k x k sub-grid of each patch", samples));
  return k;
}

void patchSubSamples(const Patches& P, PatchId p, int k, std::vector<SubSample>* out) {
  out->clear();
  if (k <= 1) {
    out->push_back({P.centroid[p], 1.0});
    return;
  }
  // Frame: the longest edge of the patch's pieces (a cell edge for grid cells), so a full
  // rectangular cell splits into k x k equal sub-cells.
  const glm::dvec3 n = P.normal[p], o = P.centroid[p];
  glm::dvec3 u(0.0);
  double best = 0.0;
  for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q)
    for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
      const uint32_t w = v + 1 < P.vertexOffsets[q + 1] ? v + 1 : P.vertexOffsets[q];
      glm::dvec3 e = P.vertices[w] - P.vertices[v];
      e -= glm::dot(e, n) * n;
      const double len = glm::length(e);
      if (len > best * (1.0 + 1e-9)) {
        best = len;
        u = e / len;
      }
    }
  const glm::dvec3 vAxis = glm::cross(n, u);
  std::vector<Polygon2> pieces;
  glm::dvec2 lo(1e300), hi(-1e300);
  for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q) {
    Polygon2 poly;
    for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
      const glm::dvec3 d = P.vertices[v] - o;
      poly.push_back({glm::dot(d, u), glm::dot(d, vAxis)});
      lo = glm::min(lo, poly.back());
      hi = glm::max(hi, poly.back());
    }
    pieces.push_back(std::move(poly));
  }
  const glm::dvec2 cell = (hi - lo) / double(k);
  Polygon2 work, scratch;
  double total = 0.0;
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i) {
      const glm::dvec2 c0 = lo + glm::dvec2(i, j) * cell, c1 = c0 + cell;
      double area = 0.0;
      glm::dvec2 moment(0.0);
      for (const Polygon2& piece : pieces) {
        work = piece;
        clipToRect(work, {i == 0 ? -INFINITY : c0.x, j == 0 ? -INFINITY : c0.y},
                   {i == k - 1 ? INFINITY : c1.x, j == k - 1 ? INFINITY : c1.y}, scratch);
        if (work.size() < 3) continue;
        const double a = std::abs(polygonArea(work));
        if (a <= 0.0) continue;
        area += a;
        moment += a * polygonCentroid(work, polygonArea(work));
      }
      if (area <= 0.0) continue;
      const glm::dvec2 c = moment / area;
      out->push_back({o + c.x * u + c.y * vAxis, area});
      total += area;
    }
  for (SubSample& s : *out) s.weight /= total;
}

double pointToPolygonFormFactor(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* poly,
                                size_t count) {
  // Clip to the half-space in front of x: the contour formula holds only for the visible part.
  std::vector<glm::dvec3> clipped;
  clipped.reserve(count + 2);
  for (size_t k = 0; k < count; ++k) {
    const glm::dvec3& a = poly[k];
    const glm::dvec3& b = poly[(k + 1) % count];
    const double da = glm::dot(a - x, n), db = glm::dot(b - x, n);
    if (da >= 0) clipped.push_back(a);
    if ((da >= 0) != (db >= 0)) clipped.push_back(a + (da / (da - db)) * (b - a));
  }
  // F = 1/(2 pi) sum_k gamma_k (n . (r_k x r_k+1) / |r_k x r_k+1|), gamma the angle between
  // r_k and r_k+1; the sign is fixed by taking the absolute value at the end (either winding).
  double sum = 0.0;
  const size_t m = clipped.size();
  if (m < 3) return 0.0;
  for (size_t k = 0; k < m; ++k) {
    const glm::dvec3 r0 = clipped[k] - x, r1 = clipped[(k + 1) % m] - x;
    const glm::dvec3 c = glm::cross(r0, r1);
    const double cl = glm::length(c);
    if (cl == 0.0) continue;
    const double gamma = std::atan2(cl, glm::dot(r0, r1));
    sum += gamma * glm::dot(n, c) / cl;
  }
  return std::abs(sum) / (2.0 * std::numbers::pi);
}

std::unique_ptr<FormFactorEngine> makeFormFactorEngine(const Patches& patches, const FormFactorSettings& s,
                                                       double L) {
  subSampleGrid(s.samples);  // validates
  switch (s.method) {
    case FormFactorMethod::Hemicube: return makeSoftwareHemicube(patches, s, L);
    case FormFactorMethod::OSMesa: return makeOsmesaHemicube(patches, s, L);
    default: return makeRaycastEngine(patches, s, L);
  }
}

FormFactorMatrix computeFormFactorMatrix(const Patches& patches, const FormFactorSettings& s, double L,
                                         const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<FormFactorEngine> engine = makeFormFactorEngine(patches, s, L);
  const size_t n = patches.size();
  std::vector<FormFactorRow> rows(n);
  parallelFor(
      n, engine->workers(), [&](size_t i, unsigned worker) { engine->row(PatchId(i), worker, &rows[i]); },
      progress, 1);
  FormFactorMatrix m;
  m.offsets.reserve(n + 1);
  for (const FormFactorRow& r : rows) {
    for (const auto& [j, f] : r) {
      m.columns.push_back(j);
      m.values.push_back(f);
    }
    m.offsets.push_back(m.columns.size());
  }
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

}  // namespace baker
