// Lightmaps: one texel grid per surface in the surface's own frame, lit per texel, packed into
// atlas pages and written out (EXR of linear irradiance H, tone-mapped PNG, a baked .glb whose
// surfaces show B = E + rho H in any viewer, a preview picture).
//
// Per texel: H = direct + indirect. Direct light is computed at every sample point by the light
// module (light/light.h: texel emitters and punctual lights, with shadows), before the solve, so
// that the patches can take theirs from the same points (TexelDirect). Indirect light is the
// solution's H minus the solver's own direct part (Radiosity::Hdirect), as a PatchField, so it is
// smooth and never blocky. Emitters left out of the texel set stay in the indirect part at patch
// resolution (DirectSplit says which).
//
// Steps, one file each: layout.cpp (texel grids), texels.cpp (coverage and lighting of one
// surface: direct before the solve, the rest after), field.cpp (PatchField), dilate.cpp,
// atlas.cpp (packing, pages), outputs.cpp (files).
//
// Needs: Level, Surfaces, Patches (with their grids), an Occluder; after the solve a Radiosity
// with Hdirect. Gives: TexelDirect, then Lightmaps (texel arrays per surface, atlas placement),
// and files on request.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "bspray/occluder.h"
#include "bspray/portals.h"
#include "common/parallel.h"
#include "level/level.h"
#include "light/light.h"
#include "patch/patch.h"
#include "solver/solver.h"
#include "surface/surface.h"

namespace baker {

// The most rays one gather record may take (a 256 x 256 fan).
inline constexpr int kMaxGatherRays = 65536;

struct LightmapSettings {
  double texelSize = 0.0;          // texel edge, level units; 0 = defaultTexelSize()
  double texelsPerLevel = 131072;  // the default's target: texelSize = sqrt(area / this)
  int supersample = 1;             // N x N sample points per texel (against jagged shadow edges)
  int padding = 1;     // texels of border around each surface's lightmap, filled by dilation
  int maxSize = 1024;  // longest side of one surface's lightmap, padding excluded
  int atlasSize = 0;   // atlas page side in texels; 0 = the smallest power of two that fits
  // Average per-texel cost (rays + polygon edges) allowed for the texel emitters; emitters
  // beyond it stay in the patch solution. 512: a quarter of a million texels cost about 1.3e8
  // operations, seconds on two cores. Infinite (--simulate-all) lights every emitter per texel.
  double texelEmitterBudget = 512.0;
  int emitterPoints = 4;         // visibility points spread over each texel emitter surface (4x as
                                 // many where they disagree: the penumbra)
  bool blendSmoothEdges = true;  // the indirect field continuous across SmoothEdges (field.cpp)
  // The final gather (gather.cpp): rays per record (0: none, the texels take the indirect field
  // alone), the records' spacing (Ward's a: a record reaches spacing x the harmonic mean
  // distance of what its rays met) and the passes over the records' rays.
  int gatherRays = 256;
  double gatherSpacing = 0.15;
  int gatherPasses = 3;
  // The records' kept rays (4 bytes a ray) may take up to this; beyond it (texels far smaller
  // than the default's) each record sums its rays once as it traces them and the gather makes
  // one pass, with a warning. Pandora's default bake keeps 41 MB.
  double gatherKeptRayBytes = 1024.0 * 1024.0 * 1024.0;
  uint64_t seed = 1;  // the final gather's random numbers (the bake's --seed)
};

struct SurfaceLightmap {
  int width = 0, height = 0;  // texels, padding included
  double texelSize = 0.0;     // may exceed the global one where maxSize capped it
  glm::dvec2 origin{0.0};     // (u, v) of texel (0, 0)'s lower-left corner in the surface frame
  uint64_t firstTexel = 0;    // into Lightmaps::H and friends, row-major, row 0 at v = origin.y
  uint32_t page = 0;          // atlas page and the texel position of (0, 0) in it
  int atlasX = 0, atlasY = 0;
};

// Seams (seams.cpp): an edge two surfaces share whose normals differ by less than
// kSmoothEdgeDegrees, where the true irradiance is continuous to within the crease's cosine.
inline constexpr double kSmoothEdgeDegrees = 10.0;
struct SmoothEdge {
  SurfaceId a = 0, b = 0;
  glm::dvec3 from{0.0}, to{0.0};
};
// The jump of H across the edges, at points a texel apart along each: per point the largest
// channel's |H_a - H_b| over their mean (floor: 1% of the mean covered texel's H).
struct SeamStats {
  uint64_t edges = 0, points = 0;
  uint64_t separatedEdges = 0;  // shallow shared edges with a wall on them: not seams
  double maxJump = 0.0, p95Jump = 0.0, medianJump = 0.0;
  SmoothEdge worst;
  glm::dvec3 worstPoint{0.0};
};

// glTF UV (v = 0 at the top row) of surface point q (in the surface frame) in its atlas page.
struct Lightmaps;
glm::dvec2 atlasUV(const Lightmaps& maps, SurfaceId s, glm::dvec2 q);

struct Lightmaps {
  std::vector<SurfaceLightmap> surfaces;  // one per Surface
  std::vector<glm::vec3> H;               // irradiance per texel (padding filled by dilation)
  std::vector<glm::vec3> B;               // exitance E + rho H per texel
  std::vector<float> coverage;            // share of the texel inside the surface (0 = padding)
  double texelSize = 0.0;                 // as used (the global value)
  int atlasSize = 0;                      // page width (packing square); each page is cropped
  std::vector<int> pageHeight;            // to the rows it uses (a multiple of 4)
  uint32_t pages = 0;
  double fill = 0.0;  // covered texels / page texels
  uint64_t coveredTexels = 0, samples = 0, shadowRays = 0;
  // Covered texels whose every sample point lies inside a solid (the floor under a block): never
  // seen, so filled from their visible neighbours by dilation, as padding is.
  uint64_t hiddenTexels = 0;
  // The final gather: its records, rays per record, rays in all, and its time.
  uint64_t gatherRecords = 0, gatherRays = 0;
  uint32_t gatherRaysPerRecord = 0;
  double gatherSeconds = 0.0;
  std::vector<std::string> warnings;
  SeamStats seams;  // measured after packing (seams.cpp)
};

// sqrt(total area / 2^17), two significant digits: about 130 thousand covered texels on any level
// (the Cornell box: 3.8 mm texels, 145 across a wall), baked in well under a second there.
double defaultTexelSize(const Surfaces& surfaces, double texelsPerLevel = 131072);

// The indirect light of the patch solution as a smooth field over each surface: per patch
// H - Hdirect (never negative), carried by the patch's exposed part only (a patch half under a
// block received its flux on its visible half, so its H is divided by its exposed share, as
// exposedEyes measured it for the hemicubes: Occluder::enclosed at 4 x 4 sub-points), averaged onto
// the vertices of the patch grid and interpolated bilinearly (Cohen & Wallace 1993, sec. 9.2:
// "vertex radiosities by averaging the adjacent elements"); at a surface's edge, a least-squares
// plane through the cells nearby instead, so a falloff towards a corner is not flattened by half a
// cell.
class PatchField {
 public:
  // `share`: per patch its exposed share (HemicubeEyes::share; empty: every patch wholly
  // exposed). `smoothEdges`: where the field is blended with the neighbour's (field.cpp, at()).
  PatchField(const Surfaces& surfaces, const Patches& patches, const Radiosity& solution,
             const std::vector<double>& share, unsigned threads,
             const std::vector<SmoothEdge>& smoothEdges = {});
  // Indirect H at point q (surface frame) of surface s.
  glm::dvec3 at(SurfaceId s, glm::dvec2 q) const;

