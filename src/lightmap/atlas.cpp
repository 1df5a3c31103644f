// Atlas pages: skyline rectangle packing of the surfaces' lightmaps (Debian's stb_rect_pack),
// page images, and the UVs that address them.
#include <fmt/format.h>

#include <algorithm>

#define STB_RECT_PACK_IMPLEMENTATION
#include <stb/stb_rect_pack.h>

#include "common/check.h"
#include "common/error.h"
#include "lightmap/steps.h"

namespace baker {
namespace {

// Atlas pages are at most this many texels on a side (a common GPU texture limit).
constexpr int kMaxAtlasSize = 4096;
constexpr int kMinAtlasSize = 64;

}  // namespace

void packAtlas(const LightmapSettings& settings, double texels, Lightmaps* outp) {
  Lightmaps& out = *outp;
  // Atlas: the smallest power-of-two page that could hold everything at 80% fill (and the
  // largest lightmap), at most kMaxAtlasSize; what does not fit goes to further pages.
  int maxSide = 1;
  for (const SurfaceLightmap& m : out.surfaces) maxSide = std::max({maxSide, m.width, m.height});
  int size = settings.atlasSize;
  if (size <= 0) {
    size = kMinAtlasSize;
    while (size < kMaxAtlasSize && (double(size) * size * 0.8 < texels || size < maxSide))
      size *= 2;
  }
  if (size < maxSide)
    throw SettingError("atlas_size",
                       fmt::format("{} is smaller than the largest surface lightmap ({} texels "
                                   "with padding); raise it or lower {}",
                                   size, maxSide, settingName("max_lightmap_size")));
  out.atlasSize = size;
  std::vector<stbrp_rect> rects;
  for (SurfaceId s = 0; s < out.surfaces.size(); ++s)
    rects.push_back({int(s), out.surfaces[s].width, out.surfaces[s].height, 0, 0, 0});
  std::vector<stbrp_node> nodes(static_cast<size_t>(size));
  while (!rects.empty()) {
    stbrp_context ctx;
    int used = 0;
    stbrp_init_target(&ctx, size, size, nodes.data(), int(nodes.size()));
    stbrp_pack_rects(&ctx, rects.data(), int(rects.size()));
    std::vector<stbrp_rect> left;
    for (const stbrp_rect& rc : rects) {
      if (!rc.was_packed) {
        left.push_back(rc);
        continue;
      }
      SurfaceLightmap& m = out.surfaces[size_t(rc.id)];
      m.page = out.pages;
      m.atlasX = rc.x;
      m.atlasY = rc.y;
      used = std::max(used, rc.y + rc.h);
    }
    out.pageHeight.push_back(std::min(size, (used + 3) / 4 * 4));
    BAKER_CHECK(left.size() < rects.size());  // every rect fits an empty page (size >= maxSide)
    rects.swap(left);
    ++out.pages;
  }
  double pageTexels = 0.0;
  for (int h : out.pageHeight) pageTexels += double(size) * h;
  out.fill = double(out.coveredTexels) / pageTexels;
}

glm::dvec2 atlasUV(const Lightmaps& maps, SurfaceId s, glm::dvec2 q) {
  const SurfaceLightmap& m = maps.surfaces[s];
  const glm::dvec2 px = glm::dvec2(m.atlasX, m.atlasY) + (q - m.origin) / m.texelSize;
  return {px.x / maps.atlasSize, px.y / maps.pageHeight[m.page]};
}

std::vector<float> atlasPage(const Lightmaps& maps, uint32_t page, bool radiosity) {
  const int size = maps.atlasSize;
  std::vector<float> img(size_t(size) * size_t(maps.pageHeight[page]) * 3, 0.0f);
  const std::vector<glm::vec3>& src = radiosity ? maps.B : maps.H;
  for (const SurfaceLightmap& m : maps.surfaces) {
    if (m.page != page) continue;
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i) {
        const glm::vec3 v = src[m.firstTexel + size_t(j) * m.width + i];
        float* px = &img[(size_t(m.atlasY + j) * size + size_t(m.atlasX + i)) * 3];
        px[0] = v.x;
        px[1] = v.y;
        px[2] = v.z;
      }
  }
  return img;
}

}  // namespace baker
