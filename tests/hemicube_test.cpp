// Form factors against closed forms (Howell's catalogue) and conservation laws.
//
// The error of a node-level hemicube form factor has two parts that these tests separate:
//  (1) centre sampling: one hemicube per patch evaluates F(dA -> J) at the patch centroid, a
//      midpoint rule over the sender, with error O(h^2) in the patch size h. The tests compute
//      that midpoint value exactly (Lambert's contour integral at the same centroids), so the
//      closed-form tolerance is |F_mid - F_exact| plus (2).
//  (2) pixels: each hemicube misassigns at most the pixels on the receivers' outlines, at most
//      P * dF_max with P ~ R outline pixels and dF_max = 4/(pi R^2), i.e. 4/(pi R) per hemicube
//      (0.005 at R = 256); over many hemicubes the signed errors cancel to ~1e-5 (measured).
//      Tests assert kPixelTol = 1e-3 against the midpoint value: 100x what is measured, 5x under
//      the single-hemicube worst case.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "common/contour.h"
#include "common/error.h"
#include "ff_util.h"
#include "scenes.h"

using namespace baker;
using namespace baker::test;

namespace {

constexpr double kPixelTol = 1e-3;

// The exact centre-sampled (midpoint-rule) node form factor from node I to node J.
double midpointNodeFF(const TestScene& s, NodeId I, NodeId J) {
  const Patches& P = s.patches;
  double num = 0, den = 0;
  for (PatchId i = 0; i < P.size(); ++i) {
    if (P.node[i] != I) continue;
    double f = 0;
    for (PatchId j = 0; j < P.size(); ++j) {
      if (P.node[j] != J) continue;
      for (uint32_t q = P.pieceOffsets[j]; q < P.pieceOffsets[j + 1]; ++q)
        f += pointToPolygonFormFactor(P.centroid[i], P.normal[i], &P.vertices[P.vertexOffsets[q]],
                                      P.vertexOffsets[q + 1] - P.vertexOffsets[q]);
    }
    num += P.area[i] * f;
    den += P.area[i];
  }
  return num / den;
}

FormFactorSettings hemicube(int res, FormFactorMethod m = FormFactorMethod::Hemicube) {
  FormFactorSettings fs;
  fs.resolution = res;
  fs.method = m;
  return fs;
}

GltfBuilder parallelSquares(float d) {
  GltfBuilder b;
  b.addMesh(quadXY("bottom", {0, 0}, {1, 1}, 0, false, -1));
  b.addMesh(quadXY("top", {0, 0}, {1, 1}, d, true, -1));
  return b;
}

GltfBuilder perpendicularSquares() {
  GltfBuilder b;
  b.addMesh(quadXY("floor", {0, 0}, {1, 1}, 0, false, -1));
  // The wall x = 0, y in [0, 1], z in [0, 1], facing +x (toward the floor's side).
  b.addMesh(fanMesh("wall", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}}));
  return b;
}

// Node 0 -> 1 from both rasterisers at res 256: within kPixelTol of the exact midpoint value,
// and of the closed form by that plus the midpoint rule's own error. Returns both matrices.
std::vector<std::vector<std::vector<double>>> expectClosedForm(const TestScene& s, double exact) {
  const double mid = midpointNodeFF(s, 0, 1);
  std::vector<std::vector<std::vector<double>>> out;
  for (FormFactorMethod m : {FormFactorMethod::Hemicube, FormFactorMethod::OSMesa}) {
    SCOPED_TRACE(toString(m));
    out.push_back(nodeFormFactors(s, hemicube(256, m)));
    EXPECT_NEAR(out.back()[0][1], mid, kPixelTol);
    EXPECT_NEAR(out.back()[0][1], exact, std::abs(mid - exact) + kPixelTol);
  }
  return out;
}

// A closed room with a table standing on its floor: an outward-facing box (the room's winding
// reversed) without its bottom face (the first quad), which would lie on the floor facing into
// it and see nothing. The floor patches under it see only its inside.
GltfBuilder roomWithTable() {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, -1));
  MeshSpec box = roomBox("table", {0.6f, 0.4f, 0}, {1.3f, 0.9f, 0.4f}, -1);
  for (size_t k = 0; k < box.indices.size(); k += 3)
    std::swap(box.indices[k + 1], box.indices[k + 2]);
  box.indices.erase(box.indices.begin(), box.indices.begin() + 6);
  box.name = "table";
  b.addMesh(box);
  return b;
}
// A floor patch of roomWithTable() under the table.
bool underTable(const TestScene& s, PatchId i) {
  const glm::dvec3 c = s.patches.centroid[i];
  return s.patches.node[i] == 0 && c.z == 0 && c.x > 0.6 && c.x < 1.3 && c.y > 0.4 && c.y < 0.9;
}

