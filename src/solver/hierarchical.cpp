// Hierarchical radiosity with clustering (issue 15).
//
// Hanrahan, Salzman & Aupperle 1991 ("A rapid hierarchical radiosity algorithm"): light moves
// along links between nodes of a hierarchy, each link at the coarsest level its estimated error
// allows, refined where B F times that error is large (their "BF refinement"), re-refined as B
// becomes known. Smits, Arvo & Greenberg 1994 ("A clustering algorithm for radiosity in complex
// environments"): the hierarchy continues above the surfaces into clusters, so linking starts
// from one root self-link instead of n^2 patch pairs. Here the leaves are baker's patches (the
// field the lightmaps read is per patch); above them each surface's patches, then the surfaces,
// are halved at the median (buildClusterTree), so every node below a surface is flat.
//
// The transport of a link from source node s to receiver node r (r at its area centroid, s at
// its flux centroid, distance d, unit direction w from r to s) is, for every patch p below r,
//     H_p += (n_p . w) (-w . P_s) V / (pi d^2),     P_s = sum over patches q below s of B_q a_q n_q
// (a Lambertian patch's radiant intensity is B a cos / pi; a point source's irradiance I cos /
// d^2). A flat node clamps its one cosine per link. A cluster of several surfaces sums cosines
// linearly, which is exact only where each of its patches faces every point of the other node:
// then P_s is pulled up the tree exactly and the irradiance vector sum_links w (-w . P_s) V /
// (pi d^2) is pushed down exactly, each patch taking its own cosine (a cluster of floor and
// ceiling patches lit from above lights only the floor); where the cones say otherwise the pair
// is split. Two patches too near for a point transfer get the ray-cast form factor (Lambert's
// contour integral with visibility rays), the engine the `raycast` method uses. V is the share
// of a few rays between random points of the two nodes.
//
// Error per link, per unit source radiosity: the unoccluded bound a_s / (pi d^2) times the point
// approximation's relative error 3 delta^2 / (1 - delta)^2, delta = (R_r + R_s) / d (first-order
// terms cancel about the centroids), plus sin of how far a flat node's cone reaches past 90
// degrees, plus the whole bound where the rays disagree (partial visibility); a pair every ray
// finds blocked carries nothing, to the rays' doubt. A link is kept where that times the
// source's mean B is at most `linkTolerance` times the receiver's own mean H (as last solved,
// with a floor for black corners). The system is solved by Jacobi sweeps (gather along links,
// push down, B = E + rho H) to the Gauss-Seidel tolerance, then links whose error grew with B,
// or whose receiver turned out darker, are refined and the solve continues.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <numbers>

#include "bspray/occluder.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/parallel.h"
#include "common/polygon3.h"
#include "common/random.h"
#include "solver/solver.h"

