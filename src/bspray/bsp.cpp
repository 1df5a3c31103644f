// Solid BSP construction and queries.
//
// Build (the classic solid-leaf algorithm, e.g. Naylor 1990; Quake's qbsp): every polygon is a
// surface triangle carrying its surface's plane. At each node one unused plane is chosen by
// score (splits, balance, coplanar count; BspWeights), polygons are classified with a plane of
// thickness epsilon (a polygon with some vertices on the plane and the rest on one side is not
// split), polygons on the plane go front if they face the same way (back if opposite) and are
// marked used, spanning ones are cut in two. A side with no unused polygon left becomes a
// leaf: empty in front of its last plane, solid behind it.
//
// Queries walk a segment down the tree, splitting it where it crosses a plane (ray stabbing);
// the near part is tested before the far part, so occluded() can stop at the first solid cell
// and clip() finds the first boundary.
#include "bspray/bsp.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numeric.h"

namespace baker {
namespace {

struct Poly {
  std::vector<glm::dvec3> v;
  uint32_t plane;  // index into the builder's plane table
  bool used = false;
};

enum Side : int { kFront = 1, kBack = 2, kOn = 0, kSpanning = 3 };

struct Builder {
  const BspWeights& w;
  std::vector<glm::dvec4> planes;  // (n, d) per surface
  double eps;
  SolidBsp out;
  NodeFaces* onPlane = nullptr;

  double dist(uint32_t p, const glm::dvec3& x) const {
    return glm::dot(glm::dvec3(planes[p]), x) - planes[p].w;
  }

  int classify(uint32_t p, const Poly& poly) const {
    int sides = 0;
    for (const glm::dvec3& x : poly.v) {
      const double d = dist(p, x);
      if (d > eps)
        sides |= kFront;
      else if (d < -eps)
        sides |= kBack;
    }
    return sides;  // 0 on, 1 front, 2 back, 3 spanning
  }

  void split(uint32_t p, const Poly& poly, Poly* f, Poly* b) const {
    f->v.clear();
    b->v.clear();
    f->plane = b->plane = poly.plane;
    f->used = b->used = poly.used;
    const size_t n = poly.v.size();
    for (size_t k = 0; k < n; ++k) {
      const glm::dvec3& a = poly.v[k];
      const glm::dvec3& c = poly.v[(k + 1) % n];
      const double da = dist(p, a), dc = dist(p, c);
      const int sa = da > eps ? kFront : (da < -eps ? kBack : kOn);
      const int sc = dc > eps ? kFront : (dc < -eps ? kBack : kOn);
      if (sa != kBack) f->v.push_back(a);
      if (sa != kFront) b->v.push_back(a);
      if ((sa == kFront && sc == kBack) || (sa == kBack && sc == kFront)) {
        const glm::dvec3 m = a + (da / (da - dc)) * (c - a);
        f->v.push_back(m);
        b->v.push_back(m);
      }
    }
  }

  uint32_t choose(const std::vector<Poly>& polys) const {
    std::vector<uint32_t> unused;
    for (uint32_t i = 0; i < polys.size(); ++i)
      if (!polys[i].used) unused.push_back(i);
    const size_t tries =
        w.candidates > 0 ? std::min<size_t>(size_t(w.candidates), unused.size()) : unused.size();
    double best = 1e300;
    uint32_t bestPlane = polys[unused[0]].plane;
    for (size_t t = 0; t < tries; ++t) {
      const uint32_t p = polys[unused[t * unused.size() / tries]].plane;
      double front = 0, back = 0, spans = 0, on = 0;
      for (const Poly& q : polys) {
        switch (classify(p, q)) {
          case kFront:
            ++front;
            break;
          case kBack:
            ++back;
            break;
          case kOn:
            ++on;
            break;
          default:
            ++spans;
        }
      }
      const double score = w.split * spans + w.balance * std::abs(front - back) - w.coplanar * on;
      if (score < best) {
        best = score;
        bestPlane = p;
      }
    }
    return bestPlane;
  }

  // Without recursion (a deep tree must not overflow the call stack: the map fuzzer found one):
  // a stack of pending sides, front popped before back, so nodes are numbered depth-first,
  // front subtree first, exactly as the recursive build numbered them.
  struct Task {
    std::vector<Poly> polys;
    int32_t parent;  // -1: the root
    bool front;
    uint32_t depth;
  };

