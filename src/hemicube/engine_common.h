// Internals shared by the form-factor methods (private to src/hemicube/).
//
// Hemicube frame: t, b, n orthonormal, n the patch normal; hemicube coordinates of a point p
// seen from eye e are (X, Y, Z) = ((p-e).t, (p-e).b, (p-e).n). Face frames (u, v, w), w the
// depth axis: top (X, Y, Z); +X (Y, Z, X); -X (-Y, Z, -X); +Y (-X, Z, Y); -Y (X, Z, -Y).
#pragma once
#include <glm/glm.hpp>
#include <memory>
#include <vector>

#include "bspray/embree_patch_scene.h"
#include "hemicube/hemicube.h"

namespace baker {

struct PatchGeometry {
  PatchGeometry(const Patches& p, double sceneSize);
  const Patches& patches;
  std::vector<glm::dvec3> center;  // bounding-sphere centre (the centroid)
  std::vector<double> radius;      // bounding-sphere radius about it
  double sceneSize;
};

struct HemicubeFrame {
  glm::dvec3 t, b, n;
};
// The frame for hemicube `sample` of patch i: a fixed tangent from its normal (Duff et al.
// 2017), turned about it by a random angle when settings.rotate is set. The angle's stream is
// (seed, the centroid's bits, sample), not the index: a subset of the patches (reachability)
// renumbers them, and each must keep its rotation.
HemicubeFrame hemicubeFrame(const Patches& patches, PatchId i, const FormFactorSettings& settings,
                            int sample);

// The key of patch i's random streams: its centroid's bits, not its index (see hemicubeFrame).
uint64_t patchStreamKey(const Patches& patches, PatchId i);

// Rows of F from cosine-distributed rays (rayshot.cpp), for shooters whose light is small:
// FormFactorSettings::sampledRowShare. Thread-safe across distinct workers.
class RayShotRows {
 public:
  // The fewest rays a row gets (settings.sampledRowRays at the threshold share, fewer below it
  // in proportion to the share).
  static constexpr uint32_t kMinRays = 64;
  static constexpr uint64_t kStreamSalt = 0x52415953484f5453ull;  // apart from the rotations'
  RayShotRows(const Patches& patches, const FormFactorSettings& settings, double sceneSize,
              unsigned workers);
  ~RayShotRows();
  // The rays for a shooter with `share` of the emitted flux.
  uint32_t raysFor(double share) const;
  // Row i from about `rays` rays (m^2 per eye, *cast in all); returns its share absorbed by
  // back faces.
  double row(PatchId i, unsigned worker, uint32_t rays, FormFactorRow* out, uint32_t* cast);

 private:
  struct Impl;
  struct Scratch {
    std::vector<double> acc;
    std::vector<PatchId> touched;
    std::vector<SubSample> samples;
    std::vector<glm::dvec3> dirs;  // one eye's ray directions
    std::vector<FanHit> hits;      // and what they met
  };
  const Patches& patches_;
  FormFactorSettings settings_;
  double offset_;
  std::unique_ptr<Impl> impl_;
  std::vector<Scratch> scratch_;
};

// A counter-based random number in [0, 1) from (seed, a, b): splitmix64 of the three, so the
// value depends on the patch and pass, never on the thread that asks.
double hashUniform(uint64_t seed, uint64_t a, uint64_t b);

// The points patch i's hemicubes stand at (settings.eyes, else the plain k x k sub-grid).
inline void hemicubeSamples(const Patches& P, const FormFactorSettings& s, PatchId i,
                            std::vector<SubSample>* out) {
  if (s.eyes && i < s.eyes->points.size() && !s.eyes->points[i].empty()) {
    *out = s.eyes->points[i];
    return;
  }
  patchSubSamples(P, i, subSampleGrid(s.samples), out);
}

// What every engine is made from (makeFormFactorEngine's arguments).
struct EngineArgs {
  const Patches& patches;
  const FormFactorSettings& settings;
  double sceneSize;  // L
  unsigned threads;  // 0 = all cores
};
std::unique_ptr<FormFactorEngine> makeSoftwareHemicube(const EngineArgs& a);
std::unique_ptr<FormFactorEngine> makeOsmesaHemicube(const EngineArgs& a);
std::unique_ptr<FormFactorEngine> makeRaycastEngine(const EngineArgs& a);

}  // namespace baker
