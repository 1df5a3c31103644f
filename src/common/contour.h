// Lambert's contour integral: the exact form factor from a point to a polygon.
#pragma once
#include <cstddef>
#include <glm/glm.hpp>
#include <vector>

namespace baker {

// Lambert's contour integral (Baum, Rushmeier & Winget 1989, eq. 2): the form factor from a
// differential area at x with unit normal n to the convex polygon `poly` (any orientation),
// after clipping the polygon to the half-space in front of x. Exact up to rounding.
double pointToPolygonFormFactor(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* poly,
                                size_t count);

// The same integral's sum over directed edges, without clipping: ends[2k] -> ends[2k + 1] for
// k < edges, every end in front of x. The terms of an edge and its reverse cancel, so a set of
// polygons of one winding gives the form factor of their union from its outline alone (its
// inner edges dropped in pairs): the polygons' summed form factors, from fewer terms. Signed:
// the absolute value is the form factor.
double edgeFormFactorSum(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* ends,
                         size_t edges);

// The directed edges of `triangles` (three corners each, one winding) left when every edge met
// in both directions is dropped, as pairs of ends for edgeFormFactorSum.
std::vector<glm::dvec3> outlineEdges(const std::vector<glm::dvec3>& triangles);

}  // namespace baker