// A 1 mm patch under a 1 x 0.7 rectangle at height 1, placed so no edge is on a pixel line, and
// its form factor by superposition of four Howell B-3 corner rectangles.
TestScene elementUnderRectangle() {
  GltfBuilder b;
  b.addMesh(quadXY("dA", {-0.0005f, -0.0005f}, {0.0005f, 0.0005f}, 0, false, -1));
  b.addMesh(quadXY("rect", {-0.23f, -0.31f}, {0.77f, 0.39f}, 1, true, -1));
  return makeScene(b, 1.0);
}
double elementUnderRectangleExact() {
  return ffPointToCornerRectangle(0.23, 0.31, 1) + ffPointToCornerRectangle(0.77, 0.31, 1) +
         ffPointToCornerRectangle(0.23, 0.39, 1) + ffPointToCornerRectangle(0.77, 0.39, 1);
}

}  // namespace

TEST(DeltaFormFactors, NormalisedToOneAndRawSumConvergesAsResSquared) {
  double prevErr = 0;
  for (int res : {8, 16, 32, 64, 128, 256, 512, 1024}) {
    SCOPED_TRACE(res);
    DeltaFormFactors d = makeDeltaFormFactors(res);
    double sum = 0;
    for (double v : d.top) sum += v;
    double side = 0;
    for (double v : d.side) side += v;
    sum += 4 * side;
    // 1e-12: the sum of up to 1.5e6 normalised doubles carries ~1e-16 * sqrt(n) rounding.
    EXPECT_NEAR(sum, 1.0, 1e-12);
    const double err = std::abs(d.rawSum - 1.0);
    // The midpoint rule's error is O(h^2): each doubling of res divides it by about 4.
    if (prevErr > 0) {
      EXPECT_GT(prevErr / err, 3.5);
      EXPECT_LT(prevErr / err, 4.5);
    }
    prevErr = err;
  }
  EXPECT_THROW(makeDeltaFormFactors(33), BakerError);
}

TEST(ContourIntegral, MatchesTheCornerRectangleClosedForm) {
  // Lambert's formula is exact: agreement to rounding (1e-12 relative) with Howell B-3.
  for (double a : {0.3, 1.0, 2.5})
    for (double c : {0.2, 1.0, 3.0}) {
      const glm::dvec3 poly[4] = {{0, 0, c}, {a, 0, c}, {a, 1.7, c}, {0, 1.7, c}};
      const double f = pointToPolygonFormFactor({0, 0, 0}, {0, 0, 1}, poly, 4);
      EXPECT_NEAR(f, ffPointToCornerRectangle(a, 1.7, c), 1e-12 * f);
    }
  // A polygon half below the tangent plane counts only its upper half.
  const glm::dvec3 upright[4] = {{1, -1, -1}, {1, 1, -1}, {1, 1, 1}, {1, -1, 1}};
  const glm::dvec3 upper[4] = {{1, -1, 0}, {1, 1, 0}, {1, 1, 1}, {1, -1, 1}};
  EXPECT_NEAR(pointToPolygonFormFactor({0, 0, 0}, {0, 0, 1}, upright, 4),
              pointToPolygonFormFactor({0, 0, 0}, {0, 0, 1}, upper, 4), 1e-14);
}

