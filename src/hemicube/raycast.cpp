// The ray-cast reference: F_ij = (1/A_i) integral over A_i of F(dx -> A_j) V(x, j) dx, with
// F(dx -> A_j) from Lambert's contour integral over j's pieces (exact for the unoccluded
// polygon) and V the fraction of Embree shadow rays from x to stratified points on j that reach
// them. The integral over A_i uses the same stratified points as sub-sampled hemicubes.
// Independent of the hemicube (no rasterisation, no delta form factors); it exists to check the
// hemicube where occlusion rules out a closed form. O(N^2 S^2): slow by design. Visibility
// weights each target point by its sub-cell's area, so a half-hidden patch counts the hidden
// area, not the hidden point count.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "bspray/occluder.h"
#include "common/contour.h"
#include "common/error.h"
#include "hemicube/engine_common.h"

namespace baker {
namespace {

class RaycastEngine final : public FormFactorEngine {
 public:
  RaycastEngine(const Patches& patches, const FormFactorSettings& s, double L, unsigned threads)
      : geo_(patches, L), occluder_(patches, L), threads_(resolveThreads(threads)) {
    std::vector<SubSample> sub;
    sampleOffsets_.push_back(0);
    for (PatchId p = 0; p < patches.size(); ++p) {
      hemicubeSamples(patches, s, p, &sub);
      points_.insert(points_.end(), sub.begin(), sub.end());
      sampleOffsets_.push_back(uint32_t(points_.size()));
    }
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
          if (!occluder_.occluded(x, points_[k].point)) visible += points_[k].weight;
        sum += points_[s].weight * f * visible;
      }
      if (sum > 0.0) out->push_back({j, sum});
    }
  }

 private:
  PatchGeometry geo_;
  EmbreeOccluder occluder_;
  unsigned threads_;
  std::vector<SubSample> points_;  // per patch, [sampleOffsets_[p], sampleOffsets_[p+1])
  std::vector<uint32_t> sampleOffsets_;
};

}  // namespace

std::unique_ptr<FormFactorEngine> makeRaycastEngine(const EngineArgs& a) {
  return std::make_unique<RaycastEngine>(a.patches, a.settings, a.sceneSize, a.threads);
}

}  // namespace baker