namespace baker {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kClusterRays = 4;        // visibility rays per link above two patches
constexpr int kLeafGrid = 2;           // patch-to-patch links: 2 x 2 sub-sample points each side
constexpr int kContactSourceGrid = 4;  // a source partly inside a solid: 4 x 4, as its share
// The constant of the delta^2 term: chosen, not derived; the tests measure what it gives.
constexpr double kPointErrorScale = 3.0;
// Rays all blocked: the visible share they could have missed (about 3/n at 95% confidence for
// n rays, the "rule of three").
constexpr double kBlockedDoubt = 3.0 / kClusterRays;
// Receivers darker than this share of the level's mean source radiosity get its error, not
// their own (a relative error of black is not worth links).
constexpr double kDimFloor = 1e-2;
constexpr int kMaxRounds = 8;  // refine-and-solve rounds before stopping regardless
constexpr size_t kPairsPerTask = 16;
constexpr size_t kBreadthFirstPairs = 8192;  // pairs split on one thread before the tasks start

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
double max3(const glm::dvec3& v) { return std::max({v.x, v.y, v.z}); }

// One direction of light: from node s to node r.
// 20 bytes (single precision is ample for a coefficient; the sums are in double).
struct Link {
  uint32_t r, s;
  float k;         // point link: the visible share V; exact link: the form factor F_rs, V included
  float errPerB;   // estimated irradiance error per unit of s's mean radiosity
  uint32_t exact;  // 1: between two patches, by rayCastPairFormFactor
};
static_assert(sizeof(Link) == 20);
Link makeLink(uint32_t r, uint32_t s, double k, double errPerB, bool exact) {
  return {r, s, float(k), float(errPerB), exact ? 1u : 0u};
}

struct Pair {
  uint32_t r, s;
};

// Per channel, a vector per node (P_s pulled up, irradiance vectors pushed down).
struct Vec3x3 {
  glm::dvec3 c[3]{glm::dvec3(0.0), glm::dvec3(0.0), glm::dvec3(0.0)};
};

// The cluster hierarchy: every surface's patches first (so a node below a surface is flat and
// its cosines can be clamped exactly), then the surfaces; both halved at the median along the
// longest extent of their centroids. Nodes are numbered before their children and leaves
// depth-first, so node n holds the patches order[start[n] .. start[n] + size[n]).
struct ClusterTree {
  std::vector<uint32_t> first, second, start, size;
  std::vector<PatchId> leafPatch;  // kInvalidPatch above the patches
  std::vector<PatchId> order;
  size_t nodes() const { return leafPatch.size(); }
};

ClusterTree buildClusterTree(const Patches& P) {
  ClusterTree t;
  struct Item {
    glm::dvec3 c;
    uint32_t id;
  };
  using It = std::vector<Item>::iterator;
  auto addNode = [&t]() {
    for (auto* v : {&t.first, &t.second, &t.start, &t.size}) v->push_back(0);
    t.leafPatch.push_back(kInvalidPatch);
    return uint32_t(t.nodes() - 1);
  };
  auto medianSplit = [](It b, It e) {
    glm::dvec3 lo(1e300), hi(-1e300);
    for (It i = b; i != e; ++i) lo = glm::min(lo, i->c), hi = glm::max(hi, i->c);
    const glm::dvec3 ext = hi - lo;
    const int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    const It mid = b + (e - b) / 2;
    std::nth_element(b, mid, e, [axis](const Item& x, const Item& y) {
      return x.c[axis] < y.c[axis] || (x.c[axis] == y.c[axis] && x.id < y.id);
    });
    return mid;
  };
  std::vector<Item> patchItems(P.size());
  for (PatchId p = 0; p < P.size(); ++p) patchItems[p] = {P.centroid[p], p};
  std::vector<Item> surfaceItems;
  for (size_t sf = 0; sf + 1 < P.surfacePatchOffsets.size(); ++sf) {
    glm::dvec3 m(0.0);
    double a = 0.0;
    for (PatchId p = P.surfacePatchOffsets[sf]; p < P.surfacePatchOffsets[sf + 1]; ++p)
      m += P.area[p] * P.centroid[p], a += P.area[p];
    if (P.surfacePatchOffsets[sf + 1] > P.surfacePatchOffsets[sf])
      surfaceItems.push_back({a > 0 ? m / a : P.centroid[P.surfacePatchOffsets[sf]], uint32_t(sf)});
  }
  // Over surfaces until one is left, then over its patches (a contiguous id range of
  // patchItems, split in place) down to single patches.
  std::function<uint32_t(It, It, bool)> build = [&](It b, It e, bool ofSurfaces) -> uint32_t {
    if (ofSurfaces && e - b == 1)
      return build(patchItems.begin() + P.surfacePatchOffsets[b->id],
                   patchItems.begin() + P.surfacePatchOffsets[b->id + 1], false);
    const uint32_t n = addNode();
    t.start[n] = uint32_t(t.order.size());
    if (!ofSurfaces && e - b == 1) {
      t.leafPatch[n] = b->id;
      t.order.push_back(b->id);
    } else {
      const It mid = medianSplit(b, e);
      const uint32_t first = build(b, mid, ofSurfaces);
      const uint32_t second = build(mid, e, ofSurfaces);
      t.first[n] = first, t.second[n] = second;
    }
    t.size[n] = uint32_t(t.order.size()) - t.start[n];
    return n;
  };
  if (!surfaceItems.empty()) build(surfaceItems.begin(), surfaceItems.end(), true);
  if (t.order.size() != P.size())
    throw InvariantError(
        fmt::format("the cluster hierarchy holds {} of {} patches (a patch "
                    "outside its surface's range)",
                    t.order.size(), P.size()));
  return t;
}

class Hierarchy {
 public:
  Hierarchy(const Patches& P, const Occluder& occ, const HemicubeEyes* eyes,
            const std::vector<glm::dvec3>& directH, const SolverSettings& s, unsigned threads,
            uint64_t seed)
      : P_(P),
        occ_(occ),
        eyes_(eyes),
        s_(s),
        threads_(resolveThreads(threads)),
        seed_(seed),
        H0_(directH.empty() ? std::vector<glm::dvec3>(P.size(), glm::dvec3(0.0)) : directH) {}

  Radiosity run(const ProgressFn& progress);

 private:
  void buildTree();
  bool leaf(uint32_t n) const { return leafPatch_[n] != kInvalidPatch; }
  // True when every point of node b lies on or behind the plane of node a (a within one surface).
  bool behindPlane(uint32_t a, uint32_t b) const;
  glm::dvec3 randomPoint(uint32_t node, Rng& rng) const;
  // How many of kClusterRays segments between random points of r and s are unblocked.
  int countVisible(uint32_t r, uint32_t s) const;
  // A link for the pair, or nothing, or the pairs it splits into (appended to `more`).
  void decide(Pair pr, std::vector<Link>* links, std::vector<Pair>* more) const;
  // The links made by refining `work`, in chunks (the breadth-first part, then one per task):
  // bucket() takes them from there, so they are never held twice.
  using LinkChunks = std::vector<std::vector<Link>>;
  LinkChunks refine(std::vector<Pair> work) const;
  void pull(const std::vector<glm::dvec3>& B);
  void setAllowed(const std::vector<glm::dvec3>& H);
  // Irradiance per patch from the links, for the radiosities the last pull() saw.
  void gather(std::vector<glm::dvec3>* H);
  // links_ and `added` together, grouped by receiver, into links_; `added` is emptied.
  void bucket(LinkChunks* added);
  void checkMemory(size_t links) const;

