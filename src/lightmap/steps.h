// Private to src/lightmap: the steps lightTexelsDirect and finishLightmaps run, in order.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "lightmap/lightmap.h"

namespace baker {

// Step 1 (layout.cpp): a texel grid per surface in its frame (texel size, capped by maxSize with
// a warning), H / B / coverage arrays allocated. Throws ComputeError above 2e8 texels.
// Returns the number of texels, padding included.
double layoutLightmaps(const Level& level, const Surfaces& surfaces,
                       const LightmapSettings& settings, Lightmaps* out);

// Step 2 (texels.cpp), before the solve: one surface's covered texels, N x N sample points
// inside the surface, each lit by the light sources (direct) into TexelDirect per texel, and
// into its patch's PatchPoints. Per-thread scratch in `scratch`.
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
  std::vector<int> bits;  // per point, its sub-sample (-1: the centroid of a grazed texel)
};

// One patch's sample points as step 2 finds them, for a least-squares plane through their light:
// with d a point's offset from the patch's centroid (surface frame) and w its area, `moments`
// sums (1, d)(1, d)^T w, and per part (0: the texel emitters, 1: the other sources) `light` sums
// (1, d) w f per channel (columns), `lo` / `hi` the range of f. Points inside a solid count with
// f = 0: the patch's mean spreads over all of it, and the hidden part receives nothing.
struct PatchPoints {
  uint32_t count = 0;
  glm::dmat3 moments{0.0};
  glm::dmat3 light[2] = {glm::dmat3(0.0), glm::dmat3(0.0)};
  glm::dvec3 lo[2] = {glm::dvec3(INFINITY), glm::dvec3(INFINITY)};
  glm::dvec3 hi[2] = {glm::dvec3(0.0), glm::dvec3(0.0)};
  void add(glm::dvec2 d, double w, const glm::dvec3& carried, const glm::dvec3& other);
};

struct SurfaceTexelStats {
  uint64_t rays = 0, samples = 0, hidden = 0;
};
SurfaceTexelStats lightSurfaceDirect(const Level& level, const Surfaces& surfaces, SurfaceId s,
                                     const LightSources& lights, const Patches& patches,
                                     const std::vector<double>& exposedShare,
                                     const Occluder& occluder, const LightmapSettings& settings,
                                     TexelScratch& scratch, TexelDirect* out,
                                     std::vector<PatchPoints>* patchPoints);

// Step 3 (field.cpp), after the solve: PatchField, declared in lightmap.h.

// Step 4 (texels.cpp): H = the direct light of step 2 + the PatchField's
// indirect light at the same points, B = E + rho H from the material at the texel; rho per
// texel into `rho` (for the gather).
void finishSurfaceTexels(const Level& level, const Surfaces& surfaces, SurfaceId s,
                         const PatchField& field, const LightmapSettings& settings,
                         double maxReflectance, const TexelDirect& direct, TexelScratch& scratch,
                         Lightmaps* out, std::vector<glm::vec3>* rho);

// Step 5 (gather.cpp): the final gather. Records over every surface (in `order`, largest first),
// each gathering what the texels of step 4 reflect, correct the indirect light of out's texels
// (H and B) by what they find that the field lacks; across `smoothEdges` both sides' records
// count. Nothing when settings.gatherRays is 0.
struct GatherStats {
  uint64_t records = 0, rays = 0;
  uint32_t raysPerRecord = 0;
};
GatherStats gatherTexels(const Surfaces& surfaces, const Patches& P, const Radiosity& r,
                         const PatchField& field, const TexelDirect& d,
                         const std::vector<glm::vec3>& rho, const LightmapSettings& settings,
                         const std::vector<SmoothEdge>& smoothEdges, double sceneSize,
                         const std::vector<SurfaceId>& order, const RunContext& ctx,
                         Lightmaps* out);

// Step 6 (dilate.cpp): each pass gives every empty texel of surface s (not covered, or
// `hidden`: per texel of every surface, as Lightmaps indexes them) with filled 8-neighbours their
// mean, until nothing changes.
void dilateSurface(const SurfaceLightmap& m, const std::vector<uint8_t>& hidden, Lightmaps* out);

// Step 7 (atlas.cpp): atlas pages by skyline packing; `texels` from layoutLightmaps.
void packAtlas(const LightmapSettings& settings, double texels, Lightmaps* out);

}  // namespace baker
