// Private to src/lightmap: the steps bakeLightmaps runs, in order.
#pragma once
#include <cstdint>
#include <vector>

#include "lightmap/lightmap.h"

namespace baker {

// Step 1 (layout.cpp): a texel grid per surface in its frame (texel size, capped by maxSize with
// a warning), H / B / coverage arrays allocated. Throws ComputeError above 2e8 texels.
// Returns the number of texels, padding included.
double layoutLightmaps(const Level& level, const Surfaces& surfaces,
                       const LightmapSettings& settings, Lightmaps* out);

// Step 2 (field.cpp): PatchField, declared in lightmap.h.

// Step 3 (texels.cpp): one surface's covered texels: N x N sample points inside the surface,
// each lit by the light sources (direct) and the field (indirect); B = E + rho H from the
// material at the texel. Per-thread scratch in `scratch`.
// Per texel of one surface: covered area, covered sub-samples and the largest covered piece.
struct Coverage {
  std::vector<double> area;          // covered area per texel
  std::vector<uint64_t> mask;        // covered sub-samples (N x N <= 64)
  std::vector<glm::dvec2> centroid;  // of the largest covered piece
  std::vector<double> bestPiece;     // its area
  std::vector<uint32_t> triangle;    // the surface triangle of that piece (texture lookups)
};

// Per-thread buffers reused from surface to surface.
struct TexelScratch {
  Coverage coverage;
  Receiver receiver;
  LightScratch light;
  std::vector<glm::dvec2> points;
  std::vector<uint8_t> hidden;  // per texel of the surface last lit: every sample inside a solid
};

struct SurfaceTexelStats {
  uint64_t rays = 0, samples = 0, hidden = 0;
};
SurfaceTexelStats lightSurfaceTexels(const Level& level, const Surfaces& surfaces, SurfaceId s,
                                     const LightSources& lights, const PatchField& field,
                                     const Occluder& occluder, const LightmapSettings& settings,
                                     double maxReflectance, TexelScratch& scratch, Lightmaps* out);

// Step 4 (dilate.cpp): each pass gives every empty texel of surface s (not covered, or
// `hidden`: per texel of s, may be empty) with filled 8-neighbours their mean, until nothing
// changes.
void dilateSurface(const SurfaceLightmap& m, const std::vector<uint8_t>& hidden, Lightmaps* out);

// Step 5 (atlas.cpp): atlas pages by skyline packing; `texels` from layoutLightmaps.
void packAtlas(const LightmapSettings& settings, double texels, Lightmaps* out);

}  // namespace baker
