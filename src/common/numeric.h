// Every tolerance baker uses, in one place, with its unit and why it has its size.
// Lengths are relative to the level's size L (the diagonal of its bounding box) unless noted;
// the stage that uses them multiplies by L, so a level in millimetres and one in kilometres
// are treated alike.
#pragma once
#include <cfloat>
#include <cmath>

namespace baker::eps {

// Rounding noise of a glTF float position: half an ulp of its magnitude is FLT_EPSILON/2 times
// |p|. Welding and plane tests may never be tighter than a few times this, or float data
// exported far from its node origin would fall apart into cracks.
inline constexpr double kFloatPositionNoise = FLT_EPSILON;  // times |local position| * scale

// Vertices closer than this (times L) are one vertex. 1e-6 L is 1 um in a 1 m room: far below
// any modelled feature, far above double rounding (1e-16), and above float noise for levels
// whose meshes are near their node origin. Raised to 4x the float noise where that is larger.
inline constexpr double kWeldRelative = 1e-6;
inline constexpr double kWeldNoiseFactor = 4.0;

// Two triangles are coplanar when their normals differ by less than this angle (radians)...
// 0.1 degree: a tessellated cylinder needs over 3600 segments before its facets would merge,
// while float-exported flat walls (normal noise ~1e-6 rad) stay whole.
inline constexpr double kCoplanarAngle = 1.745329251994e-3;  // 0.1 degree
// ...and each vertex lies within this distance (times L) of the seed triangle's plane. Ten
// times the weld distance: welded corners may move that much, and a plane through them tilts.
inline constexpr double kCoplanarDistanceRelative = 1e-5;

// A triangle with area below (this * L)^2 is degenerate and dropped: its edges are at the weld
// scale, so it cannot carry light or be seen by a hemicube pixel.
inline constexpr double kDegenerateAreaRelative = 1e-6;
// A triangle whose area is below this fraction of (longest edge)^2 is a needle: its normal is
// numerically meaningless (area ~ |e1 x e2| loses all digits when its edges are parallel to
// 1e-12 relative), so it is dropped as degenerate too.
inline constexpr double kNeedleAreaRatio = 1e-12;

// A patch-grid cell whose clipped area is below this fraction of a full cell is a sliver and
// is merged into a neighbour: a tenth keeps every patch within about 10:1 of its peers' area
// without moving the patch centroid off its cell.
inline constexpr double kSliverCellFraction = 0.1;
// Clipped polygons with area below this fraction of a full cell are dropped entirely (rounding
// leftovers of Sutherland-Hodgman on edges that coincide with grid lines).
inline constexpr double kClipAreaFloor = 1e-12;
// ceil(w / s) for the grid count is taken after subtracting this, so that 1.0 / 0.25 = 4 cells
// rather than 5 when the quotient comes out a few ulps above an integer.
inline constexpr double kGridCountSlack = 1e-9;

// Relative comparisons: |a - b| <= kRel * max(|a|, |b|) + kAbsFloor.
inline constexpr double kRelativeCompare = 1e-12;

}  // namespace baker::eps
