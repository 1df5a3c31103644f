// The light sources of a level in their fixed order, the direct light on a receiving surface,
// and the direct term H0 of the patch solution (the sources the form factors do not carry).
#include "light/sources.h"

#include <cmath>

#include "common/parallel.h"
#include "light/light.h"

namespace baker {

LightSources makeLightSources(const Level& level, const Surfaces& surfaces, const Patches& patches,
                              const DirectSplit& split, SourceRegions regions, int emitterPoints) {
  auto shared = std::make_shared<const SourceRegions>(std::move(regions));
  LightSources out;
  addEmitterSources(level, surfaces, patches, split, shared, emitterPoints, &out);
  addLevelLights(level, patches, shared, &out);
  return out;
}

void addLevelLights(const Level& level, const Patches& patches,
                    const std::shared_ptr<const SourceRegions>& regions, LightSources* out) {
  addPunctualSources(level, regions, out);
  addSunSources(level, patches, out);
}

void selectForSurface(const LightSources& lights, SurfaceId s, Receiver* out) {
  out->parts.resize(lights.sources.size());
  for (size_t k = 0; k < lights.sources.size(); ++k) lights.sources[k]->select(s, &out->parts[k]);
}

void addDirectIrradiance(const LightSources& lights, const Receiver& receiver, const glm::dvec3& x,
                         const glm::dvec3& n, ShadowRays& rays, LightScratch& scratch,
                         glm::dvec3* sum) {
  for (size_t k = 0; k < lights.sources.size(); ++k)
    lights.sources[k]->addIrradiance(x, n, receiver.parts[k], rays, scratch, sum);
}

std::vector<glm::dvec3> patchDirectIrradiance(const Level& level, const Patches& P,
                                              const Occluder& occ, int samples, unsigned threads) {
  LightSources all;
  addLevelLights(level, P, std::make_shared<const SourceRegions>(), &all);
  std::vector<const LightSource*> direct;
  for (const auto& src : all.sources)
    if (!src->carriedByFormFactors()) direct.push_back(src.get());
  if (direct.empty()) return {};
  std::vector<glm::dvec3> H(P.size(), glm::dvec3(0.0));
  const int k = subSampleGrid(samples);
  const double far = 2.0 * level.size() + 1.0;
  const std::vector<uint32_t> whole{0};  // a patch takes every part of these sources
  parallelFor(P.size(), threads, [&](size_t i, unsigned) {
    std::vector<SubSample> pts;
    patchSubSamples(P, PatchId(i), k, &pts);
    ShadowRays rays{occ, far};
    LightScratch scratch;
    glm::dvec3 sum(0.0);
    // Per point and source, weight times that source's light: the order of the sums is fixed.
    for (const SubSample& s : pts)
      for (const LightSource* src : direct) {
        glm::dvec3 e(0.0);
        src->addIrradiance(s.point, P.normal[i], whole, rays, scratch, &e);
        if (e != glm::dvec3(0.0)) sum += s.weight * e;
      }
    H[i] = sum;
  });
  return H;
}

}  // namespace baker
