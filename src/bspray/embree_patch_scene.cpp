#include "bspray/embree_patch_scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/error.h"
#include "common/numeric.h"

namespace baker {

namespace {

// What a fan's filter needs: which surface the rays start on (its own surface is not seen, as on
// a hemicube) and the nearest back face each ray passed (rejected so the traversal goes on to the
// nearest front face; the two are compared after it).
struct FanContext {
  RTCIntersectContext base;  // first: Embree passes a pointer to it to the filter
  const EmbreePatchScene* scene;
  SurfaceId own;
  float nearestBack[8];  // per ray of the packet, by its id
};

// What a hit on primitive `prim` by a ray in direction d is: a front face, the origin's own
// plane (looked past), or a patch's back.
enum class FanHitKind { kFront, kOwnSurface, kBack };
FanHitKind classifyHit(const FanContext& c, unsigned prim, double dx, double dy, double dz) {
  if ((*c.scene->patchSurface)[c.scene->trianglePatch[prim]] == c.own)
    return FanHitKind::kOwnSurface;
  const glm::dvec3& n = c.scene->triangleNormal[prim];
  return n.x * dx + n.y * dy + n.z * dz >= 0.0 ? FanHitKind::kBack : FanHitKind::kFront;
}

void fanFilter(const RTCFilterFunctionNArguments* args) {
  FanContext& c = *reinterpret_cast<FanContext*>(args->context);
  for (unsigned k = 0; k < args->N; ++k) {
    if (args->valid[k] != -1) continue;
    const FanHitKind hit =
        classifyHit(c, RTCHitN_primID(args->hit, args->N, k), RTCRayN_dir_x(args->ray, args->N, k),
                    RTCRayN_dir_y(args->ray, args->N, k), RTCRayN_dir_z(args->ray, args->N, k));
    if (hit == FanHitKind::kFront) continue;
    if (hit == FanHitKind::kBack) {  // the nearest back face passed, compared after the trace
      float& nearest = c.nearestBack[RTCRayN_id(args->ray, args->N, k)];
      nearest = std::min(nearest, RTCRayN_tfar(args->ray, args->N, k));
    }
    args->valid[k] = 0;  // look past it
  }
}

}  // namespace

bool FanHit::blockedByBack() const {
  return back < std::numeric_limits<float>::infinity() &&
         (patch == kInvalidPatch || back < front * float(1.0 - eps::kRayBackFaceTie));
}

void cosineStrata(const glm::dvec3& t, const glm::dvec3& b, const glm::dvec3& n, int m, Rng& rng,
                  std::vector<glm::dvec3>* dirs) {
  dirs->clear();
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      const double u = 2.0 * (i + rng.next()) / m - 1.0, v = 2.0 * (j + rng.next()) / m - 1.0;
      double r = 0.0, phi = 0.0;
      if (u != 0.0 || v != 0.0) {
        if (std::abs(u) > std::abs(v)) {
          r = u;
          phi = (std::numbers::pi / 4.0) * (v / u);
        } else {
          r = v;
          phi = std::numbers::pi / 2.0 - (std::numbers::pi / 4.0) * (u / v);
        }
      }
      const double x = r * std::cos(phi), y = r * std::sin(phi);
      const double z = std::sqrt(std::max(0.0, 1.0 - x * x - y * y));
      dirs->push_back(x * t + y * b + z * n);
    }
}