  void build(std::vector<Poly> polys) {
    std::vector<Task> tasks;
    tasks.push_back({std::move(polys), -1, true, 0});
    while (!tasks.empty()) {
      Task t = std::move(tasks.back());
      tasks.pop_back();
      const int32_t child = side(t);
      if (t.parent >= 0) (t.front ? out.front : out.back)[size_t(t.parent)] = child;
      if (child < 0) continue;
      tasks.push_back({std::move(back_), child, false, t.depth + 1});
      tasks.push_back({std::move(front_), child, true, t.depth + 1});
    }
  }

  // One side: a leaf, or a node whose polygons go to front_ and back_.
  std::vector<Poly> front_, back_;
  int32_t side(Task& t) {
    out.stats.depth = std::max(out.stats.depth, t.depth);
    if (t.depth > 10000)
      throw ComputeError("", "the BSP tree is deeper than 10000 levels (degenerate input?)");
    std::vector<Poly>& polys = t.polys;
    if (std::none_of(polys.begin(), polys.end(), [](const Poly& q) { return !q.used; })) {
      if (t.front)
        ++out.stats.emptyLeaves;
      else
        ++out.stats.solidLeaves;
      return t.front ? kEmptyLeaf : kSolidLeaf;
    }
    const uint32_t p = choose(polys);
    std::vector<Poly> F, B;
    glm::dvec3 lo(1e300), hi(-1e300);
    Poly pf, pb;
    std::vector<CoplanarPiece> here;
    for (Poly& q : polys) {
      for (const glm::dvec3& x : q.v) {
        lo = glm::min(lo, x);
        hi = glm::max(hi, x);
      }
      switch (classify(p, q)) {
        case kFront:
          F.push_back(std::move(q));
          break;
        case kBack:
          B.push_back(std::move(q));
          break;
        case kOn: {
          q.used = true;
          if (onPlane) here.push_back({q.v, q.plane});
          const bool same = glm::dot(glm::dvec3(planes[q.plane]), glm::dvec3(planes[p])) > 0.0;
          (same ? F : B).push_back(std::move(q));
          break;
        }
        default:
          split(p, q, &pf, &pb);
          ++out.stats.polygonsAfterSplits;  // one polygon became two
          if (pf.v.size() >= 3) F.push_back(pf);
          if (pb.v.size() >= 3) B.push_back(pb);
      }
    }
    polys.clear();
    polys.shrink_to_fit();
    const int32_t node = int32_t(out.plane.size());
    out.plane.push_back(planes[p]);
    out.front.push_back(0);
    out.back.push_back(0);
    out.boundsMin.push_back(lo);
    out.boundsMax.push_back(hi);
    ++out.stats.nodes;
    if (onPlane) {
      onPlane->resize(size_t(node) + 1);
      (*onPlane)[size_t(node)] = std::move(here);
    }
    front_ = std::move(F);
    back_ = std::move(B);
    return node;
  }
};

// Per plane: 0, 1 or 2 when its normal has only that component (exactly), else 3.
std::vector<uint8_t> planeAxes(const std::vector<glm::dvec4>& planes) {
  std::vector<uint8_t> axes(planes.size(), 3);
  for (size_t n = 0; n < planes.size(); ++n)
    for (int k = 0; k < 3; ++k)
      if (planes[n][(k + 1) % 3] == 0.0 && planes[n][(k + 2) % 3] == 0.0) axes[n] = uint8_t(k);
  return axes;
}

// Stabbing: does the segment a + t (b - a), t in [0, 1], reach a solid leaf? Walked without
// recursion, with the other parts of split segments on a stack of (node, t0, t1): a segment is
// kept as its parameter range, so a split costs one division and no new points. An axis-aligned
// plane (Quake's PLANE_X/Y/Z) costs one product where a general one costs a dot product; the
// result is the same bits, the other two components being exactly zero. Where the segment
// crosses a plane it enters both children, so a solid child answers at once, an empty one needs
// no visit, and the part behind the plane, where a surface's solid lies, is walked first: any
// solid cell answers an occlusion query, and finding one sooner ends it sooner (bsp_bench:
// 10-15% on every level against near-first).
bool stab(const SolidBsp& t, const glm::dvec3& a, const glm::dvec3& b) {
  struct Part {
    int32_t node;
    double t0, t1;
  };
  // The stack never holds more parts than the tree is deep (one per node on the current path).
  constexpr size_t kLocal = 128;
  Part local[kLocal];
  std::vector<Part> heap;
  Part* stack = local;
  if (t.stats.depth + 1 > kLocal) {
    heap.resize(t.stats.depth + 1);
    stack = heap.data();
  }
  size_t top = 0;
  const glm::dvec3 d = b - a;
  const double eps = t.epsilon;
  int32_t n = 0;
  double t0 = 0.0, t1 = 1.0;
  for (;;) {
    while (n >= 0) {
      const glm::dvec4& P = t.plane[n];
      const uint8_t axis = t.axis[n];
      double base, slope;
      if (axis < 3) {
        base = P[axis] * a[axis] - P.w;
        slope = P[axis] * d[axis];
      } else {
        base = P.x * a.x + P.y * a.y + P.z * a.z - P.w;
        slope = P.x * d.x + P.y * d.y + P.z * d.z;
      }
      const double da = base + t0 * slope, db = base + t1 * slope;
      const int32_t front = t.front[n], back = t.back[n];
      if (da >= -eps && db >= -eps) {
        n = front;
      } else if (da < eps && db < eps) {
        n = back;
      } else {
        if (front == kSolidLeaf || back == kSolidLeaf) return true;
        const double tm = t0 + (da / (da - db)) * (t1 - t0);
        if (da > db) {  // a in front: [t0, tm] in front, [tm, t1] behind
          if (front != kEmptyLeaf) stack[top++] = {front, t0, tm};
          t0 = tm;
        } else {
          if (front != kEmptyLeaf) stack[top++] = {front, tm, t1};
          t1 = tm;
        }
        n = back;
      }
    }
    if (n == kSolidLeaf) return true;
    if (top == 0) return false;
    --top;
    n = stack[top].node;
    t0 = stack[top].t0;
    t1 = stack[top].t1;
  }
}

// The parameter in [ta, tb] of the segment's first entry into a solid leaf, or -1.
double firstSolid(const SolidBsp& t, int32_t n, const glm::dvec3& a, const glm::dvec3& b, double ta,
                  double tb) {
  if (n == kEmptyLeaf) return -1.0;
  if (n == kSolidLeaf) return ta;
  const glm::dvec3 N(t.plane[n]);
  const double da = glm::dot(N, a) - t.plane[n].w, db = glm::dot(N, b) - t.plane[n].w;
  if (da >= -t.epsilon && db >= -t.epsilon) return firstSolid(t, t.front[n], a, b, ta, tb);
  if (da < t.epsilon && db < t.epsilon) return firstSolid(t, t.back[n], a, b, ta, tb);
  const double s = da / (da - db);
  const glm::dvec3 m = a + s * (b - a);
  const double tm = ta + s * (tb - ta);
  const bool aFront = da > db;
  const double hit = firstSolid(t, aFront ? t.front[n] : t.back[n], a, m, ta, tm);
  if (hit >= 0.0) return hit;
  return firstSolid(t, aFront ? t.back[n] : t.front[n], m, b, tm, tb);
}

}  // namespace

Closedness checkClosed(const Surfaces& surfaces) {
  Closedness c;
  c.openEdges = surfaces.stats.boundaryEdges + surfaces.stats.nonManifoldFaces;
  c.closed = c.openEdges == 0;
  c.openEdgeSamples = surfaces.stats.openEdgeSamples;
  return c;
}

uint64_t levelFingerprint(const Level& level, const Surfaces& surfaces) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a over the corners' bytes, in surface order
  for (uint32_t t = 0; t < surfaces.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 p = surfaces.corner(level, t, k);
      unsigned char bytes[24];
      std::memcpy(bytes, &p, 24);
      for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
    }
  return h;
}

