// Step 5 (after the texels' first light): a final gather at sparse records over each surface,
// correcting the indirect field where the patch solution is too coarse for it.
//
// The field (field.cpp) interpolates the patches' indirect light, each patch one value: beside a
// contact (a block standing on the floor) the light changes within a centimetre, and the floor
// patches in front of the block average its shadow with the lit floor, so the block's bottom
// texels were 12-40% too bright against the path tracer (docs, "Final gather at the texels"). A
// gather at a
// point x sends cosine-distributed rays and reads, where each lands, the light the first pass
// of texels reflects there (rho H per texel: the texels' own shadows, at texel resolution), so
// H_ind(x) = mean over the rays of the reflected radiosity met. The emitters the texels do not
// light themselves (DirectSplit: those beyond the budget) stay in the field at patch
// resolution: rays would find them too, but a small bright emitter met by a few of a record's
// rays is noise (10% texel to texel on a floor under a dim panel), where the field is smooth.
// So what is corrected is the field's reflected part (`reflected`: the field of H - Hdirect -
// Hemitters, Radiosity), and the gather reads reflected light only.
//
// Gathering at every texel would cost a ray fan per texel; an irradiance cache (Ward, Rubinstein
// and Clear 1988, "A ray tracing solution for diffuse interreflection") gathers at records only
// and interpolates between them. A record at x holds within `spacing` times the harmonic mean
// distance R of what its rays met: dense where geometry is near (contact, corners), sparse in
// the open. What a record keeps is the correction delta = gather - field at x, not the gather
// itself: where the field is right (most of a wall), delta is noise around zero and its
// interpolation cannot blur the field's own detail. Weights 1 - d / (k reach) (Tabellion and
// Lamorlette 2004, "An approximate global illumination system for computer generated films"):
// continuous, zero k times out from a record's reach (kInterpolationReach). The rays of each record
// are kept (the texel or patch each met), so further passes re-read them with the corrected texels:
// the sources' corrections reach the receivers (the floor in front of the block corrected, the
// block's bottom row then again).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

#include "bspray/embree_patch_scene.h"
#include "common/numeric.h"
#include "common/random.h"
#include "lightmap/steps.h"

