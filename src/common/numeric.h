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
inline constexpr double kWeldRelative = 1e-6, kWeldNoiseFactor = 4.0;

// Two triangles are coplanar when their normals differ by less than this angle (radians)...
// 0.1 degree: a tessellated cylinder needs over 3600 segments before its facets would merge,
// while float-exported flat walls (normal noise ~1e-6 rad) stay whole.
inline constexpr double kCoplanarAngle = 1.745329251994e-3;  // 0.1 degree
// ...and each vertex lies within this distance (times L) of the seed triangle's plane. Ten
// times the weld distance: welded corners may move that much, and a plane through them tilts.
inline constexpr double kCoplanarDistanceRelative = 1e-5;
static_assert(kCoplanarDistanceRelative > 9.9 * kWeldRelative,
              "planes must tolerate welded corners");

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
static_assert(kClipAreaFloor < 1e-6 * kSliverCellFraction, "a clip leftover is never a sliver");
// ceil(w / s) for the grid count is taken after subtracting this, so that 1.0 / 0.25 = 4 cells
// rather than 5 when the quotient comes out a few ulps above an integer.
inline constexpr double kGridCountSlack = 1e-9;

// Relative comparisons: |a - b| <= kRel * max(|a|, |b|) + kAbsFloor.
inline constexpr double kRelativeCompare = 1e-12;

// Hemicube clipping (times L): the near plane, and the base plane of the side faces. Geometry
// in the emitter's own plane (its surface, coplanar neighbours) has |height| at the rounding
// level of (p - eye) . n, about 1e-16 L; 1e-9 L is far above that and far below any real
// geometry's distance from a wall (a 1e-4 gap in a unit room is 1e5 times larger).
inline constexpr double kHemicubeNearRelative = 1e-9, kHemicubeBaseRelative = 1e-9;
// Hemicube polygon edges shorter than this (pixels) are not used as half-planes: clip artefacts
// (a grid corner on the base plane leaves two crossings 1e-7 px apart) whose direction is
// rounding noise. Vertices are never merged, which would move the neighbouring edges by more
// than kEdgeTie and open cracks against the polygon across them.
inline constexpr double kMicroEdge = 1e-6;
// A pixel centre this close to a polygon edge (pixels) is on it, and the fill rule's tie-break
// decides. Copies of one edge in two polygons (from two surfaces' frames, or split by grid
// lines into T-junctions) differ by ~1e-13 px: 1e-9 covers that 10^4 times over, and moves
// coverage by at most a 1e-9 px band.
inline constexpr double kEdgeTie = 1e-9;
static_assert(kEdgeTie < 1e-2 * kMicroEdge, "the tie band is far inside the shortest edge used");
// An edge is horizontal for the tie-break when |dy| <= this times its length.
inline constexpr double kEdgeDirection = 1e-9;
// Relative depth handicap of back faces in the hemicube: 16 float ulps of 1/w, so a back face
// wins a pixel only when it is nearer by more than 1e-6 of the distance (a real view into an
// open solid), never by the rounding of a shared silhouette edge.
inline constexpr double kBackFaceDepthBias = 1e-6;
// The same for rays (in float): a back face takes a ray only when nearer than the front face by
// this share of its distance (a doubleSided triangle's reversed copy meets the ray at the same
// distance to within a few float roundings, ~1e-7 each).
inline constexpr double kRayBackFaceTie = 1e-5;

// Ray origins and ends are moved off surfaces by this (times L) in the Embree methods. Embree
// intersects in float (relative precision 6e-8 of the coordinates, which baker centres on the
// level so they are at most about L): 1e-5 L is over 100 float ulps, and below any gap a level
// models on purpose except the "plates 1e-4 apart" kind, which the hemicube handles.
inline constexpr double kRayOffsetRelative = 1e-5;
static_assert(kHemicubeNearRelative < 1e-3 * kRayOffsetRelative,
              "hemicubes resolve gaps far below what rays step over");

// The smallest denominator baker divides by where a quantity may be exactly zero (an area, a
// flux, a distance): far below any physical value (1e-300 of a unit), far above the smallest
// double (5e-324), so a ratio with a zero numerator stays 0 and never becomes NaN.
inline constexpr double kTinyPositive = 1e-300;
static_assert(kTinyPositive > DBL_MIN, "a normal double, so dividing by it stays finite");

// Relative floor of "largest value" comparisons (compare's per-patch difference): below 1e-9 of
// the brightest B, a patch is black for the comparison, and rounding (1e-16 relative) cannot
// turn into a large relative error there.
inline constexpr double kCompareFloor = 1e-9;
static_assert(kCompareFloor > 100 * kRelativeCompare, "black is far above equal-within-rounding");

