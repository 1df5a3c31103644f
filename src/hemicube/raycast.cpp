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
      const double sum = rayCastPairFormFactor(
          P, i, j, &points_[sampleOffsets_[i]], sampleOffsets_[i + 1] - sampleOffsets_[i],
          &points_[sampleOffsets_[j]], sampleOffsets_[j + 1] - sampleOffsets_[j], occluder_);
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

double rayCastPairFormFactor(const Patches& P, PatchId i, PatchId j, const SubSample* xi, size_t ni,
                             const SubSample* xj, size_t nj, const Occluder& occluder) {
  const glm::dvec3 normal = P.normal[i];
  double sum = 0.0;
  for (size_t s = 0; s < ni; ++s) {
    const glm::dvec3 x = xi[s].point;
    if (glm::dot(x - P.centroid[j], P.normal[j]) <= 0.0) continue;  // x sees j's back
    double f = 0.0;
    for (uint32_t q = P.pieceOffsets[j]; q < P.pieceOffsets[j + 1]; ++q)
      f += pointToPolygonFormFactor(x, normal, &P.vertices[P.vertexOffsets[q]],
                                    P.vertexOffsets[q + 1] - P.vertexOffsets[q]);
    if (f <= 0.0) continue;
    // Visibility over the part of j the contour integral counted: j's points in front of x's
    // plane, weights renormalised. Counting the points behind it too (a floor patch running
    // under a block, seen from the block's side) made them look blocked by x's own solid, and
    // the clipped part dimmer by their share: the ray-cast method's bias of issue 12 (blocks
    // 1.6% dark on the Cornell box).
    double front = 0.0;
    auto visibleWeight = [&](bool frontOnly) {
      double visible = 0.0;
      for (size_t k = 0; k < nj; ++k) {
        if (frontOnly) {
          if (glm::dot(xj[k].point - x, normal) <= 0.0) continue;
          front += xj[k].weight;
        }
        if (!occluder.occluded(x, xj[k].point)) visible += xj[k].weight;
      }
      return visible;
    };
    double visible = visibleWeight(true);
    if (front <= 0.0) {  // j's sample points all behind x, a sliver of it in front: all of them
      visible = visibleWeight(false);
      front = 1.0;
    }
    sum += xi[s].weight * f * visible / front;
  }
  return sum;
}

std::unique_ptr<FormFactorEngine> makeRaycastEngine(const EngineArgs& a) {
  return std::make_unique<RaycastEngine>(a.patches, a.settings, a.sceneSize, a.threads);
}

}  // namespace baker
