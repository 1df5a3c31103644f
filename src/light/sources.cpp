// The light sources of a level in their fixed order, the direct light on a receiving surface,
// and the direct term H0 of the patch solution (the sources the form factors do not carry).
#include "light/sources.h"

#include <cmath>

#include "common/colour.h"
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
  addDirectIrradiance(lights, receiver, x, n, rays, scratch, sum, sum);
}

void addDirectIrradiance(const LightSources& lights, const Receiver& receiver, const glm::dvec3& x,
                         const glm::dvec3& n, ShadowRays& rays, LightScratch& scratch,
                         glm::dvec3* carried, glm::dvec3* other) {
  for (size_t k = 0; k < lights.sources.size(); ++k) {
    const LightSource& source = *lights.sources[k];
    source.addIrradiance(x, n, receiver.parts[k], rays, scratch,
                         source.carriedByFormFactors() ? carried : other);
  }
}

namespace {

// Per patch: the mean over a k x k grid of sub-patch points (samples = k * k) of the visible
// light of every source, each selected for the patch's surface; rays to infinity `far` long.
// Where the points disagree by more than kRefineSpread of the brightest (a shadow's edge or a
// steep falloff crosses the patch), the mean is taken again over the finer `refine` grid:
// a midpoint rule's error is the variation it misses. Fixed grids, so no dependence on threads.
// Patches with `skip` set are left 0.
std::vector<glm::dvec3> patchIrradiance(const LightSources& sources, const Patches& P,
                                        const Occluder& occ, int samples, int refine, double far,
                                        unsigned threads, const std::vector<uint8_t>& skip) {
  constexpr double kRefineSpread = 0.5;
  std::vector<glm::dvec3> H(P.size(), glm::dvec3(0.0));
  if (sources.sources.empty()) return H;
  const int k = subSampleGrid(samples), kFine = subSampleGrid(std::max(refine, samples));
  // Per worker: the sources selected for the surface of the patch it lit last, and buffers.
  // Selection depends only on the surface, and patches come in surface order; it used to be
  // redone, into new vectors, for every patch.
  struct Worker {
    SurfaceId surface = kInvalidId;
    Receiver receiver;
    std::vector<SubSample> pts;
    LightScratch scratch;
  };
  std::vector<Worker> workers(resolveThreads(threads));
  parallelFor(P.size(), threads, [&](size_t i, unsigned worker) {
    if (!skip.empty() && skip[i]) return;
    Worker& w = workers[worker];
    if (w.surface != P.surface[i]) {
      selectForSurface(sources, P.surface[i], &w.receiver);
      w.surface = P.surface[i];
    }
    const Receiver& receiver = w.receiver;
    std::vector<SubSample>& pts = w.pts;
    LightScratch& scratch = w.scratch;
    patchGaussSamples(P, PatchId(i), k, &pts);
    ShadowRays rays{occ, far};
    glm::dvec3 sum(0.0);
    double lo = INFINITY, hi = 0.0;
    for (const SubSample& s : pts) {
      glm::dvec3 e(0.0);
      addDirectIrradiance(sources, receiver, s.point, P.normal[i], rays, scratch, &e);
      sum += s.weight * e;
      lo = std::min(lo, sum3(e));
      hi = std::max(hi, sum3(e));
    }
    if (kFine > k && hi - lo > kRefineSpread * hi) {
      patchGaussSamples(P, PatchId(i), kFine, &pts);
      sum = glm::dvec3(0.0);
      for (const SubSample& s : pts) {
        glm::dvec3 e(0.0);
        addDirectIrradiance(sources, receiver, s.point, P.normal[i], rays, scratch, &e);
        sum += s.weight * e;
      }
    }
    H[i] = sum;
  });
  return H;
}

}  // namespace

std::vector<glm::dvec3> patchDirectIrradiance(const Level& level, const Patches& P,
                                              const Occluder& occ, int samples, int refine,
                                              unsigned threads, const std::vector<uint8_t>& skip) {
  LightSources all;
  addLevelLights(level, P, std::make_shared<const SourceRegions>(), &all);
  if (all.sources.empty()) return {};
  return patchIrradiance(all, P, occ, samples, refine, 2.0 * level.size() + 1.0, threads, skip);
}

std::vector<glm::dvec3> patchEmitterIrradiance(const Level& level, const Surfaces& surfaces,
                                               const Patches& P, const DirectSplit& split,
                                               const SourceRegions& regions, int emitterPoints,
                                               const Occluder& occ, int samples, int refine,
                                               unsigned threads, const std::vector<uint8_t>& skip) {
  LightSources emitters;
  addEmitterSources(level, surfaces, P, split, std::make_shared<const SourceRegions>(regions),
                    emitterPoints, &emitters);
  return patchIrradiance(emitters, P, occ, samples, refine, 2.0 * level.size() + 1.0, threads,
                         skip);
}

}  // namespace baker