TEST(ContourIntegral, OutlineOfTrianglesMatchesTheCornerRectangleClosedForm) {
  // A rectangle as two halves of two triangles each, one winding: the inner edges (the halves'
  // shared side, each half's diagonal) cancel in pairs, the bottom and top sides stay in two
  // pieces each, and the outline's sum is Howell B-3 to rounding, as Lambert's formula is exact.
  for (double a : {0.3, 1.0, 2.5})
    for (double c : {0.2, 1.0, 3.0}) {
      const double b = 1.7;
      const glm::dvec3 p00{0, 0, c}, pm0{a / 2, 0, c}, pa0{a, 0, c}, pab{a, b, c}, p0b{0, b, c},
          pmb{a / 2, b, c};
      const std::vector<glm::dvec3> triangles = {p00, pm0, pmb, p00, pmb, p0b,
                                                 pm0, pa0, pab, pm0, pab, pmb};
      const std::vector<glm::dvec3> edges = outlineEdges(triangles);
      EXPECT_EQ(edges.size(), 2u * 6u);  // the rectangle's 4 sides, two of them in two pieces
      const double f =
          std::abs(edgeFormFactorSum({0, 0, 0}, {0, 0, 1}, edges.data(), edges.size() / 2));
      EXPECT_NEAR(f, ffPointToCornerRectangle(a, b, c), 1e-12 * f);
    }
  // A T-junction: the long edge stays whole on one side and in two pieces on the other, and
  // the three do not cancel; the sum is still the two rectangles' total.
  const double c = 0.8;
  const std::vector<glm::dvec3> tee = {{0, 0, c}, {2, 0, c}, {2, 1, c}, {0, 0, c}, {2, 1, c},
                                       {0, 1, c}, {0, 1, c}, {1, 1, c}, {1, 2, c}, {0, 1, c},
                                       {1, 2, c}, {0, 2, c}, {1, 1, c}, {2, 1, c}, {2, 2, c},
                                       {1, 1, c}, {2, 2, c}, {1, 2, c}};
  const std::vector<glm::dvec3> edges = outlineEdges(tee);
  const double f =
      std::abs(edgeFormFactorSum({0, 0, 0}, {0, 0, 1}, edges.data(), edges.size() / 2));
  EXPECT_NEAR(f, ffPointToCornerRectangle(2, 2, c), 1e-12 * f);
}

TEST(Hemicube, DifferentialElementToARectangle) {
  // A 1 mm patch under a 1 x 0.7 rectangle at height 1, offset so no edge is on a pixel line,
  // against the B-3 closed form by superposition. One hemicube: the per-hemicube pixel bound
  // 4/(pi R) applies. (The error of one fixed configuration is not monotone in R: it depends on
  // where each edge falls inside its pixel column; the averaged sequence is tested below.)
  const TestScene s = elementUnderRectangle();
  ASSERT_EQ(s.patches.size(), 2u);
  const double exact = elementUnderRectangleExact();
  for (int res : {32, 128, 512}) {
    SCOPED_TRACE(res);
    const double f = nodeFormFactors(s, hemicube(res))[0][1];
    EXPECT_LT(std::abs(f - exact), 4.0 / (M_PI * res));
  }
}

TEST(Hemicube, ParallelSquaresMatchClosedForm) {
  for (float d : {0.5f, 1.0f, 2.0f}) {
    SCOPED_TRACE(d);
    for (const auto& F :
         expectClosedForm(makeScene(parallelSquares(d), 0.125), ffParallelRectangles(1, 1, d)))
      EXPECT_NEAR(F[1][0], F[0][1], kPixelTol);  // equal areas: reciprocity is symmetry
  }
  EXPECT_NEAR(ffParallelRectangles(1, 1, 1), 0.19982, 5e-6);  // the shared reference values
  EXPECT_NEAR(ffParallelRectangles(1, 1, 0.5), 0.41525, 5e-6);
  EXPECT_NEAR(ffParallelRectangles(1, 1, 2), 0.06859, 5e-6);
}

TEST(Hemicube, PerpendicularSquaresMatchClosedForm) {
  EXPECT_NEAR(ffPerpendicularRectangles(1, 1, 1), 0.20004, 5e-6);
  expectClosedForm(makeScene(perpendicularSquares(), 0.125), ffPerpendicularRectangles(1, 1, 1));
}

