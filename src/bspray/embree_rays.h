// Embree 3 rays from double-precision origins and directions, relative to a scene's centre (the
// scenes store float vertices relative to it: bspray/embree_occluder.cpp, reference/pathtrace.cpp).
#pragma once
#include <embree3/rtcore.h>

#include <glm/glm.hpp>
#include <limits>

namespace baker {

inline RTCRay embreeRay(const glm::dvec3& origin, const glm::dvec3& centre, const glm::dvec3& dir,
                        float tnear, float tfar) {
  RTCRay ray{};
  const glm::dvec3 o = origin - centre;
  ray.org_x = float(o.x);
  ray.org_y = float(o.y);
  ray.org_z = float(o.z);
  ray.dir_x = float(dir.x);
  ray.dir_y = float(dir.y);
  ray.dir_z = float(dir.z);
  ray.tnear = tnear;
  ray.tfar = tfar;
  ray.mask = ~0u;
  return ray;
}

// The closest hit beyond tnear: geomID is RTC_INVALID_GEOMETRY_ID when the ray leaves.
inline RTCRayHit embreeClosest(RTCScene scene, const glm::dvec3& origin, const glm::dvec3& centre,
                               const glm::dvec3& dir, float tnear) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh{};
  rh.ray = embreeRay(origin, centre, dir, tnear, std::numeric_limits<float>::infinity());
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &ctx, &rh);
  return rh;
}

// True when something lies on the ray between tnear and tfar.
inline bool embreeOccluded(RTCScene scene, const glm::dvec3& origin, const glm::dvec3& centre,
                           const glm::dvec3& dir, float tnear, float tfar) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay ray = embreeRay(origin, centre, dir, tnear, tfar);
  rtcOccluded1(scene, &ctx, &ray);
  return !(ray.tfar >= 0.0f);  // Embree sets tfar to -inf on a hit
}

}  // namespace baker
