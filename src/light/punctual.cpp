// Punctual lights (KHR_lights_punctual, glTF 2.0 extension spec, "Inner and Outer Cone Angles"
// and "Range Property") as light sources: one shadow ray per point.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "bspray/portals.h"
#include "common/numeric.h"
#include "light/light.h"
#include "light/sources.h"

namespace baker {

// ericw-tools light's GetLightValue: a Quake light entity's value at distance r (its light units;
// 128 is Quake's falloff scale).
double quakeLightValue(const PunctualLight& l, double r) {
  constexpr double kScale = 128.0;
  const double d = std::max(r * l.wait, eps::kTinyPositive);
  switch (l.falloff) {
    case Falloff::QuakeLinear:
      return std::max(0.0, l.intensity - d);
    case Falloff::QuakeInverse:
      return l.intensity * kScale / d;
    case Falloff::QuakeInverseSquare:
      return l.intensity * (kScale / d) * (kScale / d);
    case Falloff::QuakeInverseSquareB:
      return l.intensity * (kScale / (d + kScale)) * (kScale / (d + kScale));
    default:  // infinite, local minimum
      return l.intensity;
  }
}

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
  if (l.falloff != Falloff::InverseSquare) {
    double cone = 1.0;
    if (l.type == LightType::Spot) {  // ericw-tools: full inside _softangle, linear to angle
      const double cd = glm::dot(l.direction, -*toLight);
      const double cosOuter = std::cos(l.outerCone), cosInner = std::cos(l.innerCone);
      if (cd < cosOuter) return glm::dvec3(0.0);
      if (cd < cosInner) cone = (cd - cosOuter) / (cosInner - cosOuter);
    }
    return quakeLightValue(l, r) * cone * l.color * ((1.0 - l.angleScale) + l.angleScale * c);
  }
  double att = 1.0 / r2;
  if (l.range > 0.0) {
    const double q = r / l.range;
    const double w = std::clamp(1.0 - q * q * q * q, 0.0, 1.0);
    att *= w * w;
  }
  if (l.type == LightType::Spot) {
    const double cd = glm::dot(l.direction, -*toLight);
    const double cosOuter = std::cos(l.outerCone), cosInner = std::cos(l.innerCone);
    const double scale = 1.0 / std::max(eps::kSpotConeWidth, cosInner - cosOuter);
    const double a = std::clamp((cd - cosOuter) * scale, 0.0, 1.0);
    att *= a * a;
  }
  return l.intensity * l.color * (c * att);
}

namespace {

class PunctualSource final : public LightSource {
 public:
  PunctualSource(const PunctualLight& light, size_t index,
                 std::shared_ptr<const SourceRegions> regions)
      : light_(light), index_(index), regions_(std::move(regions)) {}

  void select(SurfaceId s, std::vector<uint32_t>* parts) const override {
    parts->clear();
    if (mayShareRegion(regionsOf(regions_->surface, s), regionsOf(regions_->light, index_)))
      parts->push_back(0);
  }

  void addIrradiance(const glm::dvec3& x, const glm::dvec3& n, const std::vector<uint32_t>& parts,
                     ShadowRays& rays, LightScratch&, glm::dvec3* sum) const override {
    if (parts.empty()) return;
    glm::dvec3 dir(0.0);
    double dist = 0.0;
    const glm::dvec3 e = punctualIrradiance(light_, x, n, &dir, &dist);
    if (e == glm::dvec3(0.0)) return;
    if (!rays.occluder.canBlock()) {
      *sum += e;
      return;
    }
    ++rays.traced;
    if (!rays.occluder.occludedRay(x, dir, std::isfinite(dist) ? dist : rays.far)) *sum += e;
  }

  bool carriedByFormFactors() const override { return false; }

 private:
  const PunctualLight& light_;
  size_t index_;
  std::shared_ptr<const SourceRegions> regions_;
};

}  // namespace

std::vector<LightPoint> lightPoints(const Level& level) {
  std::vector<LightPoint> points;
  for (const PunctualLight& l : level.lights)
    points.push_back({l.name, l.position, l.type == LightType::Directional});
  return points;
}

LevelLights describeLevelLights(const Level& level) {
  LevelLights d;
  size_t culled = 0, suns = 0;
  double longest = 0.0;
  // Sky the level's triangles use (a sky material may be left only on faces the outside fill
  // removed): the faces the sun's patches are made from.
  const bool sky = std::any_of(level.triangleMaterial.begin(), level.triangleMaterial.end(),
                               [&](MaterialId m) { return level.materials[m].sky; });
  for (const PunctualLight& l : level.lights) {
    if (l.throughSky) {
      ++suns;
      if (!sky) continue;
    }
    ++d.count;
    d.grey = d.grey && l.color.x == l.color.y && l.color.y == l.color.z;
    // Lights that end at a distance: glTF's range, a Quake light's linear falloff (light / wait).
    const double reach = l.falloff == Falloff::QuakeLinear && l.wait > 0.0 ? l.intensity / l.wait
                         : l.falloff == Falloff::InverseSquare && l.range > 0.0 ? l.range
                                                                                : 0.0;
    if (reach > 0.0) {
      ++culled;
      longest = std::max(longest, reach);
    }
  }
  const size_t points = d.count - (sky ? suns : 0);
  if (points) d.effect = fmt::format("punctual lights ({})", points);
  if (culled)
    d.effect += fmt::format(
        "; {} of them end at a distance (glTF range, Quake linear falloff: at most {:.4g} units): "
        "beyond it a point traces no ray to them",
        culled, longest);
  if (suns && sky)
    d.effect += fmt::format("{}sun ({}): lights a point where the first surface toward it is sky",
                            d.effect.empty() ? "" : "; ", suns);
  if (suns && !sky)
    d.sunSkipped = "the map has a sun but no sky faces: no light can enter, no sun rays traced";
  return d;
}

void addPunctualSources(const Level& level, const std::shared_ptr<const SourceRegions>& regions,
                        LightSources* out) {
  for (size_t k = 0; k < level.lights.size(); ++k)
    if (!level.lights[k].throughSky)
      out->sources.push_back(std::make_unique<PunctualSource>(level.lights[k], k, regions));
}

}  // namespace baker
