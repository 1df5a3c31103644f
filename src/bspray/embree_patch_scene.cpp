#include "bspray/embree_patch_scene.h"

#include <algorithm>

#include "common/error.h"

namespace baker {

EmbreePatchScene::EmbreePatchScene(const Patches& patches, bool robust, bool contextFilter) {
  device = rtcNewDevice("verbose=0");
  if (!device) throw ComputeError("", "Embree could not create a device");
  if (contextFilter &&
      !rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_FILTER_FUNCTION_SUPPORTED)) {
    rtcReleaseDevice(device);
    throw ComputeError("", "this Embree was built without filter functions");
  }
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
