// Segment occlusion queries: "is the open segment from a to b blocked by the level?" The solid
// BSP (issue 5) will be one implementation; Embree is the other and the fallback.
// Needs: patch geometry (Patches). Thread-safe for concurrent queries after construction.
#pragma once
#include <algorithm>
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <string>
#include <vector>

#include "level/level.h"
#include "level/solid_index.h"
#include "patch/patch.h"
#include "surface/surface.h"

namespace baker {

struct SolidBsp;

// A light source that is not a surface, as occlusion and the portal flood see it: a point, or a
// direction from outside the level (light/light.h makes these from the level's lights).
struct LightPoint {
  std::string name;
  glm::dvec3 position{0.0};
  bool atInfinity = false;  // a directional light: it shines in from outside the bounds
};

// Segment occlusion, whichever structure answers it.
class Occluder {
 public:
  virtual ~Occluder() = default;
  // True when something lies strictly between a and b (each end moved inward by an offset).
  virtual bool occluded(const glm::dvec3& a, const glm::dvec3& b) const = 0;
  // The same along the ray from a in direction dir (unit) up to maxDistance.
  virtual bool occludedRay(const glm::dvec3& a, const glm::dvec3& dir, double maxDistance) const {
    return occluded(a, a + maxDistance * dir);
  }
  // The segments from a to each of ends[0..n): blocked[k] = occluded(a, ends[k]). One origin,
  // many ends (a texel and the points on an emitter): implementations may trace them together.
  virtual void occludedMany(const glm::dvec3& a, const glm::dvec3* ends, size_t n,
                            uint8_t* blocked) const {
    for (size_t k = 0; k < n; ++k) blocked[k] = occluded(a, ends[k]);
  }
  // True when the point just in front of a surface at p (unit normal n) lies inside a solid:
  // the floor under a block standing on it. Light cannot land there, so a patch's flux belongs
  // to its other, exposed part (lightmaps). False where unsure. Where the level states its
  // solids (useLevelSolids: a map's brushes), they answer, whichever structure traces the rays,
  // so a map's BSP and Embree bakes drop the same texels. Where it has only some (a glTF
  // level's closed convex meshes), a point in one is enclosed, and the implementation's own
  // test answers for the rest.
  bool enclosed(const glm::dvec3& p, const glm::dvec3& n) const {
    if (solids_ && solids_->contains(p + solidsProbe_ * n)) return true;
    return !(solids_ && solidsComplete_) && enclosedByGeometry(p, n);
  }
  // From now on enclosed() asks `solids` about the point `probe` in front of the surface, and
  // only them when they are `complete` (all of the level's solid space). Call it before the
  // first query (queries may run on many threads; this may not).
  void useSolids(std::shared_ptr<const SolidIndex> solids, double probe, bool complete) {
    solids_ = std::move(solids);
    solidsProbe_ = probe;
    solidsComplete_ = complete;
  }
  virtual const char* name() const = 0;
  // False when no segment can ever be blocked (NoOccluder): callers may skip the rays.
  virtual bool canBlock() const { return true; }
  // The solid BSP behind this occluder, if it is one (its cells give the portal regions).
  virtual const SolidBsp* solidBsp() const { return nullptr; }

 protected:
  // enclosed() from the geometry the implementation traces.
  virtual bool enclosedByGeometry(const glm::dvec3& p, const glm::dvec3& n) const = 0;

 private:
  std::shared_ptr<const SolidIndex> solids_;
  double solidsProbe_ = 0.0;
  bool solidsComplete_ = false;
};

// Where the level states its solids (Level::solids), occ's enclosed() asks them about the point
// two ray offsets (eps::kRayOffsetRelative of the level's size) in front of the surface. The
// five Embree rays meet the front faces of world faces that a door brush buries (a brush
// entity does not cut them, as in qbsp) and called 1,584 of e1m1's 1,805 buried points in
// 100k open; the BSP's cells, labelled by votes at their portals and asked two of its own
// offsets (0.66 units) in front, called 120 open points hidden and 18 buried ones open.
// Elsewhere its closed convex meshes (closedConvexMeshes) are asked first: a closed box sunk
// into a glTF room's floor and wall buries faces whose front the rays meet just the same.
void useLevelSolids(const Level& level, Occluder* occ);

// For levels where nothing can block anything (see nothingCanShadow): every segment is clear.
class NoOccluder final : public Occluder {
 public:
  bool occluded(const glm::dvec3&, const glm::dvec3&) const override { return false; }
  bool occludedRay(const glm::dvec3&, const glm::dvec3&, double) const override { return false; }
  void occludedMany(const glm::dvec3&, const glm::dvec3*, size_t n,
                    uint8_t* blocked) const override {
    std::fill(blocked, blocked + n, uint8_t(0));
  }
  const char* name() const override { return "none"; }
  bool canBlock() const override { return false; }

 protected:
  bool enclosedByGeometry(const glm::dvec3&, const glm::dvec3&) const override {
    return false;  // no solid in a convex room
  }
};

// True when no surface can shadow another: every triangle corner of the level lies on or in
// front of every surface's plane (within `tolerance`), and every point or spot light strictly
// in front of each (a directional light comes from outside, so it never qualifies). Then all
// the geometry bounds one convex region from inside (or lies on one side of each plane), and
// a segment between two points of it meets no surface between its ends. Stops at the first
// corner behind a plane, so a non-convex level costs little.
bool nothingCanShadow(const Level& level, const Surfaces& surfaces,
                      const std::vector<LightPoint>& lights, double tolerance);

// Builds one Embree scene of one triangle and throws it away (about 4 ms): the first scene
// build starts Embree's task system, and TBB then dlopen()s its allocator. glibc lets one
// dlopen run at a time, so a dlopen on the bake's thread would wait for the whole image-module
// load running beside it (common/module.h); call this before starting that load.
void startEmbreeRuntime();

class EmbreeOccluder final : public Occluder {
 public:
  // `sceneSize` is the level's L: ray ends are pulled in by eps::kRayOffsetRelative * L.
  EmbreeOccluder(const Patches& patches, double sceneSize);
  ~EmbreeOccluder();
  EmbreeOccluder(const EmbreeOccluder&) = delete;
  EmbreeOccluder& operator=(const EmbreeOccluder&) = delete;

  bool occluded(const glm::dvec3& a, const glm::dvec3& b) const override;
  bool occludedRay(const glm::dvec3& a, const glm::dvec3& dir, double maxDistance) const override;
  // rtcOccluded8 packets of the segments (1.7x the single-ray rate in bench/bsp_bench).
  void occludedMany(const glm::dvec3& a, const glm::dvec3* ends, size_t n,
                    uint8_t* blocked) const override;
  const char* name() const override { return "embree"; }
  double offset() const { return offset_; }
  // The patch the ray from a (unit direction dir) meets first, beyond the offset; kInvalidId
  // when it leaves the level (a sun's test for sky, light/sun.cpp).
  PatchId firstHit(const glm::dvec3& a, const glm::dvec3& dir) const;

 protected:
  // Five rays over the hemisphere (the normal and four at 60 degrees from it): enclosed when
  // every one first hits the back of a surface, as from inside a closed solid. One ray that
  // escapes or meets a front face means open space (a crack in an open level cannot make a
  // visible point look enclosed unless all five go through cracks).
  bool enclosedByGeometry(const glm::dvec3& p, const glm::dvec3& n) const override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double offset_;
};

}  // namespace baker
