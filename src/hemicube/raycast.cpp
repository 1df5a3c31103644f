// The ray-cast reference: F_ij = (1/A_i) integral over A_i of F(dx -> A_j) V(x, j) dx, with
// F(dx -> A_j) from Lambert's contour integral over j's pieces (exact for the unoccluded
// polygon) and V the fraction of Embree shadow rays from x to stratified points on j that reach
// them. The integral over A_i uses the same stratified points as sub-sampled hemicubes.
// Independent of the hemicube (no rasterisation, no delta form factors); it exists to check the
// hemicube where occlusion rules out a closed form. O(N^2 S^2): slow by design. Visibility
// weights each target point by its sub-cell's area, so a half-hidden patch counts the hidden
// area, not the hidden point count.
#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "common/error.h"
#include "common/numeric.h"
#include "hemicube/engine_common.h"

namespace baker {
namespace {

class RaycastEngine final : public FormFactorEngine {
 public:
  RaycastEngine(const Patches& patches, const FormFactorSettings& s, double L)
      : geo_(patches, L), settings_(s), threads_(resolveThreads(s.threads)) {
    device_ = rtcNewDevice("verbose=0");
    if (!device_) throw ComputeError("", "Embree could not create a device");
    scene_ = rtcNewScene(device_);
    glm::dvec3 lo(1e300), hi(-1e300);
    for (const glm::dvec3& v : patches.vertices) {
      lo = glm::min(lo, v);
      hi = glm::max(hi, v);
    }
    centre_ = patches.vertices.empty() ? glm::dvec3(0.0) : 0.5 * (lo + hi);
    std::vector<float> verts;
    std::vector<uint32_t> tris;
    for (const glm::dvec3& v : patches.vertices) {
      const glm::dvec3 r = v - centre_;
      verts.insert(verts.end(), {float(r.x), float(r.y), float(r.z)});
    }
    for (uint32_t q = 0; q + 1 < patches.vertexOffsets.size(); ++q)
      for (uint32_t v = patches.vertexOffsets[q] + 1; v + 1 < patches.vertexOffsets[q + 1]; ++v)
        tris.insert(tris.end(), {patches.vertexOffsets[q], v, v + 1});
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                            3 * sizeof(float), verts.size() / 3));
    std::copy(verts.begin(), verts.end(), vb);
    uint32_t* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                  3 * sizeof(uint32_t), tris.size() / 3));
    std::copy(tris.begin(), tris.end(), ib);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene_);
    offset_ = eps::kRayOffsetRelative * L;
    const int k = subSampleGrid(s.samples);
    std::vector<SubSample> sub;
    sampleOffsets_.push_back(0);
    for (PatchId p = 0; p < patches.size(); ++p) {
      patchSubSamples(patches, p, k, &sub);
      points_.insert(points_.end(), sub.begin(), sub.end());
      sampleOffsets_.push_back(uint32_t(points_.size()));
    }
  }
  ~RaycastEngine() override {
    rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
  }

  unsigned workers() const override { return threads_; }

  void row(PatchId i, unsigned, FormFactorRow* out) override {
    out->clear();
    const Patches& P = geo_.patches;
    const glm::dvec3 ni = P.normal[i];
    for (PatchId j = 0; j < P.size(); ++j) {
      if (P.surface[j] == P.surface[i]) continue;
      const glm::dvec3& cj = geo_.center[j];
      // j wholly behind i's plane, or i wholly behind j's front: no exchange.
      if (glm::dot(cj - P.centroid[i], ni) + geo_.radius[j] <= 0.0) continue;
      if (glm::dot(P.centroid[i] - cj, P.normal[j]) + geo_.radius[i] <= 0.0) continue;
      double sum = 0.0;
      for (uint32_t s = sampleOffsets_[i]; s < sampleOffsets_[i + 1]; ++s) {
        const glm::dvec3 x = points_[s].point;
        if (glm::dot(x - cj, P.normal[j]) <= 0.0) continue;  // x sees j's back
        double f = 0.0;
        for (uint32_t q = P.pieceOffsets[j]; q < P.pieceOffsets[j + 1]; ++q)
          f += pointToPolygonFormFactor(x, ni, &P.vertices[P.vertexOffsets[q]],
                                        P.vertexOffsets[q + 1] - P.vertexOffsets[q]);
        if (f <= 0.0) continue;
        double visible = 0.0;
        for (uint32_t k = sampleOffsets_[j]; k < sampleOffsets_[j + 1]; ++k)
          if (unoccluded(x + offset_ * ni, points_[k].point)) visible += points_[k].weight;
        sum += points_[s].weight * f * visible;
      }
      if (sum > 0.0) out->push_back({j, sum});
    }
  }

 private:
  bool unoccluded(const glm::dvec3& from, const glm::dvec3& to) {
    const glm::dvec3 d = to - from;
    const double len = glm::length(d);
    if (len <= 2.0 * offset_) return true;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay ray{};
    const glm::dvec3 o = from - centre_;
    ray.org_x = float(o.x);
    ray.org_y = float(o.y);
    ray.org_z = float(o.z);
    ray.dir_x = float(d.x / len);
    ray.dir_y = float(d.y / len);
    ray.dir_z = float(d.z / len);
    ray.tnear = 0.0f;
    ray.tfar = float(len - offset_);
    ray.mask = ~0u;
    ray.flags = 0;
    rtcOccluded1(scene_, &ctx, &ray);
    return ray.tfar >= 0.0f;  // Embree sets tfar to -inf on a hit
  }

  PatchGeometry geo_;
  FormFactorSettings settings_;
  unsigned threads_;
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  glm::dvec3 centre_{0.0};
  double offset_ = 0.0;
  std::vector<SubSample> points_;  // per patch, [sampleOffsets_[p], sampleOffsets_[p+1])
  std::vector<uint32_t> sampleOffsets_;
};

}  // namespace

std::unique_ptr<FormFactorEngine> makeRaycastEngine(const Patches& patches, const FormFactorSettings& s, double L) {
  return std::make_unique<RaycastEngine>(patches, s, L);
}

}  // namespace baker
