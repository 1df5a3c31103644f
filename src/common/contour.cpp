// Lambert's contour integral for the form factor from a differential area to a polygon
// (Baum, Rushmeier & Winget 1989, "Improving radiosity solutions through the use of analytically
// determined form-factors", eq. 2).
#include "common/contour.h"

#include <cmath>
#include <numbers>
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

}  // namespace baker
