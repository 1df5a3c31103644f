// One Embree 3 scene of the patches' pieces, fanned into triangles, for every Embree query over
// patches (bspray/embree_occluder.cpp's segments, hemicube/rayshot.cpp's sampled rows). Embree
// works in float, so vertices are stored relative to the level's centre: coordinates are then at
// most about L and keep float precision for levels far from the origin.
#pragma once
#include <embree3/rtcore.h>

#include <glm/glm.hpp>
#include <vector>

#include "patch/patch.h"

namespace baker {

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

  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  glm::dvec3 centre{0.0};                  // rays are formed relative to it (embree_rays.h)
  std::vector<PatchId> trianglePatch;      // per Embree primitive: its patch
  std::vector<glm::dvec3> triangleNormal;  // per Embree primitive: its patch's front normal
};

}  // namespace baker
