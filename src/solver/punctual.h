// Direct irradiance from KHR_lights_punctual lights at each patch (SPEC.md: intensities read
// radiometrically). Point: I c cos(theta) / r^2; spot: the same times glTF's cone falloff;
// directional: I c cos(theta). A light with a range fades by glTF's recommended window
// clamp(1 - (d / range)^4, 0, 1)^2. Visibility by one shadow ray per sample point.
#pragma once
#include <glm/glm.hpp>
#include <vector>

#include "bspray/occluder.h"
#include "level/level.h"
#include "patch/patch.h"

namespace baker {

// Irradiance at point x with normal n from one light, before visibility; `toLight` receives the
// unit direction and `distance` the distance (infinite for directional lights).
glm::dvec3 punctualIrradiance(const PunctualLight& light, const glm::dvec3& x, const glm::dvec3& n,
                              glm::dvec3* toLight, double* distance);

// H0 per patch: the average over `samples` sub-patch points (a k x k grid) of the visible
// punctual irradiance. Empty when the level has no lights.
std::vector<glm::dvec3> directPunctualIrradiance(const Level& level, const Patches& patches,
                                                 const Occluder& occluder, int samples,
                                                 unsigned threads);

}  // namespace baker