std::string Closedness::describe() const {
  std::string s = fmt::format("{} open or non-manifold edges", openEdges);
  if (!openEdgeSamples.empty())
    s += fmt::format(" (an open edge at [{:.6g}, {:.6g}, {:.6g}])", openEdgeSamples[0].x,
                     openEdgeSamples[0].y, openEdgeSamples[0].z);
  return s;
}

SolidBsp buildSolidBsp(const Level& level, const Surfaces& surfaces, const BspWeights& weights,
                       NodeFaces* onPlane) {
  const auto t0 = std::chrono::steady_clock::now();
  Builder b{weights, {}, 0.0, {}, onPlane, {}, {}};
  // Triangles may sit off their surface's fitted plane by up to the coplanarity tolerance.
  b.eps =
      std::max(2.0 * surfaces.stats.planeTolerance, eps::kBspEpsilonFloorRelative * level.size());
  std::vector<Poly> polys;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    const Surface& f = surfaces.surfaces[s];
    b.planes.push_back(glm::dvec4(f.normal, f.offset));
    for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t)
      polys.push_back({{surfaces.corner(level, t, 0), surfaces.corner(level, t, 1),
                        surfaces.corner(level, t, 2)},
                       s});
  }
  b.out.stats.polygonsIn = polys.size();
  b.out.stats.polygonsAfterSplits = polys.size();
  b.out.epsilon = b.eps;
  b.out.offset = std::max(eps::kRayOffsetRelative * level.size(), 4.0 * b.eps);
  if (polys.empty()) {
    b.out.plane.push_back(glm::dvec4(0, 0, 1, 0));
    b.out.front.push_back(kEmptyLeaf);
    b.out.back.push_back(kEmptyLeaf);
    b.out.boundsMin.push_back(glm::dvec3(0.0));
    b.out.boundsMax.push_back(glm::dvec3(0.0));
    if (onPlane) onPlane->assign(1, {});
  } else {
    b.build(std::move(polys));
  }
  b.out.fingerprint = levelFingerprint(level, surfaces);
  b.out.stats.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  b.out.axis = planeAxes(b.out.plane);
  return std::move(b.out);
}

