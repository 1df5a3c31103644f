// Lightmap layout: one texel grid per surface in the surface's own frame, the default texel size.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "common/numeric.h"
#include "lightmap/steps.h"

namespace baker {
namespace {

double roundTwoDigits(double x) {
  if (!(x > 0.0)) return 1.0;
  const double mag = std::pow(10.0, std::floor(std::log10(x)) - 1.0);
  return std::round(x / mag) * mag;
}

// The most lightmap texels one bake allocates (about 10 GB of H, B and coverage).
constexpr double kMaxTexels = 2e8;

}  // namespace

double defaultTexelSize(const Surfaces& surfaces, double texelsPerLevel) {
  double total = 0.0;
  for (const Surface& s : surfaces.surfaces) total += s.area;
  return roundTwoDigits(std::sqrt(total / texelsPerLevel));
}

double layoutLightmaps(const Level& level, const Surfaces& surfaces,
                       const LightmapSettings& settings, Lightmaps* outp) {
  Lightmaps& out = *outp;
  out.texelSize = settings.texelSize > 0.0 ? settings.texelSize
                                           : defaultTexelSize(surfaces, settings.texelsPerLevel);
  const int pad = std::max(0, settings.padding);
  // Refusing absurd sizes before allocating (exit 4, like the patch grid).
  double texels = 0.0;
  uint32_t capped = 0;
  out.surfaces.resize(surfaces.surfaces.size());
  for (SurfaceId sid = 0; sid < surfaces.surfaces.size(); ++sid) {
    const Surface& s = surfaces.surfaces[sid];
    SurfaceLightmap& m = out.surfaces[sid];
    const glm::dvec2 ext = s.boundsMax - s.boundsMin;
    m.texelSize = out.texelSize;
    if (std::max(ext.x, ext.y) / m.texelSize > settings.maxSize) {
      m.texelSize = std::max(ext.x, ext.y) / settings.maxSize;
      if (capped++ < 8)
        out.warnings.push_back(fmt::format(
            "node '{}': a surface {:.4g} x {:.4g} units needs more than {} {} texels at texel "
            "size {:.4g}; its texels are {:.4g} instead",
            level.nodes[s.node].name, ext.x, ext.y, settingName("max_lightmap_size"),
            settings.maxSize, out.texelSize, m.texelSize));
    }
    const int nu = std::max(1, int(std::ceil(ext.x / m.texelSize - eps::kGridCountSlack)));
    const int nv = std::max(1, int(std::ceil(ext.y / m.texelSize - eps::kGridCountSlack)));
    m.width = nu + 2 * pad;
    m.height = nv + 2 * pad;
    m.origin = s.boundsMin - double(pad) * m.texelSize;
    texels += double(m.width) * m.height;
  }
  if (capped > 8)
    out.warnings.push_back(
        fmt::format("{} more surfaces had their texels enlarged the same way", capped - 8));
  if (!(texels <= kMaxTexels))
    throw ComputeError(
        level.path,
        fmt::format("texel size {} would need {:.3g} lightmap texels (the limit is 2e8); use a "
                    "larger {}",
                    out.texelSize, texels, settingName("texel_size")));
  uint64_t next = 0;
  for (SurfaceLightmap& m : out.surfaces) {
    m.firstTexel = next;
    next += uint64_t(m.width) * m.height;
  }
  out.H.assign(next, glm::vec3(0.0f));
  out.B.assign(next, glm::vec3(0.0f));
  out.coverage.assign(next, 0.0f);
  return texels;
}

}  // namespace baker