namespace baker {
namespace {

// A record's reach, in texels at least (so records are at most one a texel) and at most this many
// patch cells times the spacing (so open regions still get records a cell or so apart).
constexpr double kMinRadiusTexels = 2.0;
constexpr double kMaxRadiusCells = 4.0;
// A texel takes a new record when no record weighs more than this at its centre.
constexpr double kNewRecordWeight = 0.5;
// Texels read a record out to this times its reach (placement uses the reach itself), so each
// texel averages several records: with the reach alone, records placed row by row near the walls
// (2 texels' reach) left their noise as stripes along the rows, visible in the atlas; at 1.5 they
// were faint, at 2 gone. The Cornell box's texel probes: 95th percentile 2.39% / 2.12% / 2.45%
// at 1 / 1.5 / 2, worst 11.0% / 13.2% / 15.0%.
constexpr double kInterpolationReach = 2.0;
// What a ray met, per record and ray: a texel (below kPatchCode), a patch whose texel is not
// lit (kPatchCode + patch), or nothing that reflects (the sky, a back face).
constexpr uint32_t kPatchCode = 0x80000000u;
constexpr uint32_t kNothing = 0xFFFFFFFFu;
constexpr uint64_t kGatherSeed = 0x4741544845525331ull;

// The records' fans are m x m strata, m the nearest whole root of --gather-rays.
int gatherStrata(const LightmapSettings& s) {
  return std::max(1, int(std::lround(std::sqrt(double(s.gatherRays)))));
}

struct Record {
  glm::dvec2 q;           // surface frame
  double radius;          // reach
  glm::dvec3 field;       // the reflected part of the indirect field at q
  glm::dvec3 delta{0.0};  // the pass's gather - field
};

struct SurfaceRecords {
  std::vector<Record> records;
  std::vector<uint32_t> codes;  // rays x records
  int bucketTexels = 1, bucketsX = 0, bucketsY = 0;
  std::vector<std::vector<uint32_t>> buckets;  // records reaching each bucket of texels
  // Per texel (row-major, [weightStart[t], weightStart[t + 1])): the records it reads and their
  // weights, normalised; the same in every pass, so found once (weighTexels).
  std::vector<uint32_t> weightStart;
  struct Weight {
    SurfaceId surface;
    uint32_t record;
    double w;
  };
  std::vector<Weight> weights;
};

// Where a ray from a record met patch p at point y: the texel of p's surface under y, when it is
// lit; else the patch.
uint32_t hitCode(const Surfaces& surfaces, const Patches& P, const Lightmaps& maps,
                 const std::vector<uint8_t>& hidden, PatchId p, const glm::dvec3& y) {
  const SurfaceId s = P.surface[p];
  const SurfaceLightmap& m = maps.surfaces[s];
  const glm::dvec2 t = (surfaces.surfaces[s].toPlane(y) - m.origin) / m.texelSize;
  const int i = int(std::floor(t.x)), j = int(std::floor(t.y));
  if (i >= 0 && j >= 0 && i < m.width && j < m.height) {
    const uint64_t k = m.firstTexel + uint64_t(j) * m.width + i;
    if (maps.coverage[k] > 0.0f && !hidden[k]) return uint32_t(k);
  }
  return kPatchCode + p;
}

class Gatherer {
 public:
  Gatherer(const Surfaces& surfaces, const Patches& P, const Radiosity& r, const PatchField& field,
           const TexelDirect& d, const std::vector<glm::vec3>& rho, const LightmapSettings& s,
           const std::vector<SmoothEdge>& smoothEdges, double sceneSize, bool keepRays,
           Lightmaps* out)
      : surfaces_(surfaces),
        P_(P),
        r_(r),
        field_(field),
        d_(d),
        rho_(rho),
        s_(s),
        strata_(gatherStrata(s)),
        offset_(eps::kRayOffsetRelative * sceneSize),
        keepRays_(keepRays),
        out_(out),
        scene_(P, true, true),
        perSurface_(surfaces.surfaces.size()),
        neighbours_(surfaces.surfaces.size()) {
    for (const SmoothEdge& e : smoothEdges) {
      neighbours_[e.a].push_back(e.b);
      neighbours_[e.b].push_back(e.a);
    }
    for (std::vector<SurfaceId>& n : neighbours_) {
      std::sort(n.begin(), n.end());
      n.erase(std::unique(n.begin(), n.end()), n.end());
    }
  }

  int rays() const { return strata_ * strata_; }

