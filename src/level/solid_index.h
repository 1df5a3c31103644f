// Which of a level's convex solids (a Quake map's brushes) contain a point, answered through a
// uniform grid over their bounds: a point is tested only against the solids whose bounds share
// its cell. The seal flood asks it for points beside every portal, and every occluder's enclosed
// test for texel samples and contact eyes (bspray/occluder.h useLevelSolids): a map's brushes
// (e1m1 has 1,257), or a glTF level's closed convex meshes.
#pragma once
#include <array>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "level/level.h"

namespace baker {

class SolidIndex {
 public:
  explicit SolidIndex(std::vector<ConvexVolume> solids);
  // True when some solid contains p (ConvexVolume::contains: its boundary included).
  bool contains(const glm::dvec3& p) const;

 private:
  // The cell of p on each axis, clamped to the grid: monotone in p, so a solid listed in the
  // cells from its lo's to its hi's is listed in the cell of every point of its bounds.
  std::array<int, 3> cellOf(const glm::dvec3& p) const;
  size_t cellIndex(const std::array<int, 3>& c) const;  // x fastest

  std::vector<ConvexVolume> solids_;
  glm::dvec3 lo_{0.0}, hi_{0.0};  // bounds of every solid
  double cell_ = 1.0;
  std::array<int, 3> dims_{1, 1, 1};
  std::vector<uint32_t> cellStart_, cellSolids_;  // per cell (x fastest), its solids
};

// The closed convex meshes among a level's nodes, as convex solids: a node's triangles whose
// directed edges (exact corner positions) each meet their reverse exactly once, with every
// corner on or behind every triangle's plane (so the mesh faces outward), and no doubleSided
// material (whose faces have no solid side). A glTF level's boxes, pillars and crates, which
// are often sunk into floors and walls; only part of its solid space (a room's walls are not).
std::vector<ConvexVolume> closedConvexMeshes(const Level& level);

}  // namespace baker
