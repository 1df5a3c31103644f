// Rows of F from rays, for shooters that carry little light (FormFactorSettings::sampledRowShare).
//
// From each of patch i's hemicube eyes (weight w_e), m x m cosine-distributed directions: a
// jittered grid on the unit square, mapped to the disc by Shirley & Chiu's concentric map (1997,
// "A low distortion map between disk and square") and lifted to the hemisphere (Malley's method;
// pbrt 3rd ed., sec. 13.6.3). The share of such rays that first hits patch j is an unbiased
// estimate of F_ij (a cosine-distributed direction is a hemicube pixel whose delta form factor
// is its probability), so each ray adds w_e / m^2 to the patch it hits; a ray that first meets
// the back of a single-sided patch adds it to the back share instead, and one that leaves the
// level adds nothing. The row then sums to the share of rays that hit a front, as a hemicube
// row sums to its pixels' share: a shot moves exactly its flux, wherever the noise puts it. This
// is Monte Carlo shooting (Shirley 1990, "Radiosity via ray tracing"; Neumann et al. 1995,
// "A new stochastic radiosity method for highly complex scenes"), used only where a shot's
// light is small enough for its noise not to matter.
#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "bspray/embree_patch_scene.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/random.h"
#include "hemicube/engine_common.h"

namespace baker {

struct RayShotRows::Impl : EmbreePatchScene {
  using EmbreePatchScene::EmbreePatchScene;
};

RayShotRows::RayShotRows(const Patches& patches, const FormFactorSettings& s, double L,
                         unsigned workers)
    : patches_(patches),
      settings_(s),
      offset_(eps::kRayOffsetRelative * L),
      impl_(std::make_unique<Impl>(patches, true, true)) {
  scratch_.resize(std::max(1u, workers));
  for (Scratch& w : scratch_) w.acc.assign(patches.size(), 0.0);
}

RayShotRows::~RayShotRows() = default;

uint32_t RayShotRows::raysFor(double share) const {
  const double most = settings_.sampledRowRays;
  const double rays = most * share / settings_.sampledRowShare;
  return uint32_t(std::clamp(std::ceil(rays), std::min(double(kMinRays), most), most));
}

double RayShotRows::row(PatchId i, unsigned worker, uint32_t rays, FormFactorRow* out,
                        uint32_t* cast) {
  Scratch& w = scratch_[worker];
  *cast = 0;
  w.touched.clear();
  double back = 0.0;
  hemicubeSamples(patches_, settings_, i, &w.samples);
  const uint64_t key = patchStreamKey(patches_, i);
  for (size_t e = 0; e < w.samples.size(); ++e) {
    const SubSample& eye = w.samples[e];
    // m x m strata for this eye's share of the rays (at least one).
    const int m = std::max(1, int(std::lround(std::sqrt(double(rays) * eye.weight))));
    const double each = eye.weight / (double(m) * m);
    *cast += uint32_t(m) * uint32_t(m);
    const HemicubeFrame fr = hemicubeFrame(patches_, i, settings_, int(e));
    Rng rng(settings_.seed ^ kStreamSalt, key, uint64_t(e));
    cosineStrata(fr.t, fr.b, fr.n, m, rng, &w.dirs);
    impl_->traceFan(eye.point, w.dirs, patches_.surface[i], float(offset_), &w.hits);
    for (const FanHit& h : w.hits) {
      if (h.blockedByBack()) {
        back += each;
        continue;
      }
      if (h.patch == kInvalidPatch) continue;
      if (w.acc[h.patch] == 0.0) w.touched.push_back(h.patch);
      w.acc[h.patch] += each;
    }
  }
  out->clear();
  std::sort(w.touched.begin(), w.touched.end());
  for (const PatchId j : w.touched) {
    out->push_back({j, w.acc[j]});
    w.acc[j] = 0.0;
  }
  return back;
}

}  // namespace baker