TEST(Hemicube, CoaxialDisksMatchClosedForm) {
  // Disks as 128-gons whose area equals the disk's (the shape difference then changes F by
  // less than 1e-4, below kPixelTol): r1 = 1, r2 = 0.6 at h = 0.8.
  auto disk = [](const std::string& name, double r, float z, bool down) {
    const int n = 128;
    const double rp = r * std::sqrt(M_PI / (0.5 * n * std::sin(2 * M_PI / n)));
    std::vector<glm::vec3> ring;
    for (int k = 0; k < n; ++k) {
      const double a = (down ? -1 : 1) * 2 * M_PI * k / n;
      ring.push_back({float(rp * std::cos(a)), float(rp * std::sin(a)), z});
    }
    return fanMesh(name, ring);
  };
  GltfBuilder b;
  b.addMesh(disk("low", 1.0, 0.0f, false));
  b.addMesh(disk("high", 0.6, 0.8f, true));
  TestScene s = makeScene(b, 0.1);
  const double mid = midpointNodeFF(s, 0, 1);
  auto F = nodeFormFactors(s, hemicube(256));
  const double exact = ffCoaxialDisks(1.0, 0.6, 0.8);
  EXPECT_NEAR(F[0][1], mid, kPixelTol);
  EXPECT_NEAR(F[0][1], exact, std::abs(mid - exact) + kPixelTol + 1e-4);
  // Reciprocity with unequal areas: A1 F12 = A2 F21.
  EXPECT_NEAR(1.0 * F[0][1], 0.36 * F[1][0], 2 * kPixelTol);
}

TEST(Hemicube, ClosedRoomRowsSumToOne) {
  // A furnished closed room: every hemicube pixel sees some front face, so each row sums to 1
  // up to the rounding of the normalised table (1e-9 leaves room for 1e6 additions).
  TestScene s = makeScene(roomWithTable(), 0.15);
  for (FormFactorMethod m : {FormFactorMethod::Hemicube, FormFactorMethod::OSMesa}) {
    SCOPED_TRACE(toString(m));
    auto engine = makeFormFactorEngine(s.patches, hemicube(64, m), s.level.size());
    FormFactorRow row;
    double worst = 0;
    int covered = 0;
    for (PatchId i = 0; i < s.patches.size(); ++i) {
      engine->row(i, 0, &row);
      double sum = 0;
      for (auto& [j, f] : row) sum += f;
      const double back = engine->lastBackfaceFraction(0);
      // A pixel that finds no patch is a crack between polygons (or a missing wall).
      worst = std::max(worst, std::abs(sum + back - 1.0));
      // Floor patches under the table see only its inside (back faces); all others see none.
      if (underTable(s, i)) {
        ++covered;
        EXPECT_NEAR(back, 1.0, 1e-9) << "patch " << i;
      } else {
        // The software rasteriser is exact here. OSMesa's vertices and view matrix are float
        // and llvmpipe snaps vertices to 1/256 pixel, so an edge seen almost edge-on may let
        // one pixel through to a back face: measured on one patch in 29 seeds' rotations of
        // every hemicube here (3.0e-4, a wall patch beside the table's corner). A top pixel of a
        // 64-pixel hemicube holds at most 1 / (pi 32^2) = 3.1e-4; allow two.
        const double allowed =
            m == FormFactorMethod::OSMesa ? 2.0 / (std::numbers::pi * 32 * 32) : 0.0;
        EXPECT_LE(back, allowed) << "patch " << i;
      }
    }
    EXPECT_GT(covered, 0);
    EXPECT_LT(worst, 1e-9);
  }
}

TEST(Hemicube, ReciprocityInAFurnishedRoom) {
  // A_I F_IJ and A_J F_JI are one exchange integral sampled from either side. Each side's
  // centre sampling is a midpoint rule with O(h^2) error, so the relative gap must shrink about
  // 4x when h halves (asserted: at least 2x), and be small at the finer size (asserted: 3%, the
  // largest gap measured at h = 0.1 being 2.1%).
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, -1));
  b.addMesh(quadXY("shelf", {0.3f, 0.3f}, {1.1f, 0.8f}, 0.6f, true, -1));
  auto worstGap = [&](double h) {
    TestScene s = makeScene(b, h);
    FormFactorMatrix m = computeFormFactorMatrix(s.patches, hemicube(256), s.level.size());
    const size_t S = s.surfaces.surfaces.size();
    std::vector<std::vector<double>> AF(S, std::vector<double>(S, 0.0));
    for (PatchId i = 0; i < s.patches.size(); ++i)
      for (uint64_t k = m.offsets[i]; k < m.offsets[i + 1]; ++k)
        AF[s.patches.surface[i]][s.patches.surface[m.columns[k]]] +=
            s.patches.area[i] * m.values[k];
    double worst = 0;
    for (size_t I = 0; I < S; ++I)
      for (size_t J = I + 1; J < S; ++J)
        if (AF[I][J] + AF[J][I] > 1e-2)
          worst = std::max(worst, std::abs(AF[I][J] - AF[J][I]) / std::max(AF[I][J], AF[J][I]));
    return worst;
  };
  const double coarse = worstGap(0.2), fine = worstGap(0.1);
  EXPECT_LT(fine, coarse / 2);
  EXPECT_LT(fine, 0.03);
}

