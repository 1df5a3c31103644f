// A bounding-volume hierarchy over the patches, for hemicubes that draw only what they can see
// (issue 15). The topology comes from Embree's SAH builder (rtcBuildBVH, binary); the bounds
// are recomputed in double from the patches' own vertices, so a node's box really contains every
// piece below it and a cull against it is conservative.
//
// Needs: Patches (pieces, vertices). Gives: flat arrays (STYLE.md), leaves holding runs of an
// index permutation.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "patch/patch.h"

namespace baker {

struct PatchBvh {
  // Per node: its bounding sphere (centre of its box, half the box's diagonal), whether it is a
  // leaf, its two children when it is not (node indices), and the patches below it,
  // order[start .. start + size) (leaves are numbered depth-first).
  std::vector<glm::dvec3> centre;
  std::vector<double> radius;
  std::vector<uint8_t> leaf;
  std::vector<uint32_t> first, second;
  std::vector<uint32_t> start, size;
  std::vector<PatchId> order;
  // Per inner node, for front-to-back order: the axis its children's centres differ most along,
  // the midpoint between them there, and whether the first child's centre is the lower one.
  std::vector<uint8_t> axis, firstBelow;
  std::vector<double> split;
  bool empty() const { return centre.empty(); }
};

// Leaves of at most `maxLeaf` patches.
PatchBvh buildPatchBvh(const Patches& patches, unsigned maxLeaf = 4);

}  // namespace baker
