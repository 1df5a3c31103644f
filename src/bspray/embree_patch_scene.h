// One Embree 3 scene of the patches' pieces, fanned into triangles, for every Embree query over
// patches (bspray/embree_occluder.cpp's segments, hemicube/rayshot.cpp's sampled rows). Embree
// works in float, so vertices are stored relative to the level's centre: coordinates are then at
// most about L and keep float precision for levels far from the origin.
#pragma once
#include <embree3/rtcore.h>

#include <glm/glm.hpp>
#include <limits>
#include <vector>

#include "common/random.h"
#include "patch/patch.h"

namespace baker {

// What one ray of a fan (EmbreePatchScene::traceFan) met first.
struct FanHit {
  PatchId patch = kInvalidPatch;  // the nearest front face off the origin's surface (none: left)
  float front = std::numeric_limits<float>::infinity();  // its distance
  float back = std::numeric_limits<float>::infinity();   // the nearest back face passed before it
  // A back face no farther than the front one (less a tie margin: a doubleSided triangle's
  // reversed copy lies at the same distance) took the ray: it meets a surface's unlit side.
  bool blockedByBack() const;
};

struct EmbreePatchScene {
  // `robust`: Embree's RTC_SCENE_FLAG_ROBUST, without which a ray through a vertex shared by
  // four patches can slip between their triangles (one ray in 500,000 left a closed room:
  // tests/hemicube_test.cpp). `contextFilter`: RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION, so a
  // query may carry a filter in its context (called for every candidate hit of rtcIntersect;
  // queries without one pay nothing for it).
  explicit EmbreePatchScene(const Patches& patches, bool robust = false,
                            bool contextFilter = false);
  ~EmbreePatchScene();
  EmbreePatchScene(const EmbreePatchScene&) = delete;
  EmbreePatchScene& operator=(const EmbreePatchScene&) = delete;

  // Rays from `origin` along each of `dirs` (unit), from distance tnear on; per ray, into
  // hits[k], the nearest front face of a patch not on surface `own` (its own plane is looked past,
  // as on a hemicube) and the nearest back face before it. Traced 8 at a time (one origin: a
  // coherent packet), first without the filter: where the nearest hit of all is a front face
  // of another surface it is the answer, and only the rest are traced again with it. Needs the
  // scene built with contextFilter.
  void traceFan(const glm::dvec3& origin, const std::vector<glm::dvec3>& dirs, SurfaceId own,
                float tnear, std::vector<FanHit>* hits) const;

  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  glm::dvec3 centre{0.0};                  // rays are formed relative to it (embree_rays.h)
  std::vector<PatchId> trianglePatch;      // per Embree primitive: its patch
  std::vector<glm::dvec3> triangleNormal;  // per Embree primitive: its patch's front normal
  const std::vector<SurfaceId>* patchSurface = nullptr;  // the patches' surfaces (Patches::surface)
};

// m x m cosine-distributed directions about frame (t, b, n): the jittered grid on the unit
// square (two draws of rng per stratum, in row order), mapped to the disc by Shirley & Chiu's
// concentric map (1997, "A low distortion map between disk and square") and lifted to the
// hemisphere (Malley's method; pbrt 3rd ed., sec. 13.6.3). A direction's density is cos / pi,
// so the mean over them of any f estimates (1 / pi) * integral of f cos.
void cosineStrata(const glm::dvec3& t, const glm::dvec3& b, const glm::dvec3& n, int m, Rng& rng,
                  std::vector<glm::dvec3>* dirs);

}  // namespace baker
