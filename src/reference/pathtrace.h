// Ground truth by unbiased Monte Carlo path tracing (issue 12), over the same Level and the same
// conventions as the radiosity bake (SPEC.md): Lambertian surfaces, single-sided with black,
// absorbing backs unless doubleSided, emission E / pi radiance from the front, punctual lights
// read radiometrically (light/light.h punctualIrradiance, Quake falloffs included), a Quake sun
// only where the first surface toward it is sky.
//
// The estimator of irradiance H(x) = integral of L_in cos over the hemisphere (Veach 1997, ch. 9
// and 10; pbrt 4th ed. 13.4 "A better path tracer"): cosine-weighted direction sampling, next-
// event estimation of emitting triangles (by area and power) combined with it by multiple
// importance sampling (power heuristic), punctual lights by next-event estimation alone (delta
// lights); Russian roulette with survival equal to the reflectance (so a grey path's weight
// stays constant), no clamping; sums in double. Random numbers are counter-based (a hash of the
// seed and the sample's index), and work is summed in fixed chunks in a fixed order, so an
// answer for a seed does not depend on the thread count.
//
// Needs: Level (triangles, materials, textures, lights). Gives: per node area-averaged H and B
// with standard errors; H at given points with standard errors.
#pragma once
#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <memory>
#include <vector>

#include "common/parallel.h"
#include "level/level.h"

namespace baker {

struct ReferenceSettings {
  uint64_t samplesPerNode = 0;  // paths per node, each from its own uniform point; 0: default
  uint64_t seed = 1;
  double maxReflectance = 0.99;  // the bake's clamp (SPEC.md), so both solve the same scene
};

// The default (samplesPerNode 0): paths per node until each node's B has a relative standard
// error of at most 0.1% in every channel: a pilot of kReferencePilot paths per node says how
// many more each needs, at most kReferenceCap in all (docs/measurements.md, "The path tracer").
inline constexpr double kDefaultReferenceError = 1e-3;
inline constexpr uint64_t kReferencePilot = 65536, kReferenceCap = uint64_t(1) << 24;

struct Estimate {
  glm::dvec3 mean{0.0}, stderr_{0.0};
};

struct NodeReference {
  double area = 0.0;
  glm::dvec3 emission{0.0}, reflectance{0.0};  // area averages (reflectance clamped)
  Estimate irradiance, radiosity;
  uint64_t samples = 0;
};

struct ReferenceResult {
  std::vector<NodeReference> nodes;  // per level node (zero samples for nodes with no triangles)
  uint64_t paths = 0, rays = 0;
  double seconds = 0.0;
};

// A point where H is wanted: position and unit normal (its front).
struct ReferencePoint {
  glm::dvec3 position{0.0}, normal{0.0};
};

class PathTracer {
 public:
  PathTracer(const Level& level, double maxReflectance);
  ~PathTracer();
  PathTracer(const PathTracer&) = delete;
  PathTracer& operator=(const PathTracer&) = delete;

  // Per node, `samplesPerNode` paths from uniform points on it (progress in chunks done).
  ReferenceResult traceNodes(uint64_t samplesPerNode, uint64_t seed, unsigned threads,
                             const ProgressFn& progress = {}) const;
  // Per node, paths until the relative standard error of its B is at most `relativeStderr` in
  // every channel (estimated from the first `pilot`), at most `cap`. Sample k of a node is the
  // same path as in traceNodes, so this equals traceNodes(n) for the n it chose.
  ReferenceResult traceNodesTo(double relativeStderr, uint64_t pilot, uint64_t cap, uint64_t seed,
                               unsigned threads, const ProgressFn& progress = {}) const;
  // `samplesPerNode` paths a node, or with 0 the default: traceNodesTo(kDefaultReferenceError).
  ReferenceResult traceNodesOrDefault(uint64_t samplesPerNode, uint64_t seed, unsigned threads,
                                      const ProgressFn& progress = {}) const {
    return samplesPerNode ? traceNodes(samplesPerNode, seed, threads, progress)
                          : traceNodesTo(kDefaultReferenceError, kReferencePilot, kReferenceCap,
                                         seed, threads, progress);
  }

  // H averaged over a region of one surface (unit normal n): `samples` paths, each from the
  // point pointAt(u1, u2) makes of two uniform numbers (false: not in the region, drawn again,
  // at most 64 times per path). On the calling thread; stream and k make the random numbers.
  Estimate traceArea(const std::function<bool(double, double, glm::dvec3*)>& pointAt,
                     const glm::dvec3& n, uint64_t samples, uint64_t seed, uint64_t stream,
                     uint64_t* rays) const;

  struct Impl;
  // H at each point from `samplesPerPoint` paths; `seed` as above (a different stream from the
  // nodes' for the same seed).
  std::vector<Estimate> tracePoints(const std::vector<ReferencePoint>& points,
                                    uint64_t samplesPerPoint, uint64_t seed, unsigned threads,
                                    const ProgressFn& progress = {}) const;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace baker
