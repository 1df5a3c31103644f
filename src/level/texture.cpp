// Texture lookup with glTF sampler semantics (wrap modes, bilinear or nearest), used to
// average reflectance and emission textures over patches.
#include <cmath>

#include "level/level.h"

namespace baker {
namespace {

int wrapIndex(int i, int n, Wrap mode) {
  switch (mode) {
    case Wrap::Clamp:
      return i < 0 ? 0 : (i >= n ? n - 1 : i);
    case Wrap::Mirror: {
      int period = 2 * n;
      int m = ((i % period) + period) % period;
      return m < n ? m : period - 1 - m;
    }
    default:
      return ((i % n) + n) % n;
  }
}

glm::dvec3 texel(const Texture& t, int x, int y) {
  x = wrapIndex(x, t.width, t.wrapS);
  y = wrapIndex(y, t.height, t.wrapT);
  const float* p = &t.rgb[(size_t(y) * t.width + x) * 3];
  return {p[0], p[1], p[2]};
}

}  // namespace

glm::dvec3 sampleTexture(const Texture& t, glm::dvec2 uv) {
  if (t.width <= 0 || t.height <= 0) return glm::dvec3(1.0);
  // Keep the coordinate in a range where floor() is exact; repeat wrapping makes this lossless.
  const double x = uv.x * t.width - 0.5, y = uv.y * t.height - 0.5;
  if (!std::isfinite(x) || !std::isfinite(y)) return texel(t, 0, 0);
  if (t.nearest)
    return texel(t, int(std::floor(x + 0.5)) % (1 << 30), int(std::floor(y + 0.5)) % (1 << 30));
  const double fx = std::floor(x), fy = std::floor(y);
  const int x0 = int(std::fmod(fx, double(1 << 30))), y0 = int(std::fmod(fy, double(1 << 30)));
  const double tx = x - fx, ty = y - fy;
  return (1 - ty) * ((1 - tx) * texel(t, x0, y0) + tx * texel(t, x0 + 1, y0)) +
         ty * ((1 - tx) * texel(t, x0, y0 + 1) + tx * texel(t, x0 + 1, y0 + 1));
}

}  // namespace baker