  // Records over surface sid, row by row (so the same on any thread count), each gathered.
  void place(SurfaceId sid, std::vector<glm::dvec3>& dirs, std::vector<FanHit>& hits) {
    const Surface& f = surfaces_.surfaces[sid];
    const SurfaceLightmap& m = out_->surfaces[sid];
    SurfaceRecords& sr = perSurface_[sid];
    const glm::dvec2 cell = (f.boundsMax - f.boundsMin) / glm::dvec2(P_.gridSize[sid]);
    const double minRadius = kMinRadiusTexels * m.texelSize;
    const double maxRadius =
        std::max(minRadius, s_.gatherSpacing * kMaxRadiusCells * std::sqrt(cell.x * cell.y));
    sr.bucketTexels = std::max(1, int(std::ceil(kInterpolationReach * maxRadius / m.texelSize)));
    sr.bucketsX = (m.width + sr.bucketTexels - 1) / sr.bucketTexels;
    sr.bucketsY = (m.height + sr.bucketTexels - 1) / sr.bucketTexels;
    sr.buckets.assign(size_t(sr.bucketsX) * sr.bucketsY, {});
    const int N = s_.supersample;
    const uint64_t allKept = N * N == 64 ? ~uint64_t(0) : (uint64_t(1) << (N * N)) - 1;
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i) {
        const uint64_t t = m.firstTexel + uint64_t(j) * m.width + i;
        // Records stand on texels wholly inside the surface and outside every solid, so the
        // centre is a point of the surface that light reaches.
        if (out_->coverage[t] < 1.0f || d_.hidden[t] || d_.kept[t] != allKept) continue;
        const glm::dvec2 q = m.origin + m.texelSize * glm::dvec2(i + 0.5, j + 0.5);
        double most = 0.0;
        forRecordsReaching(sr, m, q, 1.0, [&](uint32_t, double w) { most = std::max(most, w); });
        if (most >= kNewRecordWeight) continue;
        const glm::dvec3 x = f.fromPlane(q);
        Record rec{q, 0.0, field_.at(sid, q)};
        Rng rng(kGatherSeed ^ s_.seed, t, 0);
        // The strata turned by a random angle about the normal per record: with one frame for
        // a whole surface, records along a texel row met the same features with the same strata,
        // and their errors lined up into stripes along the rows.
        const double turn = 2.0 * std::numbers::pi * rng.next();
        const glm::dvec3 u = std::cos(turn) * f.axisU + std::sin(turn) * f.axisV;
        cosineStrata(u, glm::cross(f.normal, u), f.normal, strata_, rng, &dirs);
        scene_.traceFan(x, dirs, sid, float(offset_), &hits);
        double inverse = 0.0;  // sum of 1 / distance over the rays that met something
        glm::dvec3 sum(0.0);
        for (size_t k = 0; k < hits.size(); ++k) {
          const FanHit& h = hits[k];
          uint32_t code = kNothing;
          if (h.blockedByBack()) {
            inverse += 1.0 / std::max(double(h.back), 1e-300);
          } else if (h.patch != kInvalidPatch) {
            inverse += 1.0 / std::max(double(h.front), 1e-300);
            code = hitCode(surfaces_, P_, *out_, d_.hidden, h.patch, x + double(h.front) * dirs[k]);
          }
          if (keepRays_)
            sr.codes.push_back(code);
          else
            sum += reflectedAt(code);
        }
        if (!keepRays_) rec.delta = sum / double(hits.size()) - rec.field;
        // Ward's R: the harmonic mean distance (infinite where every ray left the level).
        const double R = inverse > 0.0 ? double(hits.size()) / inverse : INFINITY;
        rec.radius = std::clamp(s_.gatherSpacing * R, minRadius, maxRadius);
        addRecord(sr, m, rec);
      }
  }

  static void addRecord(SurfaceRecords& sr, const SurfaceLightmap& m, const Record& rec) {
    const glm::dvec2 q = rec.q;
    const uint32_t id = uint32_t(sr.records.size());
    sr.records.push_back(rec);
    const double r = kInterpolationReach * rec.radius;
    const glm::ivec2 lo = glm::ivec2(glm::floor((q - r - m.origin) / m.texelSize)),
                     hi = glm::ivec2(glm::floor((q + r - m.origin) / m.texelSize));
    for (int bj = std::max(0, lo.y / sr.bucketTexels);
         bj <= std::min(sr.bucketsY - 1, hi.y / sr.bucketTexels); ++bj)
      for (int bi = std::max(0, lo.x / sr.bucketTexels);
           bi <= std::min(sr.bucketsX - 1, hi.x / sr.bucketTexels); ++bi)
        sr.buckets[size_t(bj) * sr.bucketsX + bi].push_back(id);
  }

  // Each record of surface sid: the mean over its rays of what the texels (as they are now)
  // reflect where the rays land, minus the field there.
  void gatherDeltas(SurfaceId sid) {
    SurfaceRecords& sr = perSurface_[sid];
    const size_t n = size_t(rays());
    for (size_t k = 0; k < sr.records.size(); ++k) {
      Record& rec = sr.records[k];
      glm::dvec3 sum(0.0);
      for (size_t i = k * n; i < (k + 1) * n; ++i) sum += reflectedAt(sr.codes[i]);
      rec.delta = sum / double(n) - rec.field;
    }
  }

