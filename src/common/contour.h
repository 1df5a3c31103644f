// Lambert's contour integral: the exact form factor from a point to a polygon.
#pragma once
#include <cstddef>
#include <glm/glm.hpp>

namespace baker {

// Lambert's contour integral (Baum, Rushmeier & Winget 1989, eq. 2): the form factor from a
// differential area at x with unit normal n to the convex polygon `poly` (any orientation),
// after clipping the polygon to the half-space in front of x. Exact up to rounding.
double pointToPolygonFormFactor(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* poly,
                                size_t count);

}  // namespace baker
