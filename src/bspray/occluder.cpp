// What is common to every occluder: the test that a level needs none (occluder.h).
#include "bspray/occluder.h"

namespace baker {

bool nothingCanShadow(const Level& level, const Surfaces& surfaces, double tolerance) {
  for (const PunctualLight& l : level.lights)
    if (l.type == LightType::Directional) return false;
  for (const Surface& s : surfaces.surfaces) {
    for (const glm::dvec3& v : level.cornerPosition)
      if (glm::dot(s.normal, v) - s.offset < -tolerance) return false;
    for (const PunctualLight& l : level.lights)
      if (!(glm::dot(s.normal, l.position) - s.offset > tolerance)) return false;
  }
  return true;
}

}  // namespace baker