 private:
  glm::dvec3 ownAt(SurfaceId s, glm::dvec2 q) const;  // from surface s's patches alone
  double exposedShare(PatchId p) const { return share_.empty() ? 1.0 : share_[p]; }

  const Surfaces& surfaces_;
  const Patches& P_;
  std::vector<SmoothEdge> edges_;
  std::vector<uint32_t> edgeOffsets_, edgeOfSurface_;  // per surface, its edges' indices
  std::vector<double> share_;                          // per patch (may be empty: all 1)
  std::vector<glm::dvec3> indirect_;                   // per patch
  std::vector<uint64_t> vertexOffsets_{0};             // per surface, into vertex_ / vertexValid_
  std::vector<glm::dvec3> vertex_;                     // (gx + 1) x (gy + 1) per surface, row-major
  std::vector<uint8_t> vertexValid_;
};

// The lightmaps' first half, before the solve: the texel grids, and the direct light (from
// `split`'s texel emitters and the level's other light sources, light/light.h, bounded by
// `regions`) at every sample point, kept per texel. The same points give the patches they cover
// well (at least three texels across) their direct light, in place of a grid of points of their
// own: the light at the Cornell box's patches is then within 0.02% of a 16 x 16 grid's, where
// the 2 x 2 / 4 x 4 grid was up to 0.24% over (docs, "Patches lit from the texels'
// points"). `exposedShare`:
// per patch, as exposedEyes measured it with `occluder` (empty: no patch lies partly in a solid);
// texel sample points inside a solid are dropped where their patch's share is under 1.
struct TexelDirect {
  Lightmaps maps;                  // laid out, coverage set; H and B still 0
  std::vector<glm::dvec3> direct;  // per texel: mean direct H over its kept sample points
  std::vector<uint64_t> kept;      // per texel: its sub-samples outside every solid (0 with
                                   // coverage and not hidden: the centroid of its largest piece)
  std::vector<uint8_t> hidden;     // per texel: covered, every sample point inside a solid
  // Per patch: 1 where the texels' sample points give its direct light, and that light, the
  // texel emitters' part (carried: the form factors carry them) and the other sources' part
  // (punctual lights, suns); 0 elsewhere. A patch's light is the least-squares plane through the
  // light at its points, taken at its centroid (lightmap.cpp, fitPatchLight).
  std::vector<uint8_t> patchCovered;
  std::vector<glm::dvec3> patchCarried, patchOther;
  uint64_t samples = 0, shadowRays = 0, hiddenTexels = 0;
  double texels = 0.0;  // layoutLightmaps' count, padding included
};
TexelDirect lightTexelsDirect(const Level& level, const Surfaces& surfaces, const Patches& patches,
                              const Occluder& occluder, const std::vector<double>& exposedShare,
                              const DirectSplit& split, const SourceRegions& regions,
                              const LightmapSettings& settings, const RunContext& ctx = {});

// The second half, after the solve: per texel H = its direct light + the PatchField's indirect
// light at the same points, B = E + rho H; dilated into the padding and packed into atlas pages.
// `patches` and `exposedShare` as given to lightTexelsDirect.
Lightmaps finishLightmaps(TexelDirect direct, const Level& level, const Surfaces& surfaces,
                          const Patches& patches, const Radiosity& solution,
                          const Occluder& occluder, const std::vector<double>& exposedShare,
                          const LightmapSettings& settings, const RunContext& ctx = {});

// Both halves in one call (texels of a solution whose patches took their direct light from
// elsewhere).
Lightmaps bakeLightmaps(const Level& level, const Surfaces& surfaces, const Patches& patches,
                        const Radiosity& solution, const Occluder& occluder,
                        const std::vector<double>& exposedShare, const DirectSplit& split,
                        const SourceRegions& regions, const LightmapSettings& settings,
                        const RunContext& ctx = {});

// An atlas page as linear float RGB, atlasSize x pageHeight[page], row 0 at the top (image order).
// `which`: the H or the B texels. Texels no surface uses are black.
std::vector<float> atlasPage(const Lightmaps& maps, uint32_t page, bool radiosity);
// Writes w x h linear float RGB (row 0 at the top) as EXR (zip), atomically.
void writeRgbImage(const std::string& path, int w, int h, const float* rgb);
// Starts loading the image writer (OpenImageIO, 0.36 s of shared libraries) on a background
// thread, so that a command which will write images has it ready when it does.
void preloadImageWriter();

std::vector<SmoothEdge> smoothSharedEdges(const Level& level, const Surfaces& surfaces,
                                          double maxDegrees = kSmoothEdgeDegrees);
// The edges no surface stands on (a partition on the edge separates its sides: their light
// really differs); `separated` counts the others.
std::vector<SmoothEdge> unseparatedEdges(const Surfaces& surfaces, const Occluder& occluder,
                                         const std::vector<SmoothEdge>& edges, double texelSize,
                                         uint64_t* separated);
// H of surface s's lightmap at world point x, read as a renderer's bilinear filter reads it.
glm::dvec3 sampleSurfaceH(const Lightmaps& maps, const Surface& f, SurfaceId s,
                          const glm::dvec3& x);
SeamStats measureSeams(const Surfaces& surfaces, const Lightmaps& maps,
                       const std::vector<SmoothEdge>& edges);

// The exposure that maps the 99th percentile of covered non-emitting texels' B luminance to 0.8
// (tone-mapped PNGs, the baked .glb, the preview); 1 when everything is black.
double autoExposure(const Lightmaps& maps, const Patches& patches, const Surfaces& surfaces);

struct OutputSettings {
  std::string outDir;
  double exposure = 0.0;  // 0 = autoExposure
  bool perSurface = false;
  int previewWidth = 960, previewHeight = 720;
};

struct WrittenFiles {
  std::vector<std::string> files;  // relative to outDir
  double exposure = 1.0;
  std::string previewView;  // "camera '<name>'" or how the default view was chosen
  double imageSeconds = 0.0, glbSeconds = 0.0, previewSeconds = 0.0;
};

// Writes lightmap_<page>.exr (H), lightmap_<page>.png (H tone-mapped), baked_<page>.png (B
// tone-mapped), baked.glb, preview.png and, with perSurface, surfaces/<node>_<surface>.{exr,png}.
// Each file goes to a temporary name first and is renamed.
WrittenFiles writeLightmapOutputs(const Level& level, const Surfaces& surfaces,
                                  const Patches& patches, const Lightmaps& maps,
                                  const OutputSettings& settings);

// Renders the baked level (B tone-mapped as textures) with OSMesa into `rgb` (8-bit sRGB,
// width x height x 3, row 0 at the top) from the level's first camera or a default view.
std::string renderPreview(const Level& level, const Surfaces& surfaces, const Lightmaps& maps,
                          const std::vector<std::vector<uint8_t>>& bakedPages, int width,
                          int height, std::vector<uint8_t>* rgb);

}  // namespace baker