void EmbreePatchScene::traceFan(const glm::dvec3& origin, const std::vector<glm::dvec3>& dirs,
                                SurfaceId own, float tnear, std::vector<FanHit>* hits) const {
  FanContext c{};
  rtcInitIntersectContext(&c.base);
  c.scene = this;
  c.own = own;
  hits->assign(dirs.size(), FanHit{});
  const glm::dvec3 o = origin - centre;
  for (size_t base = 0; base < dirs.size(); base += 8) {
    alignas(32) int valid[8];
    alignas(32) RTCRayHit8 rh;
    for (int l = 0; l < 8; ++l) {
      const size_t k = base + size_t(l);
      const glm::dvec3 d = k < dirs.size() ? dirs[k] : glm::dvec3(0.0, 0.0, 1.0);
      valid[l] = k < dirs.size() ? -1 : 0;
      rh.ray.org_x[l] = float(o.x);
      rh.ray.org_y[l] = float(o.y);
      rh.ray.org_z[l] = float(o.z);
      rh.ray.dir_x[l] = float(d.x);
      rh.ray.dir_y[l] = float(d.y);
      rh.ray.dir_z[l] = float(d.z);
      rh.ray.tnear[l] = tnear;
      rh.ray.tfar[l] = std::numeric_limits<float>::infinity();
      rh.ray.time[l] = 0.0f;
      rh.ray.mask[l] = ~0u;
      rh.ray.id[l] = unsigned(l);
      rh.ray.flags[l] = 0;
      rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
      c.nearestBack[l] = std::numeric_limits<float>::infinity();
    }
    c.base.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    // Without the filter first (it would run for every candidate of every ray: 5.5 M calls on
    // pandora's sampled rows, where 3% of the rays need it). Those traced again go in a packet
    // with fewer live lanes, which Embree may walk ray by ray, breaking a tie at a shared edge the
    // other way: pandora's and the Cornell box's bakes were bit-identical, e1m1's nodes moved by
    // up to 0.074%.
    c.base.filter = nullptr;
    rtcIntersect8(valid, scene, &c.base, &rh);
    alignas(32) int again[8];
    bool any = false;
    for (int l = 0; l < 8; ++l) {
      again[l] = 0;
      if (!valid[l] || rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID) continue;
      if (classifyHit(c, rh.hit.primID[l], rh.ray.dir_x[l], rh.ray.dir_y[l], rh.ray.dir_z[l]) !=
          FanHitKind::kFront) {
        again[l] = -1;
        rh.ray.tfar[l] = std::numeric_limits<float>::infinity();
        rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
        any = true;
      }
    }
    if (any) {
      c.base.filter = fanFilter;
      rtcIntersect8(again, scene, &c.base, &rh);
    }
    for (int l = 0; l < 8 && base + size_t(l) < dirs.size(); ++l) {
      FanHit& h = (*hits)[base + size_t(l)];
      h.back = c.nearestBack[l];
      if (rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID) continue;
      h.patch = trianglePatch[rh.hit.primID[l]];
      h.front = rh.ray.tfar[l];
    }
  }
}

EmbreePatchScene::EmbreePatchScene(const Patches& patches, bool robust, bool contextFilter) {
  device = rtcNewDevice("verbose=0");
  if (!device) throw ComputeError("", "Embree could not create a device");
  if (contextFilter &&
      !rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_FILTER_FUNCTION_SUPPORTED)) {
    rtcReleaseDevice(device);
    throw ComputeError("", "this Embree was built without filter functions");
  }
  patchSurface = &patches.surface;
  scene = rtcNewScene(device);
  rtcSetSceneFlags(scene,
                   RTCSceneFlags((robust ? RTC_SCENE_FLAG_ROBUST : 0) |
                                 (contextFilter ? RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION : 0)));
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const glm::dvec3& v : patches.vertices) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  centre = patches.vertices.empty() ? glm::dvec3(0.0) : 0.5 * (lo + hi);
  size_t triangles = 0;
  for (uint32_t q = 0; q + 1 < patches.vertexOffsets.size(); ++q)
    triangles += patches.vertexOffsets[q + 1] - patches.vertexOffsets[q] - 2;
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                              std::max<size_t>(1, patches.vertices.size())));
  for (size_t v = 0; v < patches.vertices.size(); ++v) {
    const glm::dvec3 r = patches.vertices[v] - centre;
    vb[3 * v] = float(r.x);
    vb[3 * v + 1] = float(r.y);
    vb[3 * v + 2] = float(r.z);
  }
  uint32_t* ib = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t),
                              std::max<size_t>(1, triangles)));
  trianglePatch.reserve(triangles);
  triangleNormal.reserve(triangles);
  size_t t = 0;
  for (PatchId p = 0; p < patches.size(); ++p)
    for (uint32_t q = patches.pieceOffsets[p]; q < patches.pieceOffsets[p + 1]; ++q)
      for (uint32_t v = patches.vertexOffsets[q] + 1; v + 1 < patches.vertexOffsets[q + 1];
           ++v, ++t) {
        trianglePatch.push_back(p);
        triangleNormal.push_back(patches.normal[p]);
        ib[3 * t] = patches.vertexOffsets[q];
        ib[3 * t + 1] = v;
        ib[3 * t + 2] = v + 1;
      }
  if (triangles == 0) std::fill(ib, ib + 3, 0u);
  rtcCommitGeometry(g);
  rtcAttachGeometry(scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(scene);
}

EmbreePatchScene::~EmbreePatchScene() {
  if (scene) rtcReleaseScene(scene);
  if (device) rtcReleaseDevice(device);
}

}  // namespace baker
