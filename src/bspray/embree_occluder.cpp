// Embree 3 occlusion (rtcOccluded1) over the patches' pieces, fanned into triangles. Embree
// works in float, so vertices are stored relative to the level's centre: coordinates are then
// at most about L and keep float precision for levels far from the origin (numeric.h
// kRayOffsetRelative explains the offset).
#include <embree3/rtcore.h>

#include <algorithm>
#include <limits>
#include <vector>

#include "bspray/embree_rays.h"
#include "bspray/occluder.h"
#include "common/error.h"
#include "common/numeric.h"

namespace baker {

struct EmbreeOccluder::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  glm::dvec3 centre{0.0};
  std::vector<glm::dvec3> triangleNormal;  // per Embree primitive: its patch's front normal
  std::vector<PatchId> trianglePatch;      // per Embree primitive: its patch
  // The closest surface along the ray from a (moved on by the offset) in unit direction d:
  // its Embree primitive, or RTC_INVALID_GEOMETRY_ID when the ray leaves the level.
  unsigned closest(const glm::dvec3& a, const glm::dvec3& d, float tnear) const {
    const RTCRayHit rh = embreeClosest(scene, a, centre, d, tnear);
    return rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? RTC_INVALID_GEOMETRY_ID : rh.hit.primID;
  }
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

EmbreeOccluder::EmbreeOccluder(const Patches& patches, double L)
    : impl_(std::make_unique<Impl>()), offset_(eps::kRayOffsetRelative * L) {
  impl_->device = rtcNewDevice("verbose=0");
  if (!impl_->device) throw ComputeError("", "Embree could not create a device");
  impl_->scene = rtcNewScene(impl_->device);
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const glm::dvec3& v : patches.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  impl_->centre = patches.vertices.empty() ? glm::dvec3(0.0) : 0.5 * (lo + hi);
  size_t triangles = 0;
  for (uint32_t q = 0; q + 1 < patches.vertexOffsets.size(); ++q)
    triangles += patches.vertexOffsets[q + 1] - patches.vertexOffsets[q] - 2;
  RTCGeometry g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                              std::max<size_t>(1, patches.vertices.size())));
  for (size_t v = 0; v < patches.vertices.size(); ++v) {
    const glm::dvec3 r = patches.vertices[v] - impl_->centre;
    vb[3 * v] = float(r.x);
    vb[3 * v + 1] = float(r.y);
    vb[3 * v + 2] = float(r.z);
  }
  uint32_t* ib = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t),
                              std::max<size_t>(1, triangles)));
  size_t t = 0;
  impl_->triangleNormal.reserve(triangles);
  std::vector<PatchId> pieceOwner(patches.vertexOffsets.size() - 1);
  for (PatchId p = 0; p < patches.size(); ++p)
    for (uint32_t q = patches.pieceOffsets[p]; q < patches.pieceOffsets[p + 1]; ++q)
      pieceOwner[q] = p;
  for (uint32_t q = 0; q + 1 < patches.vertexOffsets.size(); ++q)
    for (uint32_t v = patches.vertexOffsets[q] + 1; v + 1 < patches.vertexOffsets[q + 1];
         ++v, ++t) {
      impl_->triangleNormal.push_back(patches.normal[pieceOwner[q]]);
      impl_->trianglePatch.push_back(pieceOwner[q]);
      ib[3 * t] = patches.vertexOffsets[q];
      ib[3 * t + 1] = v;
      ib[3 * t + 2] = v + 1;
    }
  if (triangles == 0) std::fill(ib, ib + 3, 0u);
  rtcCommitGeometry(g);
  rtcAttachGeometry(impl_->scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(impl_->scene);
}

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

bool EmbreeOccluder::enclosed(const glm::dvec3& p, const glm::dvec3& n) const {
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
