// Delta form factors of the hemicube (Cohen & Greenberg 1985, "The hemi-cube: a radiosity
// solution for complex environments", eqs. 7 and 8): a pixel of area dA at (x, y, 1) on the top
// face subtends dF = dA / (pi (x^2 + y^2 + 1)^2); at (x, 1, z) on a side face (and by symmetry
// the other three), dF = z dA / (pi (x^2 + z^2 + 1)^2). Midpoint values at pixel centres sum to
// 1 only up to O(1/res^2); the table is normalised so that a closed scene's rows sum to exactly 1.
// Symmetry would let one octant be stored, but at res 1024 the full table is 12 MB, and a full
// table keeps the accumulation loop a plain indexed read.
#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "common/error.h"
#include "hemicube/hemicube.h"

namespace baker {

DeltaFormFactors makeDeltaFormFactors(int res) {
  if (res < 2 || res % 2 != 0 || res > 8192)
    throw SettingError("hemicube_res", fmt::format("{} must be even and in [2, 8192]", res));
  DeltaFormFactors d;
  d.resolution = res;
  d.top.resize(size_t(res) * res);
  d.side.resize(size_t(res) * (res / 2));
  const double h = 2.0 / res, dA = h * h, invPi = 1.0 / std::numbers::pi;
  // Sum in a fixed order; pairwise is unnecessary here (terms are of one magnitude, <= 4e6 of
  // them).
  double sum = 0.0;
  for (int y = 0; y < res; ++y) {
    const double py = -1.0 + (y + 0.5) * h;
    for (int x = 0; x < res; ++x) {
      const double px = -1.0 + (x + 0.5) * h;
      const double r = px * px + py * py + 1.0;
      sum += d.top[size_t(y) * res + x] = dA * invPi / (r * r);
    }
  }
  double sideSum = 0.0;
  for (int z = 0; z < res / 2; ++z) {
    const double pz = (z + 0.5) * h;
    for (int x = 0; x < res; ++x) {
      const double px = -1.0 + (x + 0.5) * h;
      const double r = px * px + pz * pz + 1.0;
      sideSum += d.side[size_t(z) * res + x] = pz * dA * invPi / (r * r);
    }
  }
  d.rawSum = sum + 4.0 * sideSum;
  const double inv = 1.0 / d.rawSum;
  for (double& v : d.top) v *= inv;
  for (double& v : d.side) v *= inv;
  return d;
}

}  // namespace baker
