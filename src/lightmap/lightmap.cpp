// bakeLightmaps: the lightmap steps in order (lightmap.h lists them, one file each): layout,
// indirect field, direct + indirect light per texel with dilation, atlas packing.
#include "lightmap/lightmap.h"

#include <fmt/format.h>

#include <algorithm>
#include <numeric>

#include "common/check.h"
#include "common/error.h"
#include "lightmap/steps.h"

namespace baker {

Lightmaps bakeLightmaps(const Level& level, const Surfaces& surfaces, const Patches& P,
                        const Radiosity& r, const Occluder& occluder,
                        const std::vector<double>& exposedShare, const DirectSplit& split,
                        const SourceRegions& regions, const LightmapSettings& settings,
                        const RunContext& ctx) {
  if (settings.supersample < 1 || settings.supersample > 8)
    throw SettingError("supersample", fmt::format("{} is outside 1..8", settings.supersample));
  BAKER_CHECK_EQ(r.Hdirect.size(), P.size());
  BAKER_CHECK_EQ(P.gridSize.size(), surfaces.surfaces.size());
  Lightmaps out;
  const double texels = layoutLightmaps(level, surfaces, settings, &out);
  const LightSources lights =
      makeLightSources(level, surfaces, P, split, regions, settings.emitterPoints);
  uint64_t separated = 0;
  const std::vector<SmoothEdge> smoothEdges = unseparatedEdges(
      surfaces, occluder, smoothSharedEdges(level, surfaces), out.texelSize, &separated);
  const PatchField field(surfaces, P, r, exposedShare, ctx.threads,
                         settings.blendSmoothEdges ? smoothEdges : std::vector<SmoothEdge>{});

  std::vector<uint64_t> raysPerSurface(surfaces.surfaces.size(), 0),
      samplesPerSurface(surfaces.surfaces.size(), 0), hiddenPerSurface(surfaces.surfaces.size(), 0);
  // Largest surfaces first, so the dynamic schedule ends with small ones.
  std::vector<SurfaceId> order(surfaces.surfaces.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](SurfaceId a, SurfaceId b) {
    return uint64_t(out.surfaces[a].width) * out.surfaces[a].height >
           uint64_t(out.surfaces[b].width) * out.surfaces[b].height;
  });
  std::vector<TexelScratch> scratch(resolveThreads(ctx.threads));
  parallelFor(
      order.size(), ctx.threads,
      [&](size_t oi, unsigned worker) {
        const SurfaceId sid = order[oi];
        const SurfaceTexelStats st =
            lightSurfaceTexels(level, surfaces, sid, lights, field, occluder, settings,
                               P.maxReflectance, scratch[worker], &out);
        raysPerSurface[sid] = st.rays;
        samplesPerSurface[sid] = st.samples;
        hiddenPerSurface[sid] = st.hidden;
        dilateSurface(out.surfaces[sid], scratch[worker].hidden, &out);
      },
      ctx.phase("lightmaps"), 1);
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    out.shadowRays += raysPerSurface[s];
    out.samples += samplesPerSurface[s];
    out.hiddenTexels += hiddenPerSurface[s];
  }
  for (float c : out.coverage) out.coveredTexels += c > 0.0f;
  packAtlas(settings, texels, &out);
  out.seams = measureSeams(surfaces, out, smoothEdges);
  out.seams.separatedEdges = separated;
  return out;
}

}  // namespace baker
