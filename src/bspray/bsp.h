// A solid BSP tree (Naylor, Amanatides & Thibault 1990, "Merging BSP trees yields polyhedral
// set operations"; the "solid leaf" form used by Quake-era tools): space cut by the level's
// surface planes into convex cells that are solid or empty. "Is this segment blocked?" becomes a
// walk down the tree, splitting the segment where it crosses a plane.
//
// Needs: Level and Surfaces (each surface's plane and triangles). Gives: the tree as flat arrays
// (STYLE.md), occlusion and clipping queries, a versioned binary save/load.
//
// The tree is only meaningful for a sealed level: bspray/seal.h floods it from outside, labels
// its cells from that flood and says where it leaks; callers fall back to Embree when it does
// (SPEC.md --shadows auto).
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <string>
#include <vector>

#include "bspray/occluder.h"
#include "surface/surface.h"

namespace baker {

// Child references: >= 0 a node index, or one of the two leaves.
inline constexpr int32_t kEmptyLeaf = -1;
inline constexpr int32_t kSolidLeaf = -2;

struct BspWeights {
  // score = split * (polygons cut) + balance * |front - back| - coplanar * (polygons on the plane)
  // Defaults from bench/bsp_bench: penalising splits alone gave the smallest trees and the
  // fastest queries on every closed level measured (1.9x faster than 8/1/2 on 4.8k triangles,
  // though 3x deeper); docs/measurements.md has the table.
  double split = 32.0, balance = 0.0, coplanar = 0.0;
  int candidates = 24;  // planes tried per node (spread over the list); 0 = every unused plane
};

struct BspStats {
  uint64_t nodes = 0, emptyLeaves = 0, solidLeaves = 0;
  uint32_t depth = 0;
  uint64_t polygonsIn = 0, polygonsAfterSplits = 0;
  double seconds = 0.0;
};

struct SolidBsp {
  std::vector<glm::dvec4> plane;  // per node: (n, d), front is n . x > d
  std::vector<int32_t> front, back;
  std::vector<uint8_t> axis;  // per node: 0-2 when the plane is axis-aligned (that axis), else 3
  std::vector<glm::dvec3> boundsMin, boundsMax;  // per node: of the polygons below it
  uint64_t fingerprint = 0;  // of the geometry it was built from (levelFingerprint)
  double epsilon = 0.0;      // plane thickness used to build and query (level units)
  double offset = 0.0;       // segment ends are pulled in by this before a query
  BspStats stats;

  // True when the segment from a to b (each end moved inward by `offset`) passes through solid
  // space. A segment that runs within `epsilon` of a plane is taken to lie on its front.
  bool occluded(const glm::dvec3& a, const glm::dvec3& b) const;
  // The segment up to its first solid cell, the end pulled back by `offset` into empty space
  // (collision-style line clipping); b itself when nothing blocks.
  glm::dvec3 clip(const glm::dvec3& a, const glm::dvec3& b) const;
  // Which leaf a point is in (points within epsilon of a plane go front).
  bool solidAt(const glm::dvec3& p) const;
};

struct Closedness {
  bool closed = true;
  uint64_t openEdges = 0;
  std::vector<glm::dvec3> openEdgeSamples;  // midpoints of up to 8 open edges: where it leaks
  // "N open or non-manifold edges (an open edge at [x, y, z])", for messages and the plan.
  std::string describe() const;
};

// From the surface stage's welded-edge counts: every edge must have exactly two triangles.
Closedness checkClosed(const Surfaces& surfaces);

// A surface polygon lying on a node's plane, clipped to that node's cell: what covers the
// node's portals (bspray/seal.h). Indexed by node.
struct CoplanarPiece {
  std::vector<glm::dvec3> v;
  SurfaceId surface = 0;
};
using NodeFaces = std::vector<std::vector<CoplanarPiece>>;

// Leaves are labelled by the classic rule (empty in front of the last plane, solid behind),
// right for a welded closed mesh; sealSolidBsp (seal.h) relabels them from the flood fill.
SolidBsp buildSolidBsp(const Level& level, const Surfaces& surfaces, const BspWeights& weights = {},
                       NodeFaces* onPlane = nullptr);

// The BSP as an Occluder (a closed level's outside is solid: a ray that leaves it is blocked).
class BspOccluder final : public Occluder {
 public:
  explicit BspOccluder(SolidBsp bsp) : bsp_(std::make_shared<const SolidBsp>(std::move(bsp))) {}
  explicit BspOccluder(std::shared_ptr<const SolidBsp> bsp) : bsp_(std::move(bsp)) {}
  bool occluded(const glm::dvec3& a, const glm::dvec3& b) const override {
    return bsp_->occluded(a, b);
  }
  const char* name() const override { return "bsp"; }
  const SolidBsp* solidBsp() const override { return bsp_.get(); }
  const SolidBsp& tree() const { return *bsp_; }

 protected:
  // The point 2 offsets in front of the surface is in a solid leaf.
  bool enclosedByGeometry(const glm::dvec3& p, const glm::dvec3& n) const override {
    return bsp_->solidAt(p + 2.0 * bsp_->offset * n);
  }

 private:
  std::shared_ptr<const SolidBsp> bsp_;
};

// A hash of the surfaces' triangle corners (exact bits): a saved tree is used only for the
// geometry it was built from.
uint64_t levelFingerprint(const Level& level, const Surfaces& surfaces);

// Versioned binary file: magic "BKRBSP", version, fingerprint, epsilon, offset, then nodes
// depth-first, each a flag byte (bit 0: front child is a node, bit 1: back child is a node, bits
// 2-3: the leaf kinds otherwise) and its plane. load() checks every field and throws InputError on
// damage.
void saveSolidBsp(const SolidBsp& bsp, const std::string& path);
SolidBsp loadSolidBsp(const std::string& path);

}  // namespace baker
