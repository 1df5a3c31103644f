// Convex 3D polygon helpers shared by the solid BSP's cell walks (bspray/cells.h) and the Quake
// brush reader (level/quake_map.cpp): a split by a thick plane, area and centroid.
#pragma once
#include <glm/glm.hpp>
#include <vector>

namespace baker {

using Polygon3 = std::vector<glm::dvec3>;

// Cuts `in` by the plane (n, d) (front: n . x > d) into its front and back parts; vertices
// within eps of the plane go to both, so pieces meet where the plane's thickness says they do.
inline void splitPolygon(const Polygon3& in, const glm::dvec4& plane, double eps, Polygon3* front,
                         Polygon3* back) {
  front->clear();
  back->clear();
  const glm::dvec3 n(plane);
  const size_t k = in.size();
  for (size_t i = 0; i < k; ++i) {
    const glm::dvec3 &a = in[i], &c = in[(i + 1) % k];
    const double da = glm::dot(n, a) - plane.w, dc = glm::dot(n, c) - plane.w;
    const int sa = da > eps ? 1 : (da < -eps ? -1 : 0), sc = dc > eps ? 1 : (dc < -eps ? -1 : 0);
    if (sa >= 0) front->push_back(a);
    if (sa <= 0) back->push_back(a);
    if (sa * sc < 0) {
      const glm::dvec3 m = a + (da / (da - dc)) * (c - a);
      front->push_back(m);
      back->push_back(m);
    }
  }
}

inline double polygonArea(const Polygon3& p) {
  glm::dvec3 sum(0.0);
  for (size_t k = 1; k + 1 < p.size(); ++k) sum += glm::cross(p[k] - p[0], p[k + 1] - p[0]);
  return 0.5 * glm::length(sum);
}

// The area centroid of a convex polygon (its fan's triangle centroids, weighted by area); the
// first vertex when it has no area.
inline glm::dvec3 polygonCentroid(const Polygon3& p) {
  glm::dvec3 c(0.0);
  double w = 0.0;
  for (size_t k = 1; k + 1 < p.size(); ++k) {
    const double t = 0.5 * glm::length(glm::cross(p[k] - p[0], p[k + 1] - p[0]));
    c += t * (p[0] + p[k] + p[k + 1]) / 3.0;
    w += t;
  }
  return w > 0.0 ? c / w : (p.empty() ? c : p[0]);
}

}  // namespace baker
