// The lightmap steps in order (lightmap.h lists them, one file each): before the solve, layout
// and direct light per texel (lightTexelsDirect); after it, the indirect field, direct +
// indirect light per texel with dilation, atlas packing (finishLightmaps).
#include "lightmap/lightmap.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>

#include "common/check.h"
#include "common/error.h"
#include "lightmap/steps.h"

namespace baker {

namespace {

// Largest surfaces first, so the dynamic schedule ends with small ones.
std::vector<SurfaceId> largestFirst(const Lightmaps& maps) {
  std::vector<SurfaceId> order(maps.surfaces.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](SurfaceId a, SurfaceId b) {
    return uint64_t(maps.surfaces[a].width) * maps.surfaces[a].height >
           uint64_t(maps.surfaces[b].width) * maps.surfaces[b].height;
  });
  return order;
}

// A plane fit is ill-posed when the points lie almost on a line (a patch thinner than a texel,
// whose one row of points misses its middle): the determinant of the moments against the
// product of their diagonal.
constexpr double kPlaneFitConditioning = 1e-6;
// Rows of texels across a patch's grid cell, each way, for its points to give its light: with
// fewer, its edges are not sampled (pandora's 8-unit strips hold one row of 5.9-unit texels and
// a grazed one; where an emitter's light rises steeply towards one edge, the plane through them
// was 12% low, where the grid's 4 x 4 was right), and on pandora the covered patches' flux
// was 2.8% below an 8 x 8 grid's.
constexpr double kMinTexelsAcross = 3.0;
// The points must stand for the patch's area: a patch narrower than a texel has fewer points
// than its area would take, or more (each point counts a whole texel).
constexpr double kPointAreaTolerance = 0.25;

// Patch p's direct light from its points (step 2), when they can give it: at least as many as
// the 2 x 2 grid the patches' own direct light starts from (pipeline.cpp), standing for its
// area, not on a line. The least-squares plane through their light at the patch's centroid,
// within their range: texel centres do not sit symmetrically in a patch (a 4.25 cm patch holds
// 11 rows of 3.8 mm texels with 1.5 mm left over on one side), and below the Cornell box's lamp
// the back wall's light changes by 1.8% a millimetre, so the plain mean of the points was
// 0.5-1.7% low on its patches; the plane is exact for light that varies linearly across the
// patch. Returns false when the patch keeps its own grid.
bool fitPatchLight(const PatchPoints& s, double area, glm::dvec3* carried, glm::dvec3* other) {
  constexpr uint32_t kMinPoints = 4;
  if (s.count < kMinPoints || !(std::abs(s.moments[0][0] / area - 1.0) <= kPointAreaTolerance))
    return false;
  const double diagonal = s.moments[0][0] * s.moments[1][1] * s.moments[2][2];
  if (!(std::abs(glm::determinant(s.moments)) > kPlaneFitConditioning * diagonal)) return false;
  const glm::dmat3 inverse = glm::inverse(s.moments);
  glm::dvec3* out[2] = {carried, other};
  for (int part = 0; part < 2; ++part)
    for (int ch = 0; ch < 3; ++ch)
      (*out[part])[ch] =
          std::clamp((inverse * s.light[part][ch]).x, s.lo[part][ch], s.hi[part][ch]);
  return true;
}

// The field's reflected part, for the final gather to correct: H - Hdirect without the first
// bounce of the emitters left to the patches (Radiosity::Hemitters), which the field keeps. None
// (the field itself is that) where no such emitter lights anything.
std::optional<PatchField> reflectedPart(const Surfaces& surfaces, const Patches& P,
                                        const Radiosity& r, const std::vector<double>& exposedShare,
                                        const std::vector<SmoothEdge>& edges, unsigned threads) {
  bool patchEmitters = false;
  for (const glm::dvec3& h : r.Hemitters) patchEmitters = patchEmitters || h != glm::dvec3(0.0);
  if (!patchEmitters) return std::nullopt;
  Radiosity reflected;
  reflected.H = r.H;
  reflected.Hdirect = r.Hdirect;
  for (PatchId p = 0; p < P.size(); ++p) reflected.Hdirect[p] += r.Hemitters[p];
  return std::optional<PatchField>(std::in_place, surfaces, P, reflected, exposedShare, threads,
                                   edges);
}

}  // namespace

void PatchPoints::add(glm::dvec2 d, double w, const glm::dvec3& carried, const glm::dvec3& other) {
  const glm::dvec3 basis(1.0, d.x, d.y);
  ++count;
  moments += w * glm::outerProduct(basis, basis);
  const glm::dvec3* f[2] = {&carried, &other};
  for (int part = 0; part < 2; ++part) {
    for (int ch = 0; ch < 3; ++ch) light[part][ch] += w * (*f[part])[ch] * basis;
    lo[part] = glm::min(lo[part], *f[part]);
    hi[part] = glm::max(hi[part], *f[part]);
  }
}

