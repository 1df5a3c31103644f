// What is common to every occluder: the test that a level needs none (occluder.h).
#include "bspray/occluder.h"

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

}  // namespace baker
