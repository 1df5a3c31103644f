// Colour encodings shared by the loaders and the outputs.
#pragma once
#include <cmath>
#include <glm/glm.hpp>

namespace baker {

// The sRGB transfer function's inverse (IEC 61966-2-1): an encoded value in [0, 1] to linear.
inline double srgbToLinear(double c) {
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// The sum of an RGB triple's channels: one number for "how much light" (flux comparisons,
// shooting order), not a luminance.
inline double sum3(const glm::dvec3& v) { return v.x + v.y + v.z; }

}  // namespace baker