TEST(Hemicube, ErrorFallsWithResolutionAndSubsampling) {
  // Resolution, with random rotation (so no edge stays on a pixel line): error of one small
  // patch to a rectangle, R = 16 ... 512.
  const TestScene s = elementUnderRectangle();
  const double exact = elementUnderRectangleExact();
  // RMS error over 16 random rotations at each R: aliasing averages out, leaving the O(1/R)
  // trend (each step of 4x in R must cut the RMS error by at least 2x).
  std::vector<double> errs;
  for (int res : {16, 64, 256, 1024}) {
    double sq = 0;
    for (uint64_t seed = 1; seed <= 16; ++seed) {
      FormFactorSettings fs = hemicube(res);
      fs.rotate = true;
      fs.seed = seed;
      const double e = nodeFormFactors(s, fs)[0][1] - exact;
      sq += e * e;
    }
    errs.push_back(std::sqrt(sq / 16));
  }
  for (size_t k = 1; k < errs.size(); ++k) EXPECT_LT(errs[k], errs[k - 1] / 2) << "step " << k;

  // Sub-sampling: plates 0.2 apart, one patch each, where a centre hemicube sees nearly the
  // whole hemisphere filled; more hemicubes per patch approach the closed form.
  TestScene close = makeScene(parallelSquares(0.2f), 1.0);
  const double exactClose = ffParallelRectangles(1, 1, 0.2);
  double prev = 1, first = 0;
  // Sub-grid midpoint rule: error O(1/k^2) for k x k hemicubes, so each step must fall.
  for (int samples : {1, 4, 16, 64}) {
    SCOPED_TRACE(samples);
    FormFactorSettings fs = hemicube(128);
    fs.samples = samples;
    const double err = std::abs(nodeFormFactors(close, fs)[0][1] - exactClose);
    if (samples == 1) first = err;
    EXPECT_LT(err, prev);
    prev = err;
  }
  // O(1/k^2) would give 1/64 of the one-hemicube error at k = 8; the plates are closer (0.2)
  // than the sub-cells are wide (0.125 is not << 0.2), so only a tenth is asserted.
  EXPECT_LT(prev, first / 10);
}

TEST(Hemicube, MethodsAgreeInAnOccludedScene) {
  // Two parallel squares with a smaller plate between them, off-centre: no closed form.
  GltfBuilder b = parallelSquares(1.0f);
  b.addMesh(quadXY("blocker", {0.2f, 0.1f}, {0.7f, 0.6f}, 0.5f, false, -1));
  TestScene s = makeScene(b, 0.1);
  auto soft = nodeFormFactors(s, hemicube(256));
  auto gl = nodeFormFactors(s, hemicube(256, FormFactorMethod::OSMesa));
  FormFactorSettings rc;
  rc.method = FormFactorMethod::Raycast;
  rc.samples = 16;
  auto ray = nodeFormFactors(s, rc);
  // The blocker takes a real share: well below the unoccluded 0.19982.
  EXPECT_LT(soft[0][1], 0.17);
  for (size_t I = 0; I < 3; ++I)
    for (size_t J = 0; J < 3; ++J) {
      SCOPED_TRACE(std::to_string(I) + "->" + std::to_string(J));
      // Same algorithm, two rasterisers: they differ only at pixels whose centres lie within
      // float rounding of an edge (OSMesa draws in float).
      EXPECT_NEAR(gl[I][J], soft[I][J], 1e-4);
      // The ray-cast estimate has 16 x 16 samples per patch pair: visibility of partly hidden
      // pairs is resolved to 1/16, and the centre sampling differs (16 points vs 1).
      EXPECT_NEAR(ray[I][J], soft[I][J], 4e-3);
    }
}