TexelDirect lightTexelsDirect(const Level& level, const Surfaces& surfaces, const Patches& P,
                              const Occluder& occluder, const std::vector<double>& exposedShare,
                              const DirectSplit& split, const SourceRegions& regions,
                              const LightmapSettings& settings, const RunContext& ctx) {
  if (settings.supersample < 1 || settings.supersample > 8)
    throw SettingError("supersample", fmt::format("{} is outside 1..8", settings.supersample));
  if (settings.gatherRays < 0 || settings.gatherRays > kMaxGatherRays)
    throw SettingError("gather_rays",
                       fmt::format("{} is outside 0..{}", settings.gatherRays, kMaxGatherRays));
  if (!(settings.gatherSpacing > 0.0 && settings.gatherSpacing <= 1.0))
    throw SettingError("gather_spacing",
                       fmt::format("{} is outside (0, 1]", settings.gatherSpacing));
  if (settings.gatherPasses < 1 || settings.gatherPasses > 8)
    throw SettingError("gather_passes", fmt::format("{} is outside 1..8", settings.gatherPasses));
  BAKER_CHECK_EQ(P.gridSize.size(), surfaces.surfaces.size());
  TexelDirect d;
  d.texels = layoutLightmaps(level, surfaces, settings, &d.maps);
  const size_t texels = d.maps.H.size();
  d.direct.assign(texels, glm::dvec3(0.0));
  d.kept.assign(texels, 0);
  d.hidden.assign(texels, 0);
  std::vector<PatchPoints> points(P.size());
  const LightSources lights =
      makeLightSources(level, surfaces, P, split, regions, settings.emitterPoints);
  std::vector<SurfaceTexelStats> stats(surfaces.surfaces.size());
  const std::vector<SurfaceId> order = largestFirst(d.maps);
  std::vector<TexelScratch> scratch(resolveThreads(ctx.threads));
  // A patch lies on one surface, so each worker owns the patch sums it adds to.
  parallelFor(
      order.size(), ctx.threads,
      [&](size_t oi, unsigned worker) {
        const SurfaceId sid = order[oi];
        stats[sid] = lightSurfaceDirect(level, surfaces, sid, lights, P, exposedShare, occluder,
                                        settings, scratch[worker], &d, &points);
      },
      ctx.phase("texel light"), 1);
  d.patchCovered.assign(P.size(), 0);
  d.patchCarried.assign(P.size(), glm::dvec3(0.0));
  d.patchOther.assign(P.size(), glm::dvec3(0.0));
  for (PatchId p = 0; p < P.size(); ++p) {
    const SurfaceId sid = P.surface[p];
    const Surface& f = surfaces.surfaces[sid];
    const glm::dvec2 cell = (f.boundsMax - f.boundsMin) / glm::dvec2(P.gridSize[sid]);
    if (std::min(cell.x, cell.y) < kMinTexelsAcross * d.maps.surfaces[sid].texelSize) continue;
    d.patchCovered[p] = fitPatchLight(points[p], P.area[p], &d.patchCarried[p], &d.patchOther[p]);
  }
  for (const SurfaceTexelStats& st : stats) {
    d.shadowRays += st.rays;
    d.samples += st.samples;
    d.hiddenTexels += st.hidden;
  }
  return d;
}

Lightmaps finishLightmaps(TexelDirect d, const Level& level, const Surfaces& surfaces,
                          const Patches& P, const Radiosity& r, const Occluder& occluder,
                          const std::vector<double>& exposedShare, const LightmapSettings& settings,
                          const RunContext& ctx) {
  BAKER_CHECK_EQ(r.Hdirect.size(), P.size());
  BAKER_CHECK_EQ(d.patchCovered.size(), P.size());
  Lightmaps out = std::move(d.maps);
  uint64_t separated = 0;
  const std::vector<SmoothEdge> smoothEdges = unseparatedEdges(
      surfaces, occluder, smoothSharedEdges(level, surfaces), out.texelSize, &separated);
  const std::vector<SmoothEdge> blended =
      settings.blendSmoothEdges ? smoothEdges : std::vector<SmoothEdge>{};
  const PatchField field(surfaces, P, r, exposedShare, ctx.threads, blended);
  const std::vector<SurfaceId> order = largestFirst(out);
  std::vector<TexelScratch> scratch(resolveThreads(ctx.threads));
  std::vector<glm::vec3> rho(out.H.size(), glm::vec3(0.0f));
  parallelFor(
      order.size(), ctx.threads,
      [&](size_t oi, unsigned worker) {
        finishSurfaceTexels(level, surfaces, order[oi], field, settings, P.maxReflectance, d,
                            scratch[worker], &out, &rho);
      },
      ctx.phase("lightmaps"), 1);
  const auto gatherStart = std::chrono::steady_clock::now();
  const std::optional<PatchField> reflectedField =
      settings.gatherRays > 0 ? reflectedPart(surfaces, P, r, exposedShare, blended, ctx.threads)
                              : std::nullopt;
  const GatherStats gathered =
      gatherTexels(surfaces, P, r, reflectedField ? *reflectedField : field, d, rho, settings,
                   blended, level.size(), order, ctx, &out);
  out.gatherSeconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - gatherStart).count();
  out.gatherRecords = gathered.records;
  out.gatherRays = gathered.rays;
  out.gatherRaysPerRecord = gathered.raysPerRecord;
  parallelFor(order.size(), ctx.threads,
              [&](size_t oi, unsigned) { dilateSurface(out.surfaces[order[oi]], d.hidden, &out); });
  out.shadowRays = d.shadowRays;
  out.samples = d.samples;
  out.hiddenTexels = d.hiddenTexels;
  for (float c : out.coverage) out.coveredTexels += c > 0.0f;
  packAtlas(settings, d.texels, &out);
  out.seams = measureSeams(surfaces, out, smoothEdges);
  out.seams.separatedEdges = separated;
  return out;
}

Lightmaps bakeLightmaps(const Level& level, const Surfaces& surfaces, const Patches& P,
                        const Radiosity& r, const Occluder& occluder,
                        const std::vector<double>& exposedShare, const DirectSplit& split,
                        const SourceRegions& regions, const LightmapSettings& settings,
                        const RunContext& ctx) {
  return finishLightmaps(
      lightTexelsDirect(level, surfaces, P, occluder, exposedShare, split, regions, settings, ctx),
      level, surfaces, P, r, occluder, exposedShare, settings, ctx);
}

}  // namespace baker
