// Lambert's contour integral for the form factor from a differential area to a polygon
// (Baum, Rushmeier & Winget 1989, "Improving radiosity solutions through the use of analytically
// determined form-factors", eq. 2).
#include "common/contour.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>
#include <vector>

namespace baker {

double pointToPolygonFormFactor(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* poly,
                                size_t count) {
  // Clip to the half-space in front of x: the contour formula holds only for the visible part.
  // Each edge adds at most two vertices (its start and a crossing); patch pieces have a handful,
  // so the clipped copy lives on the stack (a heap vector per call cost more than the sum).
  constexpr size_t kStack = 32;
  glm::dvec3 stackBuf[kStack];
  std::vector<glm::dvec3> heapBuf;
  glm::dvec3* clipped = stackBuf;
  if (2 * count > kStack) {
    heapBuf.resize(2 * count);
    clipped = heapBuf.data();
  }
  size_t m = 0;
  for (size_t k = 0; k < count; ++k) {
    const glm::dvec3& a = poly[k];
    const glm::dvec3& b = poly[(k + 1) % count];
    const double da = glm::dot(a - x, n), db = glm::dot(b - x, n);
    if (da >= 0) clipped[m++] = a;
    if ((da >= 0) != (db >= 0)) clipped[m++] = a + (da / (da - db)) * (b - a);
  }
  // F = 1/(2 pi) sum_k gamma_k (n . (r_k x r_k+1) / |r_k x r_k+1|), gamma the angle between
  // r_k and r_k+1; the sign is fixed by taking the absolute value at the end (either winding).
  double sum = 0.0;
  if (m < 3) return 0.0;
  for (size_t k = 0; k < m; ++k) {
    const glm::dvec3 r0 = clipped[k] - x, r1 = clipped[(k + 1) % m] - x;
    const glm::dvec3 c = glm::cross(r0, r1);
    const double cl = glm::length(c);
    if (cl == 0.0) continue;
    const double gamma = std::atan2(cl, glm::dot(r0, r1));
    sum += gamma * glm::dot(n, c) / cl;
  }
  return std::abs(sum) / (2.0 * std::numbers::pi);
}

double edgeFormFactorSum(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* ends,
                         size_t edges) {
  double sum = 0.0;
  for (size_t k = 0; k < edges; ++k) {
    const glm::dvec3 r0 = ends[2 * k] - x, r1 = ends[2 * k + 1] - x;
    const glm::dvec3 c = glm::cross(r0, r1);
    const double cl = glm::length(c);
    if (cl == 0.0) continue;
    sum += std::atan2(cl, glm::dot(r0, r1)) * glm::dot(n, c) / cl;
  }
  return sum / (2.0 * std::numbers::pi);
}

std::vector<glm::dvec3> outlineEdges(const std::vector<glm::dvec3>& triangles) {
  struct Edge {
    glm::dvec3 a, b;
  };
  std::vector<Edge> all;
  for (size_t t = 0; t + 2 < triangles.size(); t += 3)
    for (int k = 0; k < 3; ++k) all.push_back({triangles[t + k], triangles[t + (k + 1) % 3]});
  auto less = [](const glm::dvec3& u, const glm::dvec3& v) {
    return u.x < v.x || (u.x == v.x && (u.y < v.y || (u.y == v.y && u.z < v.z)));
  };
  // Undirected key: the smaller end first; an edge cancels against one of the other direction.
  std::vector<size_t> order(all.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto key = [&](size_t i) {
    return less(all[i].a, all[i].b) ? std::pair(all[i].a, all[i].b) : std::pair(all[i].b, all[i].a);
  };
  std::sort(order.begin(), order.end(), [&](size_t i, size_t j) {
    const auto ki = key(i), kj = key(j);
    return less(ki.first, kj.first) || (ki.first == kj.first && less(ki.second, kj.second));
  });
  std::vector<uint8_t> dropped(all.size(), 0);
  for (size_t s = 0; s < order.size();) {
    size_t e = s;
    while (e < order.size() && key(order[e]) == key(order[s])) ++e;
    // Within one undirected edge, pair each forward copy with a backward one.
    std::vector<size_t> fwd, back;
    for (size_t k = s; k < e; ++k)
      (less(all[order[k]].a, all[order[k]].b) ? fwd : back).push_back(order[k]);
    for (size_t k = 0; k < std::min(fwd.size(), back.size()); ++k)
      dropped[fwd[k]] = dropped[back[k]] = 1;
    s = e;
  }
  std::vector<glm::dvec3> ends;
  for (size_t i = 0; i < all.size(); ++i)
    if (!dropped[i]) {
      ends.push_back(all[i].a);
      ends.push_back(all[i].b);
    }
  return ends;
}

}  // namespace baker
