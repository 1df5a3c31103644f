// Convex 2D polygon helpers shared by patch subdivision and sub-patch sampling:
// Sutherland-Hodgman clipping against an axis-aligned half-plane, area and centroid (shoelace).
#pragma once
#include <glm/glm.hpp>
#include <vector>

namespace baker {

using Polygon2 = std::vector<glm::dvec2>;

// Clips `in` to {p : sign * (p[axis] - bound) <= 0}. New vertices lie exactly on the line, so
// the two cells sharing a grid line share their clipped edge.
inline void clipHalfPlane(const Polygon2& in, int axis, double bound, double sign, Polygon2* out) {
  out->clear();
  const size_t n = in.size();
  for (size_t i = 0; i < n; ++i) {
    const glm::dvec2& a = in[i];
    const glm::dvec2& b = in[(i + 1) % n];
    const double da = sign * (a[axis] - bound), db = sign * (b[axis] - bound);
    if (da <= 0) out->push_back(a);
    if ((da < 0 && db > 0) || (da > 0 && db < 0)) {
      const double t = da / (da - db);
      glm::dvec2 p = a + t * (b - a);
      p[axis] = bound;
      out->push_back(p);
    }
  }
}

// Clips `poly` in place to the rectangle [lo, hi] (infinite bounds are skipped).
inline void clipToRect(Polygon2& poly, glm::dvec2 lo, glm::dvec2 hi, Polygon2& scratch) {
  const double bounds[4] = {lo.x, hi.x, lo.y, hi.y};
  for (int k = 0; k < 4 && poly.size() >= 3; ++k) {
    if (!std::isfinite(bounds[k])) continue;
    clipHalfPlane(poly, k / 2, bounds[k], (k % 2) ? 1.0 : -1.0, &scratch);
    poly.swap(scratch);
  }
}

inline double polygonArea(const Polygon2& p) {
  double a = 0.0;
  for (size_t i = 0, n = p.size(); i < n; ++i) {
    const glm::dvec2& u = p[i];
    const glm::dvec2& v = p[(i + 1) % n];
    a += u.x * v.y - v.x * u.y;
  }
  return 0.5 * a;
}

inline glm::dvec2 polygonCentroid(const Polygon2& p, double area) {
  glm::dvec2 c(0.0);
  for (size_t i = 0, n = p.size(); i < n; ++i) {
    const glm::dvec2& u = p[i];
    const glm::dvec2& v = p[(i + 1) % n];
    c += (u + v) * (u.x * v.y - v.x * u.y);
  }
  return c / (6.0 * area);
}

}  // namespace baker
