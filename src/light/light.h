// Every light source, behind one interface, and the direct light they give.
//
// Kinds today: emitting surfaces (their patches, lit per texel by Lambert's contour integral
// times the visible share of points on them) and punctual lights (KHR_lights_punctual: point,
// spot, directional; SPEC.md reads their intensities radiometrically). A new kind (a sun
// entering through sky faces, a sky dome) is one more LightSource in this module and one more
// case in makeLightSources(); the solver, the lightmaps and the plan reach every source only
// through this header.
//
// The direct/indirect split (DirectSplit) is the one contract between the patch solution and
// the texels: texels recompute, per sample point, the light of every punctual source and of the
// emitting patches marked in DirectSplit::texelEmitter; the solver reports that same light as
// Radiosity::Hdirect, and the lightmaps take only H - Hdirect from the patches. Nothing is
// counted twice and nothing is lost.
//
// Needs: Level, Surfaces, Patches, an Occluder for visibility. Gives: irradiance at a point with a
// normal, per patch (the solver's H0) or per receiving surface (texels).
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <string>
#include <vector>

#include "bspray/occluder.h"
#include "level/level.h"
#include "patch/patch.h"
#include "surface/surface.h"

namespace baker {

// Irradiance at x with normal n from one punctual light, before visibility; `toLight` receives
// the unit direction and `distance` the distance (infinite for directional lights). Point:
// I c cos / r^2; spot: times glTF's cone falloff; directional: I c cos; a range fades by glTF's
// window clamp(1 - (d / range)^4, 0, 1)^2.
glm::dvec3 punctualIrradiance(const PunctualLight& light, const glm::dvec3& x, const glm::dvec3& n,
                              glm::dvec3* toLight, double* distance);

// The light sources that are not surfaces, as the plan's rules and the portal flood see them.
std::vector<LightPoint> lightPoints(const Level& level);

// The same sources as the plan counts them: how many, the effect they add, and whether every
// one is grey (equal in all three channels).
struct LevelLights {
  size_t count = 0;
  std::string effect;  // "punctual lights (3)"; empty when there are none
  bool grey = true;
  std::string sunSkipped;  // why a map's sun does no work (no sky faces), or empty
};
LevelLights describeLevelLights(const Level& level);

// Which emitters are lit per point (texels, and the patches' first bounce) and which stay in the
// form factors, and why (see above).
struct DirectSplit {
  std::vector<uint8_t> texelEmitter;  // per patch: 1 = its light is computed per point
  uint32_t texelEmitterSurfaces = 0, patchEmitterSurfaces = 0;
  std::string reason;
  // Per patch: does the patch solution's Hdirect count this patch's emission? Every emitter
  // where no texels are baked (texelEmitter empty), else exactly the texel emitters.
  bool direct(PatchId p) const { return texelEmitter.empty() || texelEmitter[p]; }
};

// Chooses the texel emitters: every emitting surface, brightest flux first, while the average
// per-texel cost (visibility points and polygon edges, weighted by the share of the level each
// emitter can light) stays within `budget`; the dimmer emitters beyond it stay in the patch
// solution, which carries their light at patch resolution. `emitterPoints`: visibility points
// per emitting surface (emitterGrid).
DirectSplit chooseDirectSplit(const Level& level, const Surfaces& surfaces, const Patches& patches,
                              double budget, int emitterPoints);

// k for a k x k grid of visibility points per patch, about `emitterPoints` over surface s.
int emitterGrid(const Patches& patches, SurfaceId s, int emitterPoints);

// Regions of empty space (bspray/portals.h) of the receivers and the sources; empty lists mean
// unknown, which bounds nothing. A source that shares no region with a receiving surface cannot
// light it: every ray between them would be blocked, so none is traced.
struct SourceRegions {
  // Per surface, per patch, and per light in lightPoints(level) order (a new kind of source
  // takes the index its LightPoint has there).
  std::vector<std::vector<uint32_t>> surface, patch, light;
};

// Shadow rays: the occluder, the length of a ray to a source at infinity, the rays traced.
struct ShadowRays {
  const Occluder& occluder;
  double far;  // longer than any segment inside the level
  uint64_t traced = 0;
};

// Per-thread buffers for the sources' evaluation.
struct LightScratch {
  std::vector<double> ff, vis;
  std::vector<glm::dvec3> ends;
  std::vector<uint8_t> blocked;
};

class LightSource {
 public:
  virtual ~LightSource() = default;
  // The parts of this source (an emitting surface's patches; a light's single part 0) that may
  // light some point of receiving surface `s`: conservative, visibility is left to the rays.
  virtual void select(SurfaceId s, std::vector<uint32_t>* parts) const = 0;
  // Adds the direct irradiance at x (unit normal n) from `parts` (as select gave them), with
  // visibility, to *sum, term by term: a texel's light is its indirect part plus each source's
  // terms in a fixed order, so results do not depend on how sources are grouped.
  virtual void addIrradiance(const glm::dvec3& x, const glm::dvec3& n,
                             const std::vector<uint32_t>& parts, ShadowRays& rays,
                             LightScratch& scratch, glm::dvec3* sum) const = 0;
  // True for emitting surfaces: the patch solution carries their light by form factors (their
  // first bounce is Hdirect when DirectSplit marks them); false for sources whose light enters
  // the solution as the direct term H0 (punctual lights, a sun).
  virtual bool carriedByFormFactors() const = 0;
};

// Every source of the level in a fixed order (emitting surfaces lit per texel, by surface, then
// the level's other light sources in their order): direct light sums in that order, so texels do
// not depend on threads. Emitting surfaces are included where `split` marks them per texel. The
// sources refer to the level, surfaces and patches, which must outlive them.
struct LightSources {
  std::vector<std::unique_ptr<LightSource>> sources;
};
LightSources makeLightSources(const Level& level, const Surfaces& surfaces, const Patches& patches,
                              const DirectSplit& split, SourceRegions regions, int emitterPoints);

// The direct light on one receiving surface: for each source, its parts that may light it.
struct Receiver {
  std::vector<std::vector<uint32_t>> parts;  // per source
};
void selectForSurface(const LightSources& lights, SurfaceId s, Receiver* out);
// Adds every source's irradiance at x (normal n) to *sum, in the sources' order.
void addDirectIrradiance(const LightSources& lights, const Receiver& receiver, const glm::dvec3& x,
                         const glm::dvec3& n, ShadowRays& rays, LightScratch& scratch,
                         glm::dvec3* sum);
// The same terms, the sources the form factors carry (emitting surfaces) into *carried and the
// others (punctual lights, suns) into *other: the patches take the two apart (the first is their
// first bounce from the texel emitters, the second the solver's H0).
void addDirectIrradiance(const LightSources& lights, const Receiver& receiver, const glm::dvec3& x,
                         const glm::dvec3& n, ShadowRays& rays, LightScratch& scratch,
                         glm::dvec3* carried, glm::dvec3* other);

// H0 per patch: the average over `samples` sub-patch points (a k x k grid) of the visible light
// of every source the form factors do not carry, taken again over `refine` points where those
// disagree by more than half of the brightest (a shadow's edge crosses the patch). Empty when
// the level has no such source. Patches with `skip` set (may be empty) are left 0: their value
// comes from elsewhere (the texels' sample points, lightmap.h's TexelDirect).
std::vector<glm::dvec3> patchDirectIrradiance(const Level& level, const Patches& patches,
                                              const Occluder& occluder, int samples, int refine,
                                              unsigned threads,
                                              const std::vector<uint8_t>& skip = {});

// Per patch: the same mean (and refinement) of the direct light of the emitting surfaces
// `split` lights per point (texelEmitter), as texels take it (each emitter selected for the
// patch's surface, bounded by `regions`), `skip` as above. The pipeline gives patches their first
// bounce from these emitters this way instead of through hemicube rows.
std::vector<glm::dvec3> patchEmitterIrradiance(const Level& level, const Surfaces& surfaces,
                                               const Patches& patches, const DirectSplit& split,
                                               const SourceRegions& regions, int emitterPoints,
                                               const Occluder& occluder, int samples, int refine,
                                               unsigned threads,
                                               const std::vector<uint8_t>& skip = {});

}  // namespace baker