// Texel emitters (light/emitter.cpp):
// - a visibility share below 1 - this counts as partly hidden (a penumbra). Shares are sums of
//   point weights that add up to 1 within ~1e-15; 1e-12 keeps rounding from flagging a fully
//   visible emitter as shadowed.
inline constexpr double kFullyVisible = 1e-12;
static_assert(kFullyVisible > 1e3 * DBL_EPSILON, "weights summing to 1 round by ~1e-15");
// - outline points sit this fraction of the way from a corner to the surface's centre, so they
//   lie on the surface (a ray to an exact corner may graze the neighbouring wall) while staying
//   within 1e-3 of the outline they stand for.
inline constexpr double kOutlineInset = 1e-3;
// - for emitters seen wider than this (radians) the outline and the centre detect a penumbra;
//   for smaller ones the coarse points do: a smaller emitter's penumbra is narrower than 1/20
//   of the blocker's distance, and its coarse points already bracket it.
inline constexpr double kOutlineAngle = 0.05;
// - an emitting surface is uniform when every patch's emission equals the first's within this
//   relative difference: patch emissions are area averages of one value (E a / a), equal up to
//   a few ulps.
inline constexpr double kUniformEmission = 1e-12;
static_assert(kUniformEmission > 1e3 * DBL_EPSILON, "area averages of one value round by ulps");

// Lightmap edge vertices: the least-squares plane through nearby patch cells is used when its
// 3 x 3 normal matrix (sums of (1, x, y) outer products, x and y in cells, entries of order 1 to
// 16) has a determinant above this; collinear cells give 0 up to rounding (~1e-14), and a
// usable fit over three cells in an L gives at least 1.
inline constexpr double kPlaneFitDeterminant = 1e-9;

// Solid BSP: the thickness of a plane is at least this (times L) where the surfaces' own
// coplanarity tolerance is smaller: double rounding of plane offsets is ~1e-16 L.
inline constexpr double kBspEpsilonFloorRelative = 1e-9;
static_assert(kBspEpsilonFloorRelative < kCoplanarDistanceRelative,
              "the floor only matters where surfaces are flatter than the tolerance");
// A saved tree's plane normals must have unit length within this (they were written as unit
// doubles; anything further off is damage, not rounding).
inline constexpr double kSavedUnitNormal = 1e-6;
// A portal piece below this area (times L^2) is a rounding leftover of clipping, not an opening:
// an opening 1e-5 L wide (the ray offset) is 1e-10 L^2.
inline constexpr double kPortalAreaRelative = 1e-10;
static_assert(kPortalAreaRelative <= kRayOffsetRelative * kRayOffsetRelative * 1.0000001,
              "an opening as wide as the ray offset is still a portal");

// Hemicube culling: bounding radii are enlarged by this share so that rounding of the lengths
// never culls a piece that touches the view.
inline constexpr double kBoundingRadiusSlack = 1e-9;
static_assert(kBoundingRadiusSlack > 1e5 * DBL_EPSILON, "far above the rounding of a length");
// Occlusion culling of hemicube spheres: a sphere is hidden where everything drawn is nearer
// than its nearest 1/w times (1 + this). The float depth buffer rounds at 6e-8 relative and a
// pixel's 1/w at ~1e-16; far above both, far below any depth step that matters.
inline constexpr double kOcclusionCullMargin = 1e-6;
static_assert(kOcclusionCullMargin > 8.0 * FLT_EPSILON, "above the float depth's rounding");
// Near plane of a 24-bit depth buffer (OSMesa hemicube, preview), times L: ~1e-3 relative depth
// resolution at the far end of the level.
inline constexpr double kDepthBufferNearRelative = 1e-4;
// Software hemicube: a run end or vertex row within this many pixels of an edge gets the exact
// edge test instead of the incremental one (kEdgeTie must be well inside it).
inline constexpr double kExactEdgeBand = 1e-6;
static_assert(kEdgeTie < kExactEdgeBand, "ties are decided by the exact test");

// Patch pieces: a corner turns when the cross product of its edges exceeds this times the
// squared coordinate scale (rounding of 2D coordinates is ~1e-16 of it).
inline constexpr double kTurnRelative = 1e-12;
static_assert(kTurnRelative > 1e3 * DBL_EPSILON, "far above the rounding of a 2D cross product");
// A cell is covered completely when its pieces add up to its area within this share; pieces
// merge when their shared vertices agree within this times the cell size.
inline constexpr double kFullCellRelative = 1e-9;
// Longest-edge choices (frames, sub-grids) prefer the first of edges equal within this share, so
// rounding of equal lengths cannot flip the frame between runs or platforms.
inline constexpr double kLongestEdgeTie = 1e-9;
// A patch's one piece is taken for a rectangle (Gauss points over it) when its corners' right
// angle and parallelogram closure hold within this share of its squared edge lengths: full grid
// cells are rectangles to rounding.
inline constexpr double kRectangleTolerance = 1e-9;

// Spot lights: cos(inner) - cos(outer) is floored at this, so a cone with inner = outer has a
// hard but finite edge (glTF's falloff divides by it).
inline constexpr double kSpotConeWidth = 1e-3;
// Reciprocity balancing stops when every row sum is within this of its target: 1e3 ulps.
inline constexpr double kBalanceTolerance = 1e-13;
static_assert(kBalanceTolerance > 100 * DBL_EPSILON, "reachable by sums of thousands of terms");
// Sweep errors: relative, with a floor of this times the reference's brightest non-emitting node
// (node B) or mean probe (texels); below a thousandth of what the level shows, a relative error
// measures rounding.
inline constexpr double kErrorFloor = 1e-3;

}  // namespace baker::eps
