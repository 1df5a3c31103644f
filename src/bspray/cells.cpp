// Polygon helpers for walking a solid BSP's cells (cells.h).
#include "bspray/cells.h"

#include <cmath>

namespace baker::cells {

void splitPoly(const Poly& in, const glm::dvec4& plane, double eps, Poly* front, Poly* back) {
  splitPolygon(in, plane, eps, front, back);
}

double polyArea(const Poly& p) { return polygonArea(p); }

double polyPerimeter(const Poly& p) {
  double s = 0.0;
  for (size_t k = 0; k < p.size(); ++k) s += glm::length(p[(k + 1) % p.size()] - p[k]);
  return s;
}

glm::dvec3 polyCentroid(const Poly& p) {
  glm::dvec3 c(0.0);
  for (const glm::dvec3& x : p) c += x;
  return p.empty() ? c : c / double(p.size());
}

Parents::Parents(const SolidBsp& t) : parent(t.plane.size(), -1), front(t.plane.size(), 0) {
  for (size_t n = 0; n < t.plane.size(); ++n) {
    if (t.front[n] >= 0) parent[t.front[n]] = int32_t(n), front[t.front[n]] = 1;
    if (t.back[n] >= 0) parent[t.back[n]] = int32_t(n), front[t.back[n]] = 0;
  }
}

Poly nodeFace(const SolidBsp& t, const Parents& up, size_t n, const glm::dvec3& centre, double R) {
  const glm::dvec4& pl = t.plane[n];
  const glm::dvec3 N(pl);
  const glm::dvec3 c = centre - signedDistance(pl, centre) * N;
  const glm::dvec3 axis = std::abs(N.x) < 0.6 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  const glm::dvec3 u = glm::normalize(glm::cross(N, axis)), v = glm::cross(N, u);
  Poly poly{c - R * u - R * v, c + R * u - R * v, c + R * u + R * v, c - R * u + R * v};
  Poly clipped, scratch;
  for (int32_t child = int32_t(n), a = up.parent[n]; a >= 0 && poly.size() >= 3;
       child = a, a = up.parent[a]) {
    splitPoly(poly, t.plane[a], t.epsilon, &clipped, &scratch);
    poly.swap(up.front[child] ? clipped : scratch);
  }
  return poly;
}

}  // namespace baker::cells