TEST(Hemicube, ResultsDoNotDependOnThreadsOrPlacement) {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, -1));
  b.addMesh(quadXY("shelf", {0.3f, 0.3f}, {1.1f, 0.8f}, 0.6f, true, -1));
  TestScene s = makeScene(b, 0.2);
  FormFactorSettings one = hemicube(64), two = hemicube(64);
  one.rotate = two.rotate = true;
  FormFactorMatrix a = computeFormFactorMatrix(s.patches, one, s.level.size(), 1);
  FormFactorMatrix c = computeFormFactorMatrix(s.patches, two, s.level.size(), 2);
  EXPECT_EQ(a.columns, c.columns);
  EXPECT_EQ(a.values, c.values);  // bitwise: rows are computed independently per patch
}

TEST(Hemicube, OcclusionCullingChangesNoPixel) {
  // The software hemicube skips spheres and polygons hidden behind what it has drawn (raster.cpp).
  // The cull is meant to be conservative: every row must be bit-identical to the same walk with
  // the cull off, in a closed room with 16 boxes on the floor (~1k patches), where much is
  // hidden, with rotated hemicubes so the frames are not axis-aligned. It must also really cull.
  TestScene s = makeScene(furnishedRoom(4), 0.6);
  FormFactorSettings on = hemicube(64), off = hemicube(64);
  on.rotate = off.rotate = true;
  off.occlusionCull = false;
  auto culled = makeFormFactorEngine(s.patches, on, s.level.size(), 1);
  auto plain = makeFormFactorEngine(s.patches, off, s.level.size(), 1);
  FormFactorRow a, b;
  uint64_t culls = 0;
  for (PatchId i = 0; i < s.patches.size(); ++i) {
    culled->row(i, 0, &a);
    plain->row(i, 0, &b);
    culls += culled->lastOcclusionCulls(0);
    EXPECT_EQ(plain->lastOcclusionCulls(0), 0u);
    ASSERT_EQ(a.size(), b.size()) << "row " << i;
    for (size_t k = 0; k < a.size(); ++k) {
      ASSERT_EQ(a[k].first, b[k].first) << "row " << i;
      ASSERT_EQ(a[k].second, b[k].second) << "row " << i << " patch " << a[k].first;
    }
    EXPECT_EQ(culled->lastBackfaceFraction(0), plain->lastBackfaceFraction(0));
  }
  EXPECT_GT(culls, 10 * s.patches.size()) << "the cull hardly ever fired";
}

namespace {

// Rows sampled by rays (FormFactorSettings::sampledRowShare): every row asked for at share
// 0.999 of a threshold of 1, so it gets `rays` rays (m x m strata, one eye per patch).
FormFactorSettings sampledRows(uint32_t rays) {
  FormFactorSettings fs = hemicube(64);
  fs.sampledRowShare = 1.0;
  fs.sampledRowRays = rays;
  return fs;
}

}  // namespace

TEST(SampledRows, ParallelSquaresMatchTheMidpointValueWithinTheirStandardError) {
  // Each row estimates F(centroid -> top square) by the share of 128^2 cosine-distributed rays
  // that hit it. A hit is a Bernoulli trial with p = F, so one row's standard error is at most
  // sqrt(F (1 - F) / N) (stratification only lowers it) and the node value's, an area-weighted
  // mean of 64 independent rows, that over 8. Asserted within 4 of those (a fixed seed: the
  // test is deterministic; 4 sigma leaves it room under any seed but one in 16,000). The
  // midpoint value is exact (Lambert's integral at the same centroids); against Howell's
  // closed form the midpoint rule's own error is added.
  for (float d : {0.5f, 1.0f, 2.0f}) {
    SCOPED_TRACE(d);
    const TestScene s = makeScene(parallelSquares(d), 0.125);
    const uint32_t rays = 128 * 128;
    auto engine = makeFormFactorEngine(s.patches, sampledRows(rays), s.level.size(), 1);
    const double mid = midpointNodeFF(s, 0, 1);
    FormFactorRow row;
    double num = 0.0, den = 0.0, worstRow = 0.0;
    int rows = 0;
    for (PatchId i = 0; i < s.patches.size(); ++i) {
      if (s.patches.node[i] != 0) continue;
      EXPECT_EQ(engine->rowForShare(i, 0, 0.999, &row), rays);
      double f = 0.0;
      for (const auto& [j, fij] : row) f += s.patches.node[j] == 1 ? fij : 0.0;
      // Per row against its own exact value at its centroid.
      double exactRow = 0.0;
      for (PatchId j = 0; j < s.patches.size(); ++j)
        if (s.patches.node[j] == 1)
          for (uint32_t q = s.patches.pieceOffsets[j]; q < s.patches.pieceOffsets[j + 1]; ++q)
            exactRow += pointToPolygonFormFactor(
                s.patches.centroid[i], s.patches.normal[i],
                &s.patches.vertices[s.patches.vertexOffsets[q]],
                s.patches.vertexOffsets[q + 1] - s.patches.vertexOffsets[q]);
      const double se = std::sqrt(exactRow * (1.0 - exactRow) / rays);
      worstRow = std::max(worstRow, std::abs(f - exactRow) / se);
      num += s.patches.area[i] * f;
      den += s.patches.area[i];
      ++rows;
    }
    ASSERT_EQ(rows, 64);
    EXPECT_LT(worstRow, 4.0);
    const double seNode = std::sqrt(mid * (1.0 - mid) / rays) / std::sqrt(double(rows));
    EXPECT_NEAR(num / den, mid, 4.0 * seNode);
    const double exact = ffParallelRectangles(1, 1, d);
    EXPECT_NEAR(num / den, exact, std::abs(mid - exact) + 4.0 * seNode);
  }
}

