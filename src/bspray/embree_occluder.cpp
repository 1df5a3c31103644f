// Embree 3 occlusion (rtcOccluded1) over the patches' pieces (bspray/embree_patch_scene.h);
// numeric.h kRayOffsetRelative explains the offset.
#include <embree3/rtcore.h>

#include <algorithm>
#include <limits>
#include <vector>

#include "bspray/embree_patch_scene.h"
#include "bspray/embree_rays.h"
#include "bspray/occluder.h"
#include "common/error.h"
#include "common/numeric.h"

namespace baker {

struct EmbreeOccluder::Impl : EmbreePatchScene {
  using EmbreePatchScene::EmbreePatchScene;
  // The closest surface along the ray from a (moved on by the offset) in unit direction d:
  // its Embree primitive, or RTC_INVALID_GEOMETRY_ID when the ray leaves the level.
  unsigned closest(const glm::dvec3& a, const glm::dvec3& d, float tnear) const {
    const RTCRayHit rh = embreeClosest(scene, a, centre, d, tnear);
    return rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? RTC_INVALID_GEOMETRY_ID : rh.hit.primID;
  }
};

EmbreeOccluder::EmbreeOccluder(const Patches& patches, double L)
    : impl_(std::make_unique<Impl>(patches)), offset_(eps::kRayOffsetRelative * L) {}

EmbreeOccluder::~EmbreeOccluder() = default;

bool EmbreeOccluder::occludedRay(const glm::dvec3& a, const glm::dvec3& dir,
                                 double maxDistance) const {
  if (maxDistance <= offset_) return false;
  return embreeOccluded(impl_->scene, a, impl_->centre, dir, float(offset_),
                        float(maxDistance - offset_));
}

bool EmbreeOccluder::occluded(const glm::dvec3& a, const glm::dvec3& b) const {
  const glm::dvec3 d = b - a;
  const double len = glm::length(d);
  if (len <= 2.0 * offset_) return false;
  return occludedRay(a, d / len, len);
}

void EmbreeOccluder::occludedMany(const glm::dvec3& a, const glm::dvec3* ends, size_t n,
                                  uint8_t* blocked) const {
  const glm::dvec3 o = a - impl_->centre;
  for (size_t base = 0; base < n; base += 8) {
    alignas(32) int valid[8];
    alignas(32) RTCRay8 r;
    for (int l = 0; l < 8; ++l) {
      const size_t k = base + size_t(l);
      valid[l] = 0;
      r.org_x[l] = float(o.x);
      r.org_y[l] = float(o.y);
      r.org_z[l] = float(o.z);
      r.dir_x[l] = r.dir_y[l] = 0.0f;
      r.dir_z[l] = 1.0f;
      r.tnear[l] = 0.0f;
      r.tfar[l] = 0.0f;
      r.time[l] = 0.0f;
      r.mask[l] = ~0u;
      r.flags[l] = 0;
      r.id[l] = 0;
      if (k >= n) continue;
      // The same segment as occluded(): ends pulled in by the offset, short ones never blocked.
      const glm::dvec3 d = ends[k] - a;
      const double len = glm::length(d);
      if (len <= 2.0 * offset_) continue;
      const glm::dvec3 u = d / len;
      r.dir_x[l] = float(u.x);
      r.dir_y[l] = float(u.y);
      r.dir_z[l] = float(u.z);
      r.tnear[l] = float(offset_);
      r.tfar[l] = float(len - offset_);
      valid[l] = -1;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;  // one origin: the rays are coherent
    rtcOccluded8(valid, impl_->scene, &ctx, &r);
    for (int l = 0; l < 8 && base + size_t(l) < n; ++l)
      blocked[base + size_t(l)] = valid[l] && !(r.tfar[l] >= 0.0f);
  }
}

bool EmbreeOccluder::enclosedByGeometry(const glm::dvec3& p, const glm::dvec3& n) const {
  const glm::dvec3 t = glm::normalize(std::abs(n.x) < 0.6 ? glm::cross(n, glm::dvec3(1, 0, 0))
                                                          : glm::cross(n, glm::dvec3(0, 1, 0)));
  const glm::dvec3 b = glm::cross(n, t);
  const double c = 0.5, sn = 0.8660254037844386;  // cos and sin of 60 degrees
  const glm::dvec3 dirs[5] = {n, c * n + sn * t, c * n - sn * t, c * n + sn * b, c * n - sn * b};
  for (const glm::dvec3& d : dirs) {
    const unsigned prim = impl_->closest(p, d, float(offset_));
    if (prim == RTC_INVALID_GEOMETRY_ID) return false;                  // escapes: open space
    if (glm::dot(d, impl_->triangleNormal[prim]) <= 0.0) return false;  // a front face: open
  }
  return true;
}

PatchId EmbreeOccluder::firstHit(const glm::dvec3& a, const glm::dvec3& dir) const {
  const unsigned prim = impl_->closest(a, dir, float(offset_));
  return prim == RTC_INVALID_GEOMETRY_ID ? kInvalidId : impl_->trianglePatch[prim];
}

void startEmbreeRuntime() {
  RTCDevice device = rtcNewDevice("verbose=0");
  if (!device) return;  // the bake's own device creation reports it
  RTCScene scene = rtcNewScene(device);
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0,
                                                         RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3));
  uint32_t* i = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), 1));
  const float corners[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::copy(corners, corners + 9, v);
  i[0] = 0, i[1] = 1, i[2] = 2;
  rtcCommitGeometry(g);
  rtcAttachGeometry(scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(scene);
  rtcReleaseScene(scene);
  rtcReleaseDevice(device);
}

}  // namespace baker