  // The records each lit texel of surface sid reads, and their weights. The records of the
  // surfaces across its smooth shared edges (seams.cpp: a wall cut in two triangles that are not
  // quite coplanar) count too, at their distance in space: on either side of such an edge a
  // texel then reads the same records, so the correction is continuous across it, as the field
  // is (each side's own records alone left jumps of up to 11% there). After every surface's
  // records are placed.
  void weighTexels(SurfaceId sid) {
    const SurfaceLightmap& m = out_->surfaces[sid];
    const Surface& f = surfaces_.surfaces[sid];
    SurfaceRecords& sr = perSurface_[sid];
    sr.weightStart.assign(size_t(m.width) * m.height + 1, 0);
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i) {
        const size_t local = size_t(j) * m.width + i;
        sr.weightStart[local] = uint32_t(sr.weights.size());
        const uint64_t t = m.firstTexel + local;
        if (!(out_->coverage[t] > 0.0f) || d_.hidden[t]) continue;
        const glm::dvec2 q = m.origin + m.texelSize * glm::dvec2(i + 0.5, j + 0.5);
        const size_t first = sr.weights.size();
        double total = 0.0;
        auto add = [&](SurfaceId s) {
          return [&, s](uint32_t k, double w) {
            sr.weights.push_back({s, k, w});
            total += w;
          };
        };
        forRecordsReaching(sr, m, q, kInterpolationReach, add(sid));
        for (const SurfaceId n : neighbours_[sid])
          forRecordsReaching(perSurface_[n], out_->surfaces[n],
                             surfaces_.surfaces[n].toPlane(f.fromPlane(q)), kInterpolationReach,
                             add(n));
        for (size_t k = first; k < sr.weights.size(); ++k) sr.weights[k].w /= total;
      }
    sr.weightStart.back() = uint32_t(sr.weights.size());
  }

  // Surface sid's lit texels: first-pass H plus the records' interpolated correction.
  void correct(SurfaceId sid, const std::vector<glm::vec3>& H0, const std::vector<glm::vec3>& B0) {
    const SurfaceLightmap& m = out_->surfaces[sid];
    const SurfaceRecords& sr = perSurface_[sid];
    for (size_t local = 0; local + 1 < sr.weightStart.size(); ++local) {
      if (sr.weightStart[local] == sr.weightStart[local + 1]) continue;
      glm::dvec3 delta(0.0);
      for (uint32_t k = sr.weightStart[local]; k < sr.weightStart[local + 1]; ++k) {
        const SurfaceRecords::Weight& w = sr.weights[k];
        delta += w.w * perSurface_[w.surface].records[w.record].delta;
      }
      const uint64_t t = m.firstTexel + local;
      const glm::dvec3 H = glm::max(glm::dvec3(H0[t]) + delta, glm::dvec3(0.0));
      out_->H[t] = glm::vec3(H);
      out_->B[t] = glm::vec3(glm::dvec3(B0[t]) + glm::dvec3(rho_[t]) * (H - glm::dvec3(H0[t])));
    }
  }

  uint64_t records() const {
    uint64_t n = 0;
    for (const SurfaceRecords& sr : perSurface_) n += sr.records.size();
    return n;
  }

 private:
  // What the texels (as they are now) reflect where a ray landed (hitCode).
  glm::dvec3 reflectedAt(uint32_t c) const {
    if (c == kNothing) return glm::dvec3(0.0);
    if (c < kPatchCode) return glm::dvec3(rho_[c]) * glm::dvec3(out_->H[c]);
    return P_.reflectance[c - kPatchCode] * r_.H[c - kPatchCode];
  }

