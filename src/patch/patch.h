// Patches: each surface cut into cells of a grid in its frame, no larger than the patch size,
// each cell clipped exactly against the surface's triangles. A patch is one or more convex
// polygons ("pieces") on its surface; it carries its true area, centroid, normal, and the
// material's reflectance and emission averaged over it (textures included).
//
// Needs: Level, Surfaces. Gives: Patches as parallel arrays indexed by PatchId.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "surface/surface.h"

namespace baker {

using PatchId = uint32_t;
inline constexpr PatchId kInvalidPatch = ~0u;

struct PatchSettings {
  double patchSize = 0.0;         // largest cell edge, level units; 0 = defaultPatchSize()
  double patchesPerLevel = 1000;  // the default's target: patchSize = sqrt(area / this)
  double maxReflectance = 0.99;   // SPEC.md: reflectance above this is clamped, with a warning
  // Error-driven refinement (refine.h): per surface, per cell of its grid (row-major, v outer),
  // 1, 2 or 4: the cell is cut into that many patches along each side. Empty: every cell 1.
  std::vector<std::vector<uint8_t>> cellSplit;
};

struct Patches {
  // Per patch (parallel arrays).
  std::vector<SurfaceId> surface;
  std::vector<NodeId> node;
  std::vector<double> area;
  std::vector<glm::dvec3> centroid, normal;
  std::vector<glm::dvec3> reflectance, emission;  // rho (clamped), E
  std::vector<uint8_t> sky;                       // 1: a Quake sky face (Material::sky)
  std::vector<uint8_t> split;  // the split of the grid cell it came from (1: the cell's one patch)

  // Geometry in CSR form: patch p owns pieces [pieceOffsets[p], pieceOffsets[p+1]); piece q
  // owns vertices [vertexOffsets[q], vertexOffsets[q+1]) of `vertices` (world space, convex,
  // counter-clockwise from the front).
  std::vector<uint32_t> pieceOffsets{0};
  std::vector<uint32_t> vertexOffsets{0};
  std::vector<glm::dvec3> vertices;

  // Per surface: its patches are [surfacePatchOffsets[s], surfacePatchOffsets[s+1]).
  std::vector<uint32_t> surfacePatchOffsets{0};
  // Per surface: the patch grid, gridSize[s] = (nu, nv) cells over the surface's (u, v) bounds,
  // and the patch of each cell (row-major, v outer) at [cellOffsets[s], cellOffsets[s+1]) of
  // cellPatch: kInvalidPatch where the surface does not reach, the merged-into patch for a
  // sliver cell. Lightmaps interpolate patch values over this grid.
  // A surface with split cells (PatchSettings::cellSplit) has a grid gridFactor[s] times finer
  // than the patch size's, so that every patch covers whole cells of it.
  std::vector<glm::ivec2> gridSize;
  std::vector<uint8_t> gridFactor;
  std::vector<uint64_t> cellOffsets{0};
  std::vector<PatchId> cellPatch;

  double patchSize = 0.0;       // as used
  double maxReflectance = 0.0;  // the clamp applied to reflectance (textures too), as used
  uint64_t mergedSlivers = 0;   // cells merged into a neighbour
  uint64_t mergedPieces = 0;    // clipped pieces joined into a convex neighbour of the same patch
  std::vector<std::string> warnings;

  size_t size() const { return area.size(); }
};

// sqrt(total area / 1000) (or another count), two significant digits: about a thousand patches on
// any level, whatever its units, before every surface's minimum of one. Patches carry the indirect
// light only (lightmaps recompute direct light per texel), which is smooth, so a coarse solve
// is enough by default; sweeps over --patch-size show what finer costs (docs/measurements.md).
double defaultPatchSize(const Surfaces& surfaces, double patchesPerLevel = 1000);

Patches buildPatches(const Level& level, const Surfaces& surfaces, const PatchSettings& settings);

// The patches with keep[p] set, in their order, with their pieces; surfaces keep their ids (a
// surface may keep no patch) and grid cells of dropped patches become kInvalidPatch. oldOf[q] is
// new patch q's index in `from`. For solving only the patches light can reach (issue 7).
Patches subsetPatches(const Patches& from, const std::vector<uint8_t>& keep,
                      std::vector<PatchId>* oldOf);

// The indirect irradiance per patch as its exposed part carries it: H - Hdirect, never negative
// (rounding, or a direct estimate above the total), divided by the share of the patch not
// enclosed in a solid (`share`: exposedEyes', Occluder::enclosed at a 4 x 4 grid of sub-points,
// in steps of about 1/16; empty: every patch wholly exposed). A patch half under a block received
// its flux on the visible half alone (the hemicube never saw the other), but its H spreads that
// flux over its whole area: half the light the visible part gets. A patch with no exposed point
// gets 0. The lightmap field interpolates these; refinement compares them (refine.h).
std::vector<glm::dvec3> exposedIndirect(const Patches& patches, const std::vector<glm::dvec3>& H,
                                        const std::vector<glm::dvec3>& Hdirect,
                                        const std::vector<double>& share);

// The patch of surface s whose grid cell holds point q (surface frame; clamped into the grid):
// the cell's patch, the merged-into one for a sliver cell, kInvalidPatch where the surface does
// not reach the cell. Texels read the patch field through it.
PatchId patchAtPoint(const Surfaces& surfaces, const Patches& patches, SurfaceId s, glm::dvec2 q);

// Sub-patch sample points: the patch cut by a k x k grid aligned with its longest edge, each
// non-empty sub-cell giving its centroid and its share of the patch's area (a midpoint rule
// with area weights, second order in the sub-cell size). k = 1 gives the centroid alone.
struct SubSample {
  glm::dvec3 point;
  double weight;  // sums to 1 over a patch
};
void patchSubSamples(const Patches& patches, PatchId p, int k, std::vector<SubSample>* out);
// The same count of points placed by the Gauss-Legendre rule (k = 2 or 4 per axis) where the
// patch is the whole rectangle of its frame (a full grid cell), else patchSubSamples' points:
// exact for light varying as a cubic across the patch, where sub-cell centroids are exact for a
// linear one only. For means of smooth light over a patch (its direct light).
void patchGaussSamples(const Patches& patches, PatchId p, int k, std::vector<SubSample>* out);
// k for `samples` hemicubes per patch; samples must be a square (1, 4, 9, 16, ...).
int subSampleGrid(int samples);

}  // namespace baker
