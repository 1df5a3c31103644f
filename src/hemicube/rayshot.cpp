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

namespace {

// What a ray's filter needs: which surface it starts on (its own surface is not seen, as on a
// hemicube) and the nearest back face it passed (rejected so the traversal goes on to the
// nearest front face; the two are compared after it). Only rays whose nearest hit of all is on
// their own surface or a back face are traced with it (RayShotRows::row says why).
struct ShotContext {
  RTCIntersectContext base;  // first: Embree passes a pointer to it to the filter
  const std::vector<PatchId>* trianglePatch;
  const std::vector<SurfaceId>* patchSurface;
  const std::vector<glm::dvec3>* triangleNormal;
  SurfaceId own;
  float nearestBack[8];  // per ray of the packet, by its id
};

// What a hit on primitive `prim` by a ray in direction d is to a row: a front face it counts, the
// shooter's own plane (F = 0: looked past), or a patch's back.
enum class ShotHit { kFront, kOwnSurface, kBack };
ShotHit classifyHit(const ShotContext& c, unsigned prim, double dx, double dy, double dz) {
  if ((*c.patchSurface)[(*c.trianglePatch)[prim]] == c.own) return ShotHit::kOwnSurface;
  const glm::dvec3& n = (*c.triangleNormal)[prim];
  return n.x * dx + n.y * dy + n.z * dz >= 0.0 ? ShotHit::kBack : ShotHit::kFront;
}

void shotFilter(const RTCFilterFunctionNArguments* args) {
  ShotContext& c = *reinterpret_cast<ShotContext*>(args->context);
  for (unsigned k = 0; k < args->N; ++k) {
    if (args->valid[k] != -1) continue;
    const ShotHit hit =
        classifyHit(c, RTCHitN_primID(args->hit, args->N, k), RTCRayN_dir_x(args->ray, args->N, k),
                    RTCRayN_dir_y(args->ray, args->N, k), RTCRayN_dir_z(args->ray, args->N, k));
    if (hit == ShotHit::kFront) continue;
    if (hit == ShotHit::kBack) {  // the nearest back face passed, compared after the trace
      float& nearest = c.nearestBack[RTCRayN_id(args->ray, args->N, k)];
      nearest = std::min(nearest, RTCRayN_tfar(args->ray, args->N, k));
    }
    args->valid[k] = 0;  // look past it
  }
}

}  // namespace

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
  ShotContext c{};
  rtcInitIntersectContext(&c.base);
  c.trianglePatch = &impl_->trianglePatch;
  c.patchSurface = &patches_.surface;
  c.triangleNormal = &impl_->triangleNormal;
  c.own = patches_.surface[i];
  const uint64_t key = patchStreamKey(patches_, i);
  for (size_t e = 0; e < w.samples.size(); ++e) {
    const SubSample& eye = w.samples[e];
    // m x m strata for this eye's share of the rays (at least one).
    const int m = std::max(1, int(std::lround(std::sqrt(double(rays) * eye.weight))));
    const double each = eye.weight / (double(m) * m);
    *cast += uint32_t(m) * uint32_t(m);
    const HemicubeFrame fr = hemicubeFrame(patches_, i, settings_, int(e));
    Rng rng(settings_.seed ^ kStreamSalt, key, uint64_t(e));
    w.dirs.clear();
    for (int a = 0; a < m; ++a)
      for (int b = 0; b < m; ++b) {
        // Concentric map of the jittered stratum (a, b) to the unit disc, then up to the
        // hemisphere: (x, y, sqrt(1 - x^2 - y^2)) is cosine-distributed.
        const double u = 2.0 * (a + rng.next()) / m - 1.0, v = 2.0 * (b + rng.next()) / m - 1.0;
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
        w.dirs.push_back(x * fr.t + y * fr.b + z * fr.n);
      }
    // Packets of 8 from the one eye (coherent origins); results taken in ray order, so the
    // sums do not depend on the packets.
    const glm::dvec3 o = eye.point - impl_->centre;
    for (size_t base = 0; base < w.dirs.size(); base += 8) {
      alignas(32) int valid[8];
      alignas(32) RTCRayHit8 rh;
      for (int l = 0; l < 8; ++l) {
        const size_t k = base + size_t(l);
        const glm::dvec3 d = k < w.dirs.size() ? w.dirs[k] : glm::dvec3(0.0, 0.0, 1.0);
        valid[l] = k < w.dirs.size() ? -1 : 0;
        rh.ray.org_x[l] = float(o.x);
        rh.ray.org_y[l] = float(o.y);
        rh.ray.org_z[l] = float(o.z);
        rh.ray.dir_x[l] = float(d.x);
        rh.ray.dir_y[l] = float(d.y);
        rh.ray.dir_z[l] = float(d.z);
        rh.ray.tnear[l] = float(offset_);
        rh.ray.tfar[l] = std::numeric_limits<float>::infinity();
        rh.ray.time[l] = 0.0f;
        rh.ray.mask[l] = ~0u;
        rh.ray.id[l] = unsigned(l);
        rh.ray.flags[l] = 0;
        rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
        c.nearestBack[l] = std::numeric_limits<float>::infinity();
      }
      c.base.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
      // First without the filter: where the nearest hit of all is a front face of another
      // surface, it is the nearest such front face, and every back face lies beyond it, so the
      // filtered trace would give the same hit (it accepts every candidate on the way, so its
      // traversal is this one). Only the rest (3% of pandora's rays; the filter ran for every
      // candidate of every ray, 5.5 M calls) are traced again, from scratch, with it. Those go
      // in a packet with fewer live lanes, which Embree may walk ray by ray, breaking a tie at
      // a shared edge the other way: pandora's and the Cornell box's bakes were bit-identical,
      // e1m1's nodes moved by up to 0.074%.
      c.base.filter = nullptr;
      rtcIntersect8(valid, impl_->scene, &c.base, &rh);
      alignas(32) int again[8];
      bool any = false;
      for (int l = 0; l < 8; ++l) {
        again[l] = 0;
        if (!valid[l] || rh.hit.geomID[l] == RTC_INVALID_GEOMETRY_ID) continue;
        if (classifyHit(c, rh.hit.primID[l], rh.ray.dir_x[l], rh.ray.dir_y[l], rh.ray.dir_z[l]) !=
            ShotHit::kFront) {
          again[l] = -1;
          rh.ray.tfar[l] = std::numeric_limits<float>::infinity();
          rh.hit.geomID[l] = RTC_INVALID_GEOMETRY_ID;
          any = true;
        }
      }
      if (any) {
        c.base.filter = shotFilter;
        rtcIntersect8(again, impl_->scene, &c.base, &rh);
      }
      for (int l = 0; l < 8 && base + size_t(l) < w.dirs.size(); ++l) {
        const bool front = rh.hit.geomID[l] != RTC_INVALID_GEOMETRY_ID;
        // A back face no farther than the front one (less a tie margin: a doubleSided
        // triangle's reversed copy lies at the same distance) took the ray.
        if (c.nearestBack[l] < std::numeric_limits<float>::infinity() &&
            (!front || c.nearestBack[l] < rh.ray.tfar[l] * float(1.0 - eps::kRayBackFaceTie))) {
          back += each;
          continue;
        }
        if (!front) continue;
        const PatchId j = impl_->trianglePatch[rh.hit.primID[l]];
        if (w.acc[j] == 0.0) w.touched.push_back(j);
        w.acc[j] += each;
      }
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
