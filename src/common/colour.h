// Colour encodings shared by the loaders and the outputs.
#pragma once
#include <cmath>

namespace baker {

// The sRGB transfer function's inverse (IEC 61966-2-1): an encoded value in [0, 1] to linear.
inline double srgbToLinear(double c) {
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

}  // namespace baker