bool SolidBsp::occluded(const glm::dvec3& a, const glm::dvec3& b) const {
  const glm::dvec3 d = b - a;
  const double len = glm::length(d);
  if (len <= 2.0 * offset || plane.empty()) return false;
  const glm::dvec3 u = d / len;
  return stab(*this, a + offset * u, b - offset * u);
}

glm::dvec3 SolidBsp::clip(const glm::dvec3& a, const glm::dvec3& b) const {
  const glm::dvec3 d = b - a;
  const double len = glm::length(d);
  if (len <= 2.0 * offset || plane.empty()) return b;
  const glm::dvec3 u = d / len;
  const glm::dvec3 a2 = a + offset * u, b2 = b - offset * u;
  const double t = firstSolid(*this, 0, a2, b2, 0.0, 1.0);
  if (t < 0.0) return b;
  const double along = std::max(0.0, offset + t * (len - 2.0 * offset) - offset);
  return a + along * u;
}

bool SolidBsp::solidAt(const glm::dvec3& p) const {
  int32_t n = plane.empty() ? kEmptyLeaf : 0;
  while (n >= 0)
    n = glm::dot(glm::dvec3(plane[n]), p) - plane[n].w >= -epsilon ? front[n] : back[n];
  return n == kSolidLeaf;
}

namespace {
constexpr char kMagic[6] = {'B', 'K', 'R', 'B', 'S', 'P'};
constexpr uint32_t kVersion = 3;  // 2: the level fingerprint; 3: leaves labelled by the flood
}  // namespace

void saveSolidBsp(const SolidBsp& t, const std::string& path) {
  std::string bytes(kMagic, 6);
  auto put = [&](const void* p, size_t n) { bytes.append(static_cast<const char*>(p), n); };
  put(&kVersion, 4);
  put(&t.fingerprint, 8);
  put(&t.epsilon, 8);
  put(&t.offset, 8);
  const uint64_t count = t.plane.size();
  put(&count, 8);
  // Depth-first, front before back; a flag byte says which children are nodes.
  std::vector<int32_t> stack{0};
  while (!stack.empty()) {
    const int32_t n = stack.back();
    stack.pop_back();
    const uint8_t flags =
        uint8_t((t.front[n] >= 0 ? 1 : 0) | (t.back[n] >= 0 ? 2 : 0) |
                (t.front[n] == kSolidLeaf ? 4 : 0) | (t.back[n] == kSolidLeaf ? 8 : 0));
    put(&flags, 1);
    put(&t.plane[n], 32);
    put(&t.boundsMin[n], 24);
    put(&t.boundsMax[n], 24);
    if (t.back[n] >= 0) stack.push_back(t.back[n]);
    if (t.front[n] >= 0) stack.push_back(t.front[n]);
  }
  writeFileAtomic(path, bytes);
}

