// Punctual lights (KHR_lights_punctual, glTF 2.0 extension spec, "Inner and Outer Cone Angles"
// and "Range Property").
#include "solver/punctual.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/parallel.h"
#include "hemicube/hemicube.h"

namespace baker {

glm::dvec3 punctualIrradiance(const PunctualLight& l, const glm::dvec3& x, const glm::dvec3& n,
                              glm::dvec3* toLight, double* distance) {
  if (l.type == LightType::Directional) {
    *toLight = -l.direction;
    *distance = std::numeric_limits<double>::infinity();
    const double c = glm::dot(n, *toLight);
    return c > 0.0 ? l.intensity * l.color * c : glm::dvec3(0.0);
  }
  const glm::dvec3 d = l.position - x;
  const double r2 = glm::dot(d, d);
  *toLight = glm::dvec3(0.0);
  *distance = 0.0;
  if (!(r2 > 0.0)) return glm::dvec3(0.0);
  const double r = std::sqrt(r2);
  *toLight = d / r;
  *distance = r;
  const double c = glm::dot(n, *toLight);
  if (c <= 0.0) return glm::dvec3(0.0);
  double att = 1.0 / r2;
  if (l.range > 0.0) {
    const double q = r / l.range;
    const double w = std::clamp(1.0 - q * q * q * q, 0.0, 1.0);
    att *= w * w;
  }
  if (l.type == LightType::Spot) {
    const double cd = glm::dot(l.direction, -*toLight);
    const double cosOuter = std::cos(l.outerCone), cosInner = std::cos(l.innerCone);
    const double scale = 1.0 / std::max(1e-3, cosInner - cosOuter);
    const double a = std::clamp((cd - cosOuter) * scale, 0.0, 1.0);
    att *= a * a;
  }
  return l.intensity * l.color * (c * att);
}

std::vector<glm::dvec3> directPunctualIrradiance(const Level& level, const Patches& P,
                                                 const Occluder& occ, int samples,
                                                 unsigned threads) {
  if (level.lights.empty()) return {};
  std::vector<glm::dvec3> H(P.size(), glm::dvec3(0.0));
  const int k = subSampleGrid(samples);
  const double far = 2.0 * level.size() + 1.0;
  parallelFor(P.size(), threads, [&](size_t i, unsigned) {
    std::vector<SubSample> pts;
    patchSubSamples(P, PatchId(i), k, &pts);
    glm::dvec3 sum(0.0);
    for (const SubSample& s : pts)
      for (const PunctualLight& l : level.lights) {
        glm::dvec3 dir(0.0);
        double dist = 0.0;
        const glm::dvec3 e = punctualIrradiance(l, s.point, P.normal[i], &dir, &dist);
        if (e == glm::dvec3(0.0)) continue;
        const double reach = std::isfinite(dist) ? dist : far;
        if (!occ.occludedRay(s.point, dir, reach)) sum += s.weight * e;
      }
    H[i] = sum;
  });
  return H;
}

}  // namespace baker