  const Patches& P_;
  const Occluder& occ_;
  const HemicubeEyes* eyes_;
  const SolverSettings& s_;
  unsigned threads_;
  uint64_t seed_;
  std::vector<glm::dvec3> H0_;

  ClusterTree bvh_;
  std::vector<PatchId> leafPatch_;  // per node: its patch, or kInvalidPatch above the patches
  // Area below the node. B and H are averages over whole patches, as the other solvers give them
  // (a patch half under a block: H is half its exposed part's), so a patch's flux is A B.
  std::vector<double> area_;
  std::vector<double> share_;  // per patch: its exposed share (1 outside contact)
  std::vector<glm::dvec3> lo_, hi_;
  std::vector<glm::dvec3> centre_;  // exposed-area centroid (first-order terms cancel about it)
  std::vector<double> radius_;      // bounding radius about centre_
  std::vector<glm::dvec3> axis_;    // normal cone: axis (unit) and half-angle (radians)
  std::vector<double> halfAngle_;
  std::vector<PatchId> plane_;     // a patch whose plane holds the whole node, or kInvalidPatch
  std::vector<double> cumArea_;    // over bvh_.order: exposed area before each position
  std::vector<SubSample> points_;  // per patch: [pointOffsets_[p], pointOffsets_[p+1])
  std::vector<uint32_t> pointOffsets_;
  // Per patch, the points its light is seen at as a source of an exact link: points_ outside
  // contact; for a patch partly inside a solid, a grid over all of it (the enclosed points are
  // blocked from every receiver), so the visible share of its area is measured, not of its
  // exposed part alone.
  std::vector<SubSample> sourcePoints_;
  std::vector<uint32_t> sourceOffsets_;
  // Per node: the irradiance error a link into it may carry, linkTolerance times its patches'
  // mean H (as last solved), at least linkTolerance times kDimFloor of the mean source radiosity.
  std::vector<double> allowed_;
  double floor_ = 0.0;