SolidBsp loadSolidBsp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot be opened");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t at = 0;
  auto get = [&](void* p, size_t n) {
    if (bytes.size() - at < n) throw InputError(path, fmt::format("is truncated at byte {}", at));
    std::memcpy(p, bytes.data() + at, n);
    at += n;
  };
  char magic[6];
  get(magic, 6);
  if (std::memcmp(magic, kMagic, 6) != 0) throw InputError(path, "is not a baker BSP file");
  uint32_t version = 0;
  get(&version, 4);
  if (version != kVersion)
    throw InputError(
        path, fmt::format("has BSP format version {}, this baker reads {}", version, kVersion));
  SolidBsp t;
  uint64_t count = 0;
  get(&t.fingerprint, 8);
  get(&t.epsilon, 8);
  get(&t.offset, 8);
  get(&count, 8);
  if (!(t.epsilon >= 0.0) || !(t.offset >= 0.0) || !std::isfinite(t.epsilon) ||
      !std::isfinite(t.offset))
    throw InputError(path, "has a damaged header (epsilon or offset)");
  constexpr size_t kNodeBytes = 1 + 32 + 24 + 24;  // flags, plane, bounds
  if (count == 0 || count > (bytes.size() - at) / kNodeBytes)
    throw InputError(
        path, fmt::format("claims {} nodes, more than its {} bytes hold", count, bytes.size()));
  t.plane.resize(count);
  t.front.resize(count);
  t.back.resize(count);
  t.boundsMin.resize(count);
  t.boundsMax.resize(count);
  // Rebuild child indices from the depth-first order: a stack of (parent, which side) slots.
  struct Slot {
    int32_t parent;
    bool front;
    uint32_t depth;  // of the node that fills the slot (stats.depth sizes query stacks)
  };
  std::vector<Slot> pending{{-1, true, 0}};
  int32_t next = 0;
  while (!pending.empty()) {
    const Slot s = pending.back();
    pending.pop_back();
    if (uint64_t(next) >= count) throw InputError(path, "has more nodes than its header says");
    const int32_t n = next++;
    if (s.parent >= 0) (s.front ? t.front : t.back)[s.parent] = n;
    t.stats.depth = std::max(t.stats.depth, s.depth + 1);  // its children, as the builder counts
    uint8_t flags = 0;
    get(&flags, 1);
    if (flags & ~uint8_t(15) || ((flags & 1) && (flags & 4)) || ((flags & 2) && (flags & 8)))
      throw InputError(path, fmt::format("node {} has invalid flags {}", n, flags));
    get(&t.plane[n], 32);
    get(&t.boundsMin[n], 24);
    get(&t.boundsMax[n], 24);
    const glm::dvec3 N(t.plane[n]);
    if (!std::isfinite(t.plane[n].w) || !(std::abs(glm::length(N) - 1.0) < eps::kSavedUnitNormal))
      throw InputError(path, fmt::format("node {} has a damaged plane", n));
    t.front[n] = (flags & 1) ? 0 : ((flags & 4) ? kSolidLeaf : kEmptyLeaf);
    t.back[n] = (flags & 2) ? 0 : ((flags & 8) ? kSolidLeaf : kEmptyLeaf);
    if (flags & 2) pending.push_back({n, false, s.depth + 1});
    if (flags & 1) pending.push_back({n, true, s.depth + 1});
  }
  if (uint64_t(next) != count || at != bytes.size())
    throw InputError(path, "has trailing or missing nodes");
  t.stats.nodes = count;
  t.axis = planeAxes(t.plane);
  return t;
}

}  // namespace baker