TEST(SampledRows, ClosedRoomRowsSumToOneAndSeeBackFacesAsTheHemicubeDoes) {
  // The furnished closed room of ClosedRoomRowsSumToOne: every ray meets some face, so a row and
  // its back share sum to 1 to rounding (1e-12: 4096 additions of ~2e-4). Floor patches under
  // the table see only its inside (back faces: back share 1); every other patch sees no back
  // face at all (single-sided walls seen from inside), which also checks that a doubleSided-free
  // room never loses a ray to the back-face tie rule.
  TestScene s = makeScene(roomWithTable(), 0.15);
  auto engine = makeFormFactorEngine(s.patches, sampledRows(4096), s.level.size(), 1);
  FormFactorRow row;
  double worst = 0;
  int covered = 0;
  for (PatchId i = 0; i < s.patches.size(); ++i) {
    EXPECT_GT(engine->rowForShare(i, 0, 0.5, &row), 0u);
    double sum = 0;
    for (auto& [j, f] : row) {
      EXPECT_NE(s.patches.surface[j], s.patches.surface[i]) << "a row saw its own plane";
      sum += f;
    }
    const double back = engine->lastBackfaceFraction(0);
    worst = std::max(worst, std::abs(sum + back - 1.0));
    if (underTable(s, i)) {
      ++covered;
      EXPECT_NEAR(back, 1.0, 1e-12) << "patch " << i;
    } else {
      EXPECT_EQ(back, 0.0) << "patch " << i;
    }
  }
  EXPECT_GT(covered, 0);
  EXPECT_LT(worst, 1e-12);
}

TEST(SampledRows, DoubleSidedPanelsShowTheFaceTowardTheRay) {
  // A doubleSided panel is two coincident triangles facing opposite ways; a ray must take the one
  // facing it (never the reversed copy's back), as the hemicube's depth bias does. A floor under
  // a doubleSided panel in an open scene: no ray may end on a back face, and the panel's
  // downward-facing patches get the rows' share, matching the hemicube to 4 standard errors.
  GltfBuilder b;
  const int two = b.addMaterial({"two", {0.5, 0.5, 0.5}, {0, 0, 0}, 0.0, true});
  b.addMesh(quadXY("floor", {0, 0}, {1, 1}, 0, false, -1));
  b.addMesh(quadXY("panel", {0, 0}, {1, 1}, 1, true, two));
  TestScene s = makeScene(b, 0.25);
  auto rays = makeFormFactorEngine(s.patches, sampledRows(16384), s.level.size(), 1);
  auto cube = makeFormFactorEngine(s.patches, hemicube(256), s.level.size(), 1);
  FormFactorRow a, c;
  for (PatchId i = 0; i < s.patches.size(); ++i) {
    if (s.patches.node[i] != 0) continue;
    rays->rowForShare(i, 0, 0.999, &a);
    EXPECT_EQ(rays->lastBackfaceFraction(0), 0.0) << "patch " << i;
    cube->row(i, 0, &c);
    double fa = 0, fc = 0;
    for (auto& [j, f] : a) fa += f;
    for (auto& [j, f] : c) fc += f;
    EXPECT_NEAR(fa, fc, 4.0 * std::sqrt(fc * (1 - fc) / 16384) + kPixelTol) << "patch " << i;
  }
}
