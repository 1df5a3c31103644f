// Error-driven refinement of the patches: after a solve, the cells of a surface's grid where
// its indirect light jumps between neighbouring patches by more than a share of the surface's
// mean are cut into 2 x 2 patches (and again, to 4 x 4, on a second pass), and the level is
// solved again. The indirect field the lightmaps interpolate (texels recompute direct light
// themselves) is only as fine as the patches; where it rises or falls across a patch (a
// block's faces over the floor, the floor in a block's shadow, a wall's foot), texels there
// were off by 10-40% (docs/measurements.md, issue 12). Cells whose light is smooth keep their
// one patch. Measured: on the Cornell box ahead of uniform patches per patch, about even per
// second (the first solve is paid again); off by default.
//
// Needs: Patches (their grids), a solution's H and Hdirect per patch. Gives: the cell splits
// for PatchSettings::cellSplit, and the jumps that chose them.
#pragma once
#include <glm/glm.hpp>
#include <vector>

#include "patch/patch.h"

namespace baker {

struct RefinementSettings {
  int passes = 0;           // solves after the first, each refining what the last one showed
  double threshold = 0.15;  // a jump above this share of the surface's mean indirect H refines
  double maxGrowth = 4.0;   // patches at most this times the first solve's count
};

struct Refinement {
  std::vector<double> jump;  // per surface: largest neighbour jump / mean indirect H (0: none)
  std::vector<std::vector<uint8_t>> cellSplit;  // for the next solve (PatchSettings::cellSplit)
  uint64_t cellsRefined = 0;                    // cells whose split grows
  std::vector<uint64_t> surfaceCells;           // per surface: of them, on that surface
  uint64_t cellsAbove = 0;  // cells with a jump above the threshold (refined or not)
};

// Per surface, the relative jump of indirect irradiance (H - Hdirect, channel sums, on the
// exposed part of patches partly inside a solid: / share) between patches adjacent in the
// surface's grid, against the surface's area-weighted mean (floored at 1% of the level's, so a
// dark surface does not refine on noise). Both cells of a jump above `threshold` are split
// twice as finely as now (`cellSplit`: the current splits, empty: none), the largest jumps
// first, while the patch count stays within maxGrowth times `firstPatches`.
Refinement chooseRefinement(const Patches& patches, const std::vector<glm::dvec3>& H,
                            const std::vector<glm::dvec3>& Hdirect,
                            const std::vector<double>& share,
                            const std::vector<std::vector<uint8_t>>& cellSplit, size_t firstPatches,
                            const RefinementSettings& settings);

}  // namespace baker
