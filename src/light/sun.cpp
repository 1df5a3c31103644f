// A Quake sun (ericw-tools light.rst: worldspawn _sunlight, _sun_mangle, _sunlight_color): a
// directional light without falloff whose light reaches a point only where the first surface
// toward the sun is sky, as ericw-tools' light traces it (a sun ray "hits sky"). The angle factor
// is ericw's, (1 - anglescale) + anglescale cos, in its light units.
//
// The test needs the closest surface along the ray, not only whether something blocks it, so the
// suns share one Embree scene of their own, built only on maps that have a sun and sky faces;
// the level's shadow occluder (BSP or Embree) answers every other ray.
#include <memory>

#include "light/light.h"
#include "light/sources.h"

namespace baker {

namespace {

class SunSource final : public LightSource {
 public:
  SunSource(const PunctualLight& light, std::shared_ptr<const EmbreeOccluder> scene,
            const Patches& patches)
      : light_(light), scene_(std::move(scene)), patches_(patches) {}

  // Every receiver may see sky; the rays decide.
  void select(SurfaceId, std::vector<uint32_t>* parts) const override { *parts = {0}; }

  void addIrradiance(const glm::dvec3& x, const glm::dvec3& n, const std::vector<uint32_t>& parts,
                     ShadowRays& rays, LightScratch&, glm::dvec3* sum) const override {
    if (parts.empty()) return;
    const glm::dvec3 toSun = -light_.direction;
    const double c = glm::dot(n, toSun);
    if (c <= 0.0) return;  // the sun is behind the surface
    ++rays.traced;
    const PatchId hit = scene_->firstHit(x, toSun);
    if (hit == kInvalidId || !patches_.sky[hit]) return;
    *sum += light_.intensity * light_.color * ((1.0 - light_.angleScale) + light_.angleScale * c);
  }

  bool carriedByFormFactors() const override { return false; }

 private:
  const PunctualLight& light_;
  std::shared_ptr<const EmbreeOccluder> scene_;
  const Patches& patches_;
};

bool hasSkyPatches(const Patches& patches) {
  for (uint8_t s : patches.sky)
    if (s) return true;
  return false;
}

}  // namespace

void addSunSources(const Level& level, const Patches& patches, LightSources* out) {
  std::shared_ptr<const EmbreeOccluder> scene;
  for (const PunctualLight& l : level.lights) {
    if (!l.throughSky) continue;
    if (!hasSkyPatches(patches)) return;  // no way in: no sun work (the plan says so)
    if (!scene) scene = std::make_shared<const EmbreeOccluder>(patches, level.size());
    out->sources.push_back(std::make_unique<SunSource>(l, scene, patches));
  }
}

}  // namespace baker