  std::vector<Link> links_, spare_;
  std::vector<uint64_t> linkOffsets_;   // per receiver node, after bucket()
  std::vector<Vec3x3> Pn_;              // per node: P_s
  std::vector<glm::dvec3> Bleaf_;       // per node: its patch's B (leaves only)
  std::vector<double> bmax_;            // per node: max channel of the area-mean B
  std::vector<glm::dvec3> flux_;        // per node: sum a B below it
  std::vector<glm::dvec3> fluxCentre_;  // per node: centroid of that flux (area centroid if dark)
  std::vector<Vec3x3> E_;               // per node: gathered irradiance vectors
  std::vector<glm::dvec3> Hexact_;      // per node: scalar irradiance (exact and flat links)
};

void Hierarchy::buildTree() {
  bvh_ = buildClusterTree(P_);
  const size_t N = bvh_.nodes();
  leafPatch_ = bvh_.leafPatch;
  area_.assign(N, 0.0);
  lo_.assign(N, glm::dvec3(1e300));
  hi_.assign(N, glm::dvec3(-1e300));
  axis_.assign(N, glm::dvec3(0.0));
  halfAngle_.assign(N, kPi);
  plane_.assign(N, kInvalidPatch);
  const bool hasShare = eyes_ && eyes_->share.size() == P_.size();
  share_.assign(P_.size(), 1.0);
  if (hasShare) share_ = eyes_->share;
  for (uint32_t n = 0; n < N; ++n) {
    if (!leaf(n)) continue;
    const PatchId p = leafPatch_[n];
    area_[n] = P_.area[p];
    for (uint32_t q = P_.pieceOffsets[p]; q < P_.pieceOffsets[p + 1]; ++q)
      for (uint32_t v = P_.vertexOffsets[q]; v < P_.vertexOffsets[q + 1]; ++v) {
        lo_[n] = glm::min(lo_[n], P_.vertices[v]);
        hi_[n] = glm::max(hi_[n], P_.vertices[v]);
      }
    axis_[n] = P_.area[p] * P_.normal[p];
    plane_[n] = p;
  }
  // Children have larger indices than their parents: one backward pass.
  for (size_t n = N; n-- > 0;) {
    if (leaf(uint32_t(n))) continue;
    const uint32_t a = bvh_.first[n], b = bvh_.second[n];
    area_[n] = area_[a] + area_[b];
    lo_[n] = glm::min(lo_[a], lo_[b]);
    hi_[n] = glm::max(hi_[a], hi_[b]);
    axis_[n] = axis_[a] + axis_[b];  // area-weighted normal sums, normalised below
    if (plane_[a] != kInvalidPatch && plane_[b] != kInvalidPatch &&
        P_.surface[plane_[a]] == P_.surface[plane_[b]])
      plane_[n] = plane_[a];
  }
  // The transport's centre: the area centroid, where the first-order terms of the kernel's
  // expansion over the node integrate to zero; the radius bounds the box about it.
  centre_.assign(N, glm::dvec3(0.0));
  radius_.assign(N, 0.0);
  std::vector<glm::dvec3> moment(N, glm::dvec3(0.0));
  for (size_t n = N; n-- > 0;)
    moment[n] = leaf(uint32_t(n)) ? P_.area[leafPatch_[n]] * P_.centroid[leafPatch_[n]]
                                  : moment[bvh_.first[n]] + moment[bvh_.second[n]];
  for (size_t n = 0; n < N; ++n) {
    centre_[n] = area_[n] > 0 ? moment[n] / area_[n] : 0.5 * (lo_[n] + hi_[n]);
    const glm::dvec3 far = glm::max(glm::abs(hi_[n] - centre_[n]), glm::abs(centre_[n] - lo_[n]));
    radius_[n] = glm::length(far) * (1.0 + eps::kBoundingRadiusSlack);
  }
  // The cone's half-angle: the widest patch normal from the axis, over the node's run.
  for (size_t n = 0; n < N; ++n) {
    const double len = glm::length(axis_[n]);
    if (!(len > 0.0)) {
      axis_[n] = glm::dvec3(0, 0, 1);
      halfAngle_[n] = kPi;
      continue;
    }
    axis_[n] /= len;
    double minCos = 1.0;
    for (uint32_t k = bvh_.start[n]; k < bvh_.start[n] + bvh_.size[n]; ++k)
      minCos = std::min(minCos, glm::dot(axis_[n], P_.normal[bvh_.order[k]]));
    halfAngle_[n] = std::acos(std::clamp(minCos, -1.0, 1.0));
  }
  cumArea_.assign(P_.size() + 1, 0.0);
  for (size_t k = 0; k < P_.size(); ++k) {
    const PatchId p = bvh_.order[k];
    cumArea_[k + 1] = cumArea_[k] + P_.area[p] * share_[p];  // rays leave from exposed parts
  }
  // Sample points of each patch, all on it: the exposed eyes of patches in contact; a 2 x 2 grid
  // on a patch of one (convex) piece; else each piece's centroid by its area. A sub-cell's
  // centroid over several pieces can fall between them (the saw-tooth pieces of a stair's side
  // on pandora: inside the stair, where every ray is blocked).
  std::vector<SubSample> sub;
  pointOffsets_.assign(1, 0);
  sourceOffsets_.assign(1, 0);
  for (PatchId p = 0; p < P_.size(); ++p) {
    if (eyes_ && p < eyes_->points.size() && !eyes_->points[p].empty()) {
      sub = eyes_->points[p];
    } else if (P_.pieceOffsets[p + 1] - P_.pieceOffsets[p] == 1) {
      patchSubSamples(P_, p, kLeafGrid, &sub);
    } else {
      sub.clear();
      double total = 0.0;
      for (uint32_t q = P_.pieceOffsets[p]; q < P_.pieceOffsets[p + 1]; ++q) {
        const Polygon3 piece(P_.vertices.begin() + P_.vertexOffsets[q],
                             P_.vertices.begin() + P_.vertexOffsets[q + 1]);
        const double a = polygonArea(piece);
        if (a > 0.0) sub.push_back({polygonCentroid(piece), a}), total += a;
      }
      for (SubSample& x : sub) x.weight /= total;
      if (sub.empty()) sub.push_back({P_.centroid[p], 1.0});
    }
    points_.insert(points_.end(), sub.begin(), sub.end());
    pointOffsets_.push_back(uint32_t(points_.size()));
    if (share_[p] < 1.0) patchSubSamples(P_, p, kContactSourceGrid, &sub);
    sourcePoints_.insert(sourcePoints_.end(), sub.begin(), sub.end());
    sourceOffsets_.push_back(uint32_t(sourcePoints_.size()));
  }
}

bool Hierarchy::behindPlane(uint32_t a, uint32_t b) const {
  const PatchId p = plane_[a];
  if (p == kInvalidPatch) return false;
  const glm::dvec3 n = P_.normal[p];
  const double offset = glm::dot(n, P_.centroid[p]);
  // The box corner farthest along n (the support point), against the plane with slack for the
  // surface's own flatness tolerance.
  const glm::dvec3 far(n.x >= 0 ? hi_[b].x : lo_[b].x, n.y >= 0 ? hi_[b].y : lo_[b].y,
                       n.z >= 0 ? hi_[b].z : lo_[b].z);
  const double slack = eps::kRayOffsetRelative * (radius_[0] + 1.0);
  return glm::dot(n, far) - offset <= slack;
}

// A point on the node, uniform by exposed area: a patch by area, then one of its sample points
// by weight (the exposed eyes where the patch is in contact, so no ray starts inside a solid).
glm::dvec3 Hierarchy::randomPoint(uint32_t node, Rng& rng) const {
  const uint32_t b = bvh_.start[node], e = b + bvh_.size[node];
  const double pick = cumArea_[b] + rng.next() * (cumArea_[e] - cumArea_[b]);
  const auto it = std::upper_bound(cumArea_.begin() + b + 1, cumArea_.begin() + e + 1, pick);
  const uint32_t k = std::min(e - 1, uint32_t(it - cumArea_.begin()) - 1);
  const PatchId p = bvh_.order[k];
  double u = rng.next();
  for (uint32_t i = pointOffsets_[p]; i < pointOffsets_[p + 1]; ++i) {
    u -= points_[i].weight;
    if (u < 0.0 || i + 1 == pointOffsets_[p + 1]) return points_[i].point;
  }
  return P_.centroid[p];
}

int Hierarchy::countVisible(uint32_t r, uint32_t s) const {
  Rng rng(seed_, (uint64_t(r) << 32) | s, 0);
  int visible = 0;
  for (int k = 0; k < kClusterRays; ++k) {
    const glm::dvec3 x = randomPoint(r, rng), y = randomPoint(s, rng);
    visible += !occ_.occluded(x, y);
  }
  return visible;
}

void Hierarchy::decide(Pair pr, std::vector<Link>* links, std::vector<Pair>* more) const {
  const uint32_t r = pr.r, s = pr.s;
  if (r == s) {  // a node's light to itself: a flat patch sends none, a cluster splits
    if (leaf(r)) return;
    const uint32_t a = bvh_.first[r], b = bvh_.second[r];
    more->insert(more->end(), {{a, a}, {a, b}, {b, a}, {b, b}});
    return;
  }
  if (behindPlane(r, s) || behindPlane(s, r)) return;
  const glm::dvec3 between = centre_[s] - centre_[r];
  const double d = glm::length(between), R = radius_[r] + radius_[s];
  int visible = -1;  // rays not cast yet
  if (d > R) {
    const double delta = R / d, beta = std::asin(delta);
    const glm::dvec3 w = between / d;
    const double ar = std::acos(std::clamp(glm::dot(axis_[r], w), -1.0, 1.0));
    const double as = std::acos(std::clamp(-glm::dot(axis_[s], w), -1.0, 1.0));
    // Every patch of one faces away from every point of the other: nothing passes.
    if (ar - halfAngle_[r] - beta >= 0.5 * kPi || as - halfAngle_[s] - beta >= 0.5 * kPi) return;
    // Past 90 degrees the linear cosines are wrong (a patch facing away would get a negative
    // share), by up to sin(excess) of the bound where a cone reaches `excess` beyond it.
    const double excess = std::max(0.0, ar + halfAngle_[r] + beta - 0.5 * kPi) +
                          std::max(0.0, as + halfAngle_[s] + beta - 0.5 * kPi);
    const double bound = area_[s] / (kPi * d * d);
    const double geo = bound * (kPointErrorScale * delta * delta / ((1.0 - delta) * (1.0 - delta)) +
                                std::sin(std::min(excess, 0.5 * kPi)));
    const double B = bmax_[s];
    // A cluster of several surfaces sums cosines linearly, so it must face the other wholly.
    const bool orientOk = (plane_[r] != kInvalidPatch || ar + halfAngle_[r] + beta < 0.5 * kPi) &&
                          (plane_[s] != kInvalidPatch || as + halfAngle_[s] + beta < 0.5 * kPi);
    if (orientOk && geo * B <= allowed_[r]) {
      visible = countVisible(r, s);
      const bool partial = visible > 0 && visible < kClusterRays;
      const double err = geo + (partial ? bound : 0.0);
      if (err * B <= allowed_[r]) {
        links->push_back(makeLink(r, s, double(visible) / kClusterRays, err, false));
        return;
      }
    }
  }
  // Before splitting: a pair every ray finds blocked (rooms on two sides of a wall) carries
  // nothing, to the doubt of its rays: the share they could have missed, times the most the
  // pair could carry (a form factor of at most 1, or the unoccluded bound when apart).
  // The rays only where the answer could be "accept" (the same links, fewer rays).
  const double most = d > R ? std::min(1.0, area_[s] / (kPi * (d - R) * (d - R))) : 1.0;
  const double blockedErr = most * kBlockedDoubt;
  if (blockedErr * bmax_[s] <= allowed_[r]) {
    if (visible < 0) visible = countVisible(r, s);
    if (visible == 0) {
      links->push_back(makeLink(r, s, 0.0, blockedErr, false));
      return;
    }
  }
  if (leaf(r) && leaf(s)) {
    const PatchId p = leafPatch_[r], q = leafPatch_[s];
    const double F = rayCastPairFormFactor(
        P_, p, q, &points_[pointOffsets_[p]], pointOffsets_[p + 1] - pointOffsets_[p],
        &sourcePoints_[sourceOffsets_[q]], sourceOffsets_[q + 1] - sourceOffsets_[q], occ_);
    if (F > 0.0) links->push_back(makeLink(r, s, F, 0.0, true));
    return;
  }
  // Split the larger node (a patch cannot be split).
  const bool splitR = !leaf(r) && (leaf(s) || radius_[r] >= radius_[s]);
  if (splitR)
    more->insert(more->end(), {{bvh_.first[r], s}, {bvh_.second[r], s}});
  else
    more->insert(more->end(), {{r, bvh_.first[s]}, {r, bvh_.second[s]}});
}

// Refines the pairs to links: breadth first on this thread until there is work for every
// worker, then depth first in fixed tasks whose links are joined in task order (the result does
// not depend on the thread count: a pair's decision depends on the pair alone).
Hierarchy::LinkChunks Hierarchy::refine(std::vector<Pair> work) const {
  LinkChunks chunks(1);
  std::vector<Link>& out = chunks[0];
  const size_t enough = kBreadthFirstPairs;  // not by thread count: the order must not change
  while (!work.empty() && work.size() < enough) {
    std::vector<Pair> next;
    for (const Pair& p : work) decide(p, &out, &next);
    work.swap(next);
  }
  const size_t tasks = (work.size() + kPairsPerTask - 1) / kPairsPerTask;
  chunks.resize(1 + tasks);
  std::vector<Link>* per = chunks.data() + 1;
  parallelFor(tasks, threads_, [&](size_t t, unsigned) {
    const size_t b = t * kPairsPerTask, e = std::min(work.size(), b + kPairsPerTask);
    std::vector<Pair> stack(work.rbegin() + std::ptrdiff_t(work.size() - e),
                            work.rbegin() + std::ptrdiff_t(work.size() - b));
    while (!stack.empty()) {
      const Pair p = stack.back();
      stack.pop_back();
      const size_t before = stack.size();
      decide(p, &per[t], &stack);
      std::reverse(stack.begin() + std::ptrdiff_t(before), stack.end());
    }
  });
  return chunks;
}

void Hierarchy::checkMemory(size_t links) const {
  const double limit = s_.maxMatrixBytes > 0 ? s_.maxMatrixBytes : defaultMatrixMemoryLimit();
  const double bytes = double(links) * sizeof(Link);
  if (bytes > limit)
    throw ComputeError("", fmt::format("the hierarchical solver's {} links take {:.2f} GB, over "
                                       "{} {:.2f} GB; use a larger {}",
                                       links, bytes / 1e9, settingName("max_matrix_memory"),
                                       limit / 1e9, settingName("link_tolerance")));
}

// Links grouped by receiver (a stable counting sort, so the order stays deterministic: links_
// first, then the chunks in order, as if appended). Each chunk is freed once copied, so the
// links exist twice only while being copied: the 1M-triangle level's peak memory went from
// 14.9 to 12.4 GB (docs/measurements.md), every link the same.
void Hierarchy::bucket(LinkChunks* added) {
  const size_t N = bvh_.nodes();
  size_t total = links_.size();
  for (const std::vector<Link>& c : *added) total += c.size();
  checkMemory(total);
  linkOffsets_.assign(N + 1, 0);
  for (const Link& l : links_) ++linkOffsets_[l.r + 1];
  for (const std::vector<Link>& c : *added)
    for (const Link& l : c) ++linkOffsets_[l.r + 1];
  for (size_t n = 0; n < N; ++n) linkOffsets_[n + 1] += linkOffsets_[n];
  // Into a buffer kept between rounds: a fresh one of this size is pages the kernel must map
  // every round (15% of pandora's run went to page faults). Too small, it is freed before the
  // larger one is made, so the two never coexist.
  if (spare_.capacity() < total) std::vector<Link>().swap(spare_);
  spare_.resize(total);
  std::vector<uint64_t> fill(linkOffsets_.begin(), linkOffsets_.end() - 1);
  for (const Link& l : links_) spare_[fill[l.r]++] = l;
  for (std::vector<Link>& c : *added) {
    for (const Link& l : c) spare_[fill[l.r]++] = l;
    std::vector<Link>().swap(c);
  }
  added->clear();
  links_.swap(spare_);
}

// Error relative to each receiver's own light (Hanrahan et al.'s BF criterion measures it
// against one absolute epsilon, which leaves rooms lit through a doorway 100% wrong when their
// light is below it), with a floor so that black corners do not refine without end.
void Hierarchy::setAllowed(const std::vector<glm::dvec3>& H) {
  const size_t N = bvh_.nodes();
  std::vector<double> sum(N, 0.0);
  for (size_t n = N; n-- > 0;)
    sum[n] = leaf(uint32_t(n)) ? area_[n] * max3(H[leafPatch_[n]])
                               : sum[bvh_.first[n]] + sum[bvh_.second[n]];
  allowed_.resize(N);
  for (size_t n = 0; n < N; ++n)
    allowed_[n] = std::max(floor_, s_.linkTolerance * (area_[n] > 0 ? sum[n] / area_[n] : 0.0));
}

void Hierarchy::pull(const std::vector<glm::dvec3>& B) {
  const size_t N = bvh_.nodes();
  Pn_.assign(N, Vec3x3{});
  Bleaf_.assign(N, glm::dvec3(0.0));
  flux_.assign(N, glm::dvec3(0.0));
  std::vector<glm::dvec3>& flux = flux_;
  std::vector<glm::dvec3> moment(N, glm::dvec3(0.0));  // sum over patches of (a B summed) c
  for (size_t n = N; n-- > 0;) {
    if (leaf(uint32_t(n))) {
      const PatchId p = leafPatch_[n];
      // What an exact link sees: the exitance of the patch's exposed part. B is the mean over
      // all of the patch, whose part inside a solid reflects nothing (its H is the exposed
      // part's times the share), so the exposed part reflects (B - E) / share. The link's F
      // counts the part of the patch its receiver sees (sourcePoints_): from afar all of it but
      // the hidden points, from the wall of the solid it runs under only the exposed part. With
      // B itself the blocks' faces took the floor beside them at its diluted B: the Cornell
      // blocks 0.5-0.8% dark.
      Bleaf_[n] = share_[p] > 0.0 && share_[p] < 1.0
                      ? P_.emission[p] + (B[p] - P_.emission[p]) / share_[p]
                      : B[p];
      flux[n] = area_[n] * B[p];
      moment[n] = (flux[n].x + flux[n].y + flux[n].z) * P_.centroid[p];
      for (int c = 0; c < 3; ++c) Pn_[n].c[c] = flux[n][c] * P_.normal[p];
    } else {
      const uint32_t a = bvh_.first[n], b = bvh_.second[n];
      flux[n] = flux[a] + flux[b];
      moment[n] = moment[a] + moment[b];
      for (int c = 0; c < 3; ++c) Pn_[n].c[c] = Pn_[a].c[c] + Pn_[b].c[c];
    }
  }
  fluxCentre_.resize(N);
  for (size_t n = 0; n < N; ++n) {
    const double total = flux[n].x + flux[n].y + flux[n].z;
    fluxCentre_[n] = leaf(uint32_t(n)) ? P_.centroid[leafPatch_[n]]
                     : total > 0.0     ? moment[n] / total
                                       : centre_[n];
  }
  bmax_.assign(N, 0.0);
  for (size_t n = 0; n < N; ++n) bmax_[n] = area_[n] > 0 ? max3(flux[n]) / area_[n] : 0.0;
}

void Hierarchy::gather(std::vector<glm::dvec3>* H) {
  const size_t N = bvh_.nodes();
  E_.assign(N, Vec3x3{});
  Hexact_.assign(N, glm::dvec3(0.0));
  parallelFor(N, threads_, [&](size_t r, unsigned) {
    Vec3x3 e;
    glm::dvec3 h(0.0);
    // A flat receiver (one surface) takes its own clamped cosine per link; a cluster of several
    // surfaces gathers irradiance vectors that each patch dots with its normal after the push.
    const bool flatR = plane_[r] != kInvalidPatch;
    const glm::dvec3 nr = flatR ? P_.normal[plane_[r]] : glm::dvec3(0.0);
    for (uint64_t k = linkOffsets_[r]; k < linkOffsets_[r + 1]; ++k) {
      const Link& l = links_[k];
      const double lk = l.k;
      if (l.exact) {
        h += lk * Bleaf_[l.s];
        continue;
      }
      if (lk == 0.0) continue;  // blocked
      // From r's area centroid to s's flux centroid: where s's light comes from this sweep, so a
      // bright patch at the edge of a dark cluster is not moved to its middle.
      const glm::dvec3 between = fluxCentre_[l.s] - centre_[r];
      const double d2 = glm::dot(between, between);
      if (!(d2 > 0.0)) continue;
      const glm::dvec3 w = between / std::sqrt(d2);
      const double kd = lk / (kPi * d2);
      // pi times the source's radiant intensity towards r: a flat source's clamped cosine times
      // its flux, a cluster's linear sum (never below zero).
      glm::dvec3 intensity;
      if (plane_[l.s] != kInvalidPatch) {
        intensity = std::max(0.0, -glm::dot(P_.normal[plane_[l.s]], w)) * flux_[l.s];
      } else {
        for (int c = 0; c < 3; ++c) intensity[c] = std::max(0.0, -glm::dot(w, Pn_[l.s].c[c]));
      }
      if (flatR)
        h += (kd * std::max(0.0, glm::dot(nr, w))) * intensity;
      else
        for (int c = 0; c < 3; ++c) e.c[c] += (kd * intensity[c]) * w;
    }
    E_[r] = e;
    Hexact_[r] = h;
  });
  // Push: every node's scalar irradiance and vectors reach its patches through its descendants.
  for (size_t n = 0; n < N; ++n) {
    if (leaf(uint32_t(n))) {
      const PatchId p = leafPatch_[n];
      glm::dvec3 h = Hexact_[n];
      for (int c = 0; c < 3; ++c) h[c] += std::max(0.0, glm::dot(P_.normal[p], E_[n].c[c]));
      // The links measured H on the patch's exposed part (its eyes); the patch's mean is that
      // times the exposed share, and nothing for a patch wholly inside a solid (the floor under
      // a block), whatever its flat cluster received (8% on the Cornell box's floor otherwise).
      (*H)[p] = share_[p] * h;
      continue;
    }
    for (uint32_t child : {bvh_.first[n], bvh_.second[n]}) {
      Hexact_[child] += Hexact_[n];
      for (int c = 0; c < 3; ++c) E_[child].c[c] += E_[n].c[c];
    }
  }
}

Radiosity Hierarchy::run(const ProgressFn& progress) {
  const auto t0 = Clock::now();
  const size_t n = P_.size();
  Radiosity r;
  r.method = SolverMethod::Hierarchical;
  r.B.assign(n, glm::dvec3(0.0));
  r.H = H0_;
  r.Hdirect.assign(n, glm::dvec3(0.0));
  if (n == 0) {
    r.converged = true;
    return r;
  }
  double linkSeconds = 0.0;
  auto t = Clock::now();
  buildTree();
  double sourceFlux = 0.0, totalArea = 0.0;
  for (PatchId p = 0; p < n; ++p) {
    r.B[p] = P_.emission[p] + P_.reflectance[p] * H0_[p];
    sourceFlux += P_.area[p] * max3(r.B[p]);
    totalArea += P_.area[p];
  }
  floor_ = s_.linkTolerance * kDimFloor * (totalArea > 0 ? sourceFlux / totalArea : 0.0);
  // The first links are made for a guess of B with the ambient term of Cohen et al. 1988 (sec. 4:
  // the source light spread evenly, reflected 1 / (1 - rho_avg) times), so that links between
  // surfaces that only reflect are not all made coarse for B = 0 and split in the next round.
  // The solve starts from B = E + rho H0 regardless.
  {
    glm::dvec3 sourceAvg(0.0), rhoAvg(0.0);
    for (PatchId p = 0; p < n; ++p) {
      sourceAvg += P_.area[p] * r.B[p];
      rhoAvg += P_.area[p] * P_.reflectance[p];
    }
    if (totalArea > 0) sourceAvg /= totalArea, rhoAvg /= totalArea;
    const glm::dvec3 ambient = sourceAvg / glm::max(glm::dvec3(1.0) - rhoAvg, glm::dvec3(1e-3));
    std::vector<glm::dvec3> guess(n), guessH(n);
    for (PatchId p = 0; p < n; ++p) {
      guessH[p] = H0_[p] + ambient;
      guess[p] = P_.emission[p] + P_.reflectance[p] * guessH[p];
    }
    pull(guess);
    setAllowed(guessH);
  }
  LinkChunks added = refine({{0, 0}});
  linkSeconds += since(t);
  const uint64_t maxIter = s_.maxIterations ? s_.maxIterations : 100000;
  std::vector<glm::dvec3> H(n);
  r.converged = false;
  for (int round = 0; round < kMaxRounds; ++round) {
    t = Clock::now();
    bucket(&added);
    linkSeconds += since(t);
    // Jacobi sweeps to the tolerance (Gauss-Seidel's measure: the largest change of B over the
    // largest reflected B).
    bool converged = false;
    while (r.iterations < maxIter) {
      gather(&H);
      double maxChange = 0.0, maxReflected = 0.0;
      for (PatchId p = 0; p < n; ++p) {
        H[p] += H0_[p];
        const glm::dvec3 reflected = P_.reflectance[p] * H[p];
        const glm::dvec3 B = P_.emission[p] + reflected;
        maxChange = std::max(maxChange, max3(glm::abs(B - r.B[p])));
        maxReflected = std::max(maxReflected, max3(reflected));
        r.B[p] = B;
        r.H[p] = H[p];
      }
      pull(r.B);
      ++r.iterations;
      r.finalValue = maxReflected > 0 ? maxChange / maxReflected : 0.0;
      r.history.push_back({r.iterations, since(t0), r.finalValue});
      if (r.finalValue <= s_.tolerance) {
        converged = true;
        break;
      }
    }
    // Links whose error grew with the radiosity they now carry, or whose receiver turned out
    // darker than guessed, are refined.
    t = Clock::now();
    setAllowed(r.H);
    auto needsSplit = [this](const Link& l) {
      return !l.exact && double(l.errPerB) * bmax_[l.s] > allowed_[l.r];
    };
    std::vector<Pair> split;
    for (const Link& l : links_)
      if (needsSplit(l)) split.push_back({l.r, l.s});
    ++r.refinementRounds;
    if (split.empty() || !converged || round + 1 == kMaxRounds) {
      r.converged = converged;
      r.unrefinedLinks = split.size();
      linkSeconds += since(t);
      break;
    }
    links_.erase(std::remove_if(links_.begin(), links_.end(), needsSplit), links_.end());
    added = refine(std::move(split));
    linkSeconds += since(t);
    if (progress && !progress(size_t(round + 1), size_t(kMaxRounds))) throw Cancelled();
  }
  std::vector<Link>().swap(spare_);
  r.links = links_.size();
  for (const Link& l : links_) r.exactLinks += l.exact;
  // Hdirect: H0 plus one bounce of the emitters the lightmaps recompute per texel.
  std::vector<glm::dvec3> Bdirect(n, glm::dvec3(0.0));
  for (PatchId p = 0; p < n; ++p)
    if (s_.directEmitters.empty() || s_.directEmitters[p]) Bdirect[p] = P_.emission[p];
  pull(Bdirect);
  gather(&r.Hdirect);
  for (PatchId p = 0; p < n; ++p) r.Hdirect[p] += H0_[p];
  // Hemitters: one bounce of the others, the same way.
  for (PatchId p = 0; p < n; ++p)
    Bdirect[p] =
        s_.directEmitters.empty() || s_.directEmitters[p] ? glm::dvec3(0.0) : P_.emission[p];
  pull(Bdirect);
  r.Hemitters.assign(n, glm::dvec3(0.0));
  gather(&r.Hemitters);
  r.energy = frontBalance(P_, H0_, r.H);
  r.energy.escaped = r.energy.emitted - r.energy.absorbed;
  r.rowSeconds = linkSeconds;
  r.seconds = since(t0);
  return r;
}

}  // namespace

Radiosity solveHierarchical(const Patches& patches, const Occluder& occluder,
                            const HemicubeEyes* eyes, const std::vector<glm::dvec3>& directH,
                            const SolverSettings& settings, unsigned threads, uint64_t seed,
                            const ProgressFn& progress) {
  return Hierarchy(patches, occluder, eyes, directH, settings, threads, seed).run(progress);
}

}  // namespace baker
