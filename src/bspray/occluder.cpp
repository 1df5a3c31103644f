// What is common to every occluder: the test that a level needs none, and a level's own solids
// answering enclosed() (occluder.h).
#include "bspray/occluder.h"

#include "common/numeric.h"

namespace baker {

bool nothingCanShadow(const Level& level, const Surfaces& surfaces,
                      const std::vector<LightPoint>& lights, double tolerance) {
  for (const LightPoint& l : lights)
    if (l.atInfinity) return false;
  for (const Surface& s : surfaces.surfaces) {
    for (const glm::dvec3& v : level.cornerPosition)
      if (glm::dot(s.normal, v) - s.offset < -tolerance) return false;
    for (const LightPoint& l : lights)
      if (!(glm::dot(s.normal, l.position) - s.offset > tolerance)) return false;
  }
  return true;
}

void useLevelSolids(const Level& level, Occluder* occ) {
  const double probe = 2.0 * eps::kRayOffsetRelative * level.size();
  if (!level.solids.empty()) {
    occ->useSolids(std::make_shared<const SolidIndex>(level.solids), probe, true);
    return;
  }
  std::vector<ConvexVolume> meshes = closedConvexMeshes(level);
  if (!meshes.empty())
    occ->useSolids(std::make_shared<const SolidIndex>(std::move(meshes)), probe, false);
}

}  // namespace baker