  // f(k, w) for each record k of sr reaching q (w = 1 - d / (reach x its radius) > 0).
  template <typename F>
  static void forRecordsReaching(const SurfaceRecords& sr, const SurfaceLightmap& m, glm::dvec2 q,
                                 double reach, F&& f) {
    if (sr.records.empty()) return;
    const glm::ivec2 t = glm::ivec2(glm::floor((q - m.origin) / m.texelSize));
    const int bi = std::clamp(t.x / sr.bucketTexels, 0, sr.bucketsX - 1);
    const int bj = std::clamp(t.y / sr.bucketTexels, 0, sr.bucketsY - 1);
    for (const uint32_t k : sr.buckets[size_t(bj) * sr.bucketsX + bi]) {
      const Record& rec = sr.records[k];
      const double w = 1.0 - glm::length(q - rec.q) / (reach * rec.radius);
      if (w > 0.0) f(k, w);
    }
  }

  const Surfaces& surfaces_;
  const Patches& P_;
  const Radiosity& r_;
  const PatchField& field_;
  const TexelDirect& d_;
  const std::vector<glm::vec3>& rho_;
  const LightmapSettings& s_;
  const int strata_;
  const double offset_;
  const bool keepRays_;  // else each record's delta is summed once, as its rays are traced
  Lightmaps* out_;
  EmbreePatchScene scene_;
  std::vector<SurfaceRecords> perSurface_;
  std::vector<std::vector<SurfaceId>> neighbours_;  // per surface, across its SmoothEdges
};

}  // namespace

GatherStats gatherTexels(const Surfaces& surfaces, const Patches& P, const Radiosity& r,
                         const PatchField& field, const TexelDirect& d,
                         const std::vector<glm::vec3>& rho, const LightmapSettings& settings,
                         const std::vector<SmoothEdge>& smoothEdges, double sceneSize,
                         const std::vector<SurfaceId>& order, const RunContext& ctx,
                         Lightmaps* out) {
  GatherStats stats;
  if (settings.gatherRays <= 0 || settings.gatherPasses <= 0) return stats;
  // Records stand at least a texel apart (kMinRadiusTexels, kNewRecordWeight), so at most one
  // in pi of the texels they may stand on takes one.
  uint64_t candidates = 0;
  for (size_t t = 0; t < out->coverage.size(); ++t)
    candidates += out->coverage[t] >= 1.0f && !d.hidden[t];
  const int strata = gatherStrata(settings);
  const double keptBytes = double(candidates) / 3.14159 * strata * strata * sizeof(uint32_t);
  const bool keepRays = keptBytes <= settings.gatherKeptRayBytes;
  const int passes = keepRays ? settings.gatherPasses : 1;
  if (!keepRays && settings.gatherPasses > 1)
    out->warnings.push_back(fmt::format(
        "final gather: the records' rays would take up to {:.1f} GB to keep, so it makes one "
        "pass instead of {} (fewer --gather-rays or larger texels keep them)",
        keptBytes / 1e9, settings.gatherPasses));
  Gatherer g(surfaces, P, r, field, d, rho, settings, smoothEdges, sceneSize, keepRays, out);
  struct Scratch {
    std::vector<glm::dvec3> dirs;
    std::vector<FanHit> hits;
  };
  std::vector<Scratch> scratch(resolveThreads(ctx.threads));
  parallelFor(
      order.size(), ctx.threads,
      [&](size_t oi, unsigned worker) {
        g.place(order[oi], scratch[worker].dirs, scratch[worker].hits);
      },
      ctx.phase("texel gather"), 1);
  parallelFor(order.size(), ctx.threads, [&](size_t oi, unsigned) { g.weighTexels(order[oi]); });
  const std::vector<glm::vec3> H0 = out->H, B0 = out->B;
  for (int pass = 0; pass < passes; ++pass) {
    // Every record reads the texels as the last pass left them before any is corrected.
    if (keepRays)
      parallelFor(order.size(), ctx.threads,
                  [&](size_t oi, unsigned) { g.gatherDeltas(order[oi]); });
    parallelFor(order.size(), ctx.threads,
                [&](size_t oi, unsigned) { g.correct(order[oi], H0, B0); });
  }
  stats.records = g.records();
  stats.rays = stats.records * uint64_t(g.rays());
  stats.raysPerRecord = uint32_t(g.rays());
  return stats;
}

}  // namespace baker
