// Walking polygons through a solid BSP's cells: the pieces portals.cpp and seal.cpp share.
// Private to src/bspray.
//
// Pushing a polygon down the tree uses the builder's rule: vertices within the tree's epsilon of
// a plane are on it; a polygon wholly on a plane goes to the side its offset direction points to
// (a patch's front, a portal's front or back); one with vertices on both sides is split.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <numeric>
#include <vector>

#include "bspray/bsp.h"
#include "common/polygon3.h"

namespace baker::cells {

using Poly = Polygon3;

inline double signedDistance(const glm::dvec4& plane, const glm::dvec3& x) {
  return glm::dot(glm::dvec3(plane), x) - plane.w;
}

// Cuts `in` by the plane into its front and back parts; vertices within eps of the plane go to
// both (the builder's split, so pieces meet the tree's cells the way the tree was built).
void splitPoly(const Poly& in, const glm::dvec4& plane, double eps, Poly* front, Poly* back);

double polyArea(const Poly& p);
double polyPerimeter(const Poly& p);
glm::dvec3 polyCentroid(const Poly& p);  // of the vertices (enough to mark a point inside)

// Leaves have no index of their own in the tree: a leaf is its parent node and the side
// (2 * nodes ids; the root as a leaf is parent -1, front: id 2^32 - 2, never used by a tree with
// a node).
inline uint32_t leafId(int32_t parent, bool front) {
  return 2u * uint32_t(parent) + (front ? 0u : 1u);
}

struct UnionFind {
  std::vector<uint32_t> parent;
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(uint32_t a, uint32_t b) { parent[find(a)] = find(b); }
};

// Per node: its parent and whether it is the parent's front child (-1 for the root).
struct Parents {
  std::vector<int32_t> parent;
  std::vector<uint8_t> front;
  explicit Parents(const SolidBsp& t);
};

// A square of half-side `R` on node n's plane around the projection of `centre`, clipped to the
// node's cell (the half-spaces of its ancestors): the part of the plane a portal can lie in.
Poly nodeFace(const SolidBsp& t, const Parents& up, size_t n, const glm::dvec3& centre, double R);

// Pushes `poly` into the subtree `start` (the `front` child of `parent`), calling
// fn(leafId, solid, piece) for every piece with the leaf it ends in. `dir` is the side of the
// polygon whose neighbourhood is meant: a polygon lying on a plane goes where dir points.
template <class Fn>
void descend(const SolidBsp& t, int32_t start, int32_t parent, bool front, Poly poly,
             const glm::dvec3& dir, Fn&& fn) {
  struct Item {
    int32_t node, parent;
    bool front;
    Poly poly;
  };
  std::vector<Item> stack;
  stack.push_back({start, parent, front, std::move(poly)});
  Poly f, b;
  while (!stack.empty()) {
    Item it = std::move(stack.back());
    stack.pop_back();
    if (it.node < 0) {
      fn(leafId(it.parent, it.front), it.node == kSolidLeaf, it.poly);
      continue;
    }
    const glm::dvec4& pl = t.plane[it.node];
    bool anyFront = false, anyBack = false;
    for (const glm::dvec3& x : it.poly) {
      const double d = signedDistance(pl, x);
      anyFront |= d > t.epsilon;
      anyBack |= d < -t.epsilon;
    }
    if (!anyFront && !anyBack) {
      const bool toFront = glm::dot(dir, glm::dvec3(pl)) > 0.0;
      stack.push_back(
          {toFront ? t.front[it.node] : t.back[it.node], it.node, toFront, std::move(it.poly)});
    } else if (!anyBack) {
      stack.push_back({t.front[it.node], it.node, true, std::move(it.poly)});
    } else if (!anyFront) {
      stack.push_back({t.back[it.node], it.node, false, std::move(it.poly)});
    } else {
      splitPoly(it.poly, pl, t.epsilon, &f, &b);
      if (f.size() >= 3) stack.push_back({t.front[it.node], it.node, true, f});
      if (b.size() >= 3) stack.push_back({t.back[it.node], it.node, false, b});
    }
  }
}

}  // namespace baker::cells
