// Private to src/light: how the source kinds are made, and the region look-up they share.
#pragma once
#include <memory>
#include <vector>

#include "light/light.h"

namespace baker {

// The regions of item k, or the empty list (unknown: bounds nothing) when none were found.
inline const std::vector<uint32_t>& regionsOf(const std::vector<std::vector<uint32_t>>& all,
                                              size_t k) {
  static const std::vector<uint32_t> kUnknown;
  return all.empty() ? kUnknown : all[k];
}

// One source per emitting surface with texel emitters (split), in surface order.
void addEmitterSources(const Level& level, const Surfaces& surfaces, const Patches& patches,
                       const DirectSplit& split,
                       const std::shared_ptr<const SourceRegions>& regions, int emitterPoints,
                       LightSources* out);
// Every light source of the level that is not a surface, in a fixed order (its punctual lights,
// then its suns). A new kind of source is added here.
void addLevelLights(const Level& level, const Patches& patches,
                    const std::shared_ptr<const SourceRegions>& regions, LightSources* out);
// One source per KHR_lights_punctual light (or Quake light entity), in the level's order; suns
// (PunctualLight::throughSky) are not among them.
void addPunctualSources(const Level& level, const std::shared_ptr<const SourceRegions>& regions,
                        LightSources* out);
// One source per Quake sun, in the level's order, when some patch is sky (none otherwise: no
// light can enter).
void addSunSources(const Level& level, const Patches& patches, LightSources* out);

}  // namespace baker
