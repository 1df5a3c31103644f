// Patch tests: grid counts that follow from the construction, exact area conservation (the
// clipping partitions each triangle), patches inside their surfaces, invariance under motion.
#include "patch/patch.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "common/error.h"
#include "ff_util.h"

using namespace baker;
using namespace baker::test;

namespace {

using Built = TestScene;

Built build(const GltfBuilder& b, double patchSize, double maxRho = 0.99) {
  return makeScene(b, patchSize, maxRho);
}

bool insideTriangle2(glm::dvec2 p, glm::dvec2 a, glm::dvec2 b, glm::dvec2 c, double tol) {
  auto edge = [](glm::dvec2 u, glm::dvec2 v, glm::dvec2 q) {
    glm::dvec2 e = v - u;
    return (e.x * (q.y - u.y) - e.y * (q.x - u.x)) / glm::length(e);
  };
  return edge(a, b, p) >= -tol && edge(b, c, p) >= -tol && edge(c, a, p) >= -tol;
}

}  // namespace

TEST(Patches, UnitFaceAtQuarterGivesFourByFour) {
  GltfBuilder b;
  b.addMesh(quadXY("face", {0, 0}, {1, 1}, 0, false, -1));
  Built r = build(b, 0.25);
  ASSERT_EQ(r.patches.size(), 16u);
  for (size_t p = 0; p < 16; ++p) EXPECT_NEAR(r.patches.area[p], 0.0625, 1e-15);
}

// A room plus a triangle at an odd angle; at patch size 0.17 grid lines cut triangles
// everywhere.
namespace {
GltfBuilder roomAndOddTriangle() {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1.3f, 2.1f, 0.7f}, -1));
  MeshSpec odd;
  odd.name = "odd";
  odd.positions = {{0.1f, 0.2f, 0.3f}, {0.9f, 0.4f, 0.35f}, {0.3f, 1.7f, 0.6f}};
  b.addMesh(odd);
  return b;
}
}  // namespace

TEST(Patches, AreasSumToSurfaceAreaAndLieInside) {
  const GltfBuilder b = roomAndOddTriangle();
  Built r = build(b, 0.17);
  const Patches& P = r.patches;
  for (SurfaceId s = 0; s < r.surfaces.surfaces.size(); ++s) {
    const Surface& f = r.surfaces.surfaces[s];
    double sum = 0;
    for (uint32_t p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p) {
      sum += P.area[p];
      EXPECT_EQ(P.surface[p], s);
      EXPECT_EQ(P.node[p], f.node);
      // Every piece vertex lies on the surface's plane and inside one of its triangles.
      const double tol = 1e-9 * r.level.size();
      for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q)
        for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
          const glm::dvec3 x = P.vertices[v];
          EXPECT_NEAR(glm::dot(f.normal, x), f.offset, tol);
          bool inside = false;
          const glm::dvec2 x2 = f.toPlane(x);
          for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount && !inside; ++t)
            inside = insideTriangle2(x2, f.toPlane(r.surfaces.corner(r.level, t, 0)),
                                     f.toPlane(r.surfaces.corner(r.level, t, 1)),
                                     f.toPlane(r.surfaces.corner(r.level, t, 2)), tol);
          EXPECT_TRUE(inside) << "patch " << p << " vertex " << v;
        }
    }
    // 1e-9 relative: the clipped pieces partition each triangle exactly up to rounding.
    EXPECT_NEAR(sum, f.area, 1e-9 * f.area) << "surface " << s;
  }
}

TEST(Patches, MergedPiecesAreConvexAndKeepTheArea) {
  // A 64-gon fan (long thin triangles from one corner) cut by a fine grid: many cells hold
  // several clipped pieces, which are merged where the union stays convex. Each patch's drawn
  // polygons must still add up to its area (1e-9 relative: rounding of the shoelace sums) and
  // each must be convex with no corner turning back (a spike, found by the coaxial-disks
  // form-factor test when merging allowed one).
  std::vector<glm::vec3> ring;
  for (int k = 0; k < 64; ++k)
    ring.push_back({std::cos(2 * float(M_PI) * k / 64), std::sin(2 * float(M_PI) * k / 64), 0});
  GltfBuilder b;
  b.addMesh(fanMesh("disk", ring));
  Built r = build(b, 0.1);
  const Patches& P = r.patches;
  EXPECT_GT(P.mergedPieces, 100u);
  for (PatchId p = 0; p < P.size(); ++p) {
    double area = 0.0;
    for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q) {
      const uint32_t v0 = P.vertexOffsets[q], n = P.vertexOffsets[q + 1] - v0;
      for (uint32_t k = 1; k + 1 < n; ++k)
        area += 0.5 * glm::length(glm::cross(P.vertices[v0 + k] - P.vertices[v0],
                                             P.vertices[v0 + k + 1] - P.vertices[v0]));
      for (uint32_t k = 0; k < n; ++k) {
        const glm::dvec3 a = P.vertices[v0 + (k + n - 1) % n], c = P.vertices[v0 + k],
                         d = P.vertices[v0 + (k + 1) % n];
        const double turn = glm::dot(glm::cross(c - a, d - c), P.normal[p]);
        EXPECT_GE(turn, -1e-12) << "reflex corner in patch " << p;
        if (std::abs(turn) <= 1e-12) {
          EXPECT_GT(glm::dot(c - a, d - c), 0.0) << "spike in patch " << p;
        }
      }
    }
    EXPECT_NEAR(area, P.area[p], 1e-9 * P.area[p]) << "patch " << p;
  }
}

TEST(Patches, SliversAreMerged) {
  // A triangle whose slanted edge crosses the 4 x 4 grid away from cell corners, leaving
  // corner slivers in the cells it barely enters.
  GltfBuilder b;
  MeshSpec m;
  m.name = "tri";
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0.1f, 1, 0}};
  b.addMesh(m);
  Built r = build(b, 0.25);
  // Cells along the hypotenuse hold half-cells (kept) and corner slivers (merged).
  EXPECT_GT(r.patches.mergedSlivers, 0u);
  const double cell = r.patches.patchSize * r.patches.patchSize;
  double sum = 0;
  for (double a : r.patches.area) sum += a;
  EXPECT_NEAR(sum, 0.5, 1e-12);
  // After merging no patch is under a tenth of a cell (cells here are 0.25 x 0.25 in a frame
  // along the longest edge, so compare against the true cell of that frame).
  const Surface& f = r.surfaces.surfaces[0];
  const glm::dvec2 ext = f.boundsMax - f.boundsMin;
  const double trueCell =
      (ext.x / std::ceil(ext.x / 0.25 - 1e-9)) * (ext.y / std::ceil(ext.y / 0.25 - 1e-9));
  (void)cell;
  for (double a : r.patches.area) EXPECT_GE(a, 0.1 * trueCell * (1 - 1e-12));
}

TEST(Patches, SameAnswersFarAwayAndRotated) {
  auto sorted = [](std::vector<double> a) {
    std::sort(a.begin(), a.end());
    return a;
  };
  GltfBuilder b0, b1;
  b0.addMesh(roomBox("room", {0, 0, 0}, {1, 2, 3}, -1));
  MeshSpec m = roomBox("room", {0, 0, 0}, {1, 2, 3}, -1);
  const glm::dvec4 q = glm::normalize(glm::dvec4(0.3, -0.5, 0.2, 0.79));
  m.rotation = {q.x, q.y, q.z, q.w};
  m.translation = {1e5, -1e5, 1e5};
  b1.addMesh(m);
  Built r0 = build(b0, 0.3), r1 = build(b1, 0.3);
  ASSERT_EQ(r0.patches.size(), r1.patches.size());
  auto a0 = sorted(r0.patches.area), a1 = sorted(r1.patches.area);
  for (size_t i = 0; i < a0.size(); ++i) EXPECT_NEAR(a0[i], a1[i], 1e-9 * a0[i]);
}

TEST(Patches, ReflectanceIsClampedWithAWarningNamingTheMaterial) {
  GltfBuilder b;
  int white = b.addMaterial({"pure_white", {1.0, 1.0, 1.0}});
  b.addMesh(quadXY("q", {0, 0}, {1, 1}, 0, false, white));
  Built r = build(b, 0.5, 0.99);
  for (auto& rho : r.patches.reflectance) EXPECT_EQ(rho, glm::dvec3(0.99));
  ASSERT_FALSE(r.patches.warnings.empty());
  EXPECT_NE(r.patches.warnings[0].find("pure_white"), std::string::npos);
}

namespace {

// A unit quad with a 2 x 1 texture, linear 0 | 1 with bilinear filtering and clamping: the
// reconstruction is 0 for u < 1/4, 2(u - 1/4) up to u = 3/4, then 1; reflectance 0.8 times it.
std::pair<Level, Surfaces> texturedQuad() {
  const std::string dir = tempDir();
  const unsigned char px[6] = {0, 0, 0, 255, 255, 255};
  auto out = OIIO::ImageOutput::create(dir + "/t.png");
  OIIO::ImageSpec spec(2, 1, 3, OIIO::TypeDesc::UINT8);
  EXPECT_TRUE(out->open(dir + "/t.png", spec));
  EXPECT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
  out->close();
  GltfBuilder b;
  MaterialSpec ms{"tex", {0.8, 0.8, 0.8}};
  ms.baseColorTexture = b.addImage("t.png");
  int m = b.addMaterial(ms);
  MeshSpec q = quadXY("q", {0, 0}, {1, 1}, 0, false, m);
  q.uv0 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  b.addMesh(q);
  nlohmann::json j = b.json();
  j["samplers"] = {{{"wrapS", 33071}, {"wrapT", 33071}}};
  j["textures"][0]["sampler"] = 0;
  writeFile(dir + "/t.gltf", j.dump());
  Level L = loadLevel(dir + "/t.gltf");
  Surfaces S = buildSurfaces(L);
  return {std::move(L), std::move(S)};
}

}  // namespace

TEST(Patches, TextureIsAveragedOverEachPatch) {
  // Over u in [0, 1/2] the texture's mean is 1/8; over [1/2, 1], 7/8. Tolerance 2e-3: the
  // midpoint rule on 16 x 16 sub-triangles misplaces the kink at u = 1/4 by at most one
  // sub-triangle (width 1/32 of the patch).
  const auto [L, S] = texturedQuad();
  PatchSettings ps;
  ps.patchSize = 0.5;
  Patches P = buildPatches(L, S, ps);
  ASSERT_EQ(P.size(), 4u);
  for (size_t p = 0; p < 4; ++p) {
    const double u = glm::dot(P.centroid[p], glm::dvec3(1, 0, 0));
    const double expected = 0.8 * (u < 0.5 ? 0.125 : 0.875);
    EXPECT_NEAR(P.reflectance[p].r, expected, 2e-3) << "patch at u = " << u;
  }
}

TEST(Patches, AbsurdPatchSizeIsRefusedBeforeAllocating) {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, -1));
  try {
    build(b, 1e-7);
    FAIL() << "no error";
  } catch (const ComputeError& e) {
    EXPECT_EQ(e.code(), ExitCode::CannotCompute);
    // The library names the setting; the CLI turns it into --patch-size (cli_test ExitCodes...).
    EXPECT_NE(std::string(e.what()).find(settingName("patch_size")), std::string::npos);
  }
}

TEST(Patches, RegressSliverFromAFarVertexStaysSmall) {
  // Found by the loader fuzzer: the Cornell box with one vertex moved to y = -91188. The short
  // block's side became a 91 km sliver, and the area-derived patch size made 4 million cells
  // for it (28 s and 1.9 million patches). The grid is now coarsened to the surface's area
  // budget, with a warning naming the node; every surface keeps its exact area.
  const std::string path =
      std::string(std::getenv("BAKER_SOURCE_DIR")) + "/tests/data/regress_sliver_91km_vertex.gltf";
  Level L = loadLevel(path);
  Surfaces S = buildSurfaces(L);
  Patches P = buildPatches(L, S, PatchSettings{});
  EXPECT_LT(P.size(), 10000u);
  bool warned = false;
  for (const std::string& w : P.warnings) warned |= w.find("short_block") != std::string::npos;
  EXPECT_TRUE(warned);
  for (SurfaceId s = 0; s < S.surfaces.size(); ++s) {
    double sum = 0;
    for (uint32_t p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p)
      sum += P.area[p];
    EXPECT_NEAR(sum, S.surfaces[s].area, 1e-9 * S.surfaces[s].area) << "surface " << s;
  }
}

TEST(Patches, SubsetKeepsEveryKeptPatchWhole) {
  // Every other patch of a room with a box: the subset holds exactly the kept patches, in
  // order, with their own areas, normals and vertices (bit-identical copies), each surface's range
  // counting its kept patches, and every grid cell pointing at the same patch as before or at
  // none when that patch was dropped.
  const TestScene s = makeScene(
      [] {
        GltfBuilder b;
        b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, -1));
        b.addMesh(roomBox("box", {0.5f, 0.5f, 0}, {1, 1, 0.4f}, -1));
        return b;
      }(),
      0.3);
  const Patches& P = s.patches;
  std::vector<uint8_t> keep(P.size());
  for (PatchId p = 0; p < P.size(); ++p) keep[p] = p % 2;
  std::vector<PatchId> oldOf;
  const Patches Q = subsetPatches(P, keep, &oldOf);
  ASSERT_EQ(Q.size(), P.size() / 2);
  ASSERT_EQ(oldOf.size(), Q.size());
  for (PatchId q = 0; q < Q.size(); ++q) {
    const PatchId p = oldOf[q];
    EXPECT_TRUE(keep[p]);
    EXPECT_EQ(Q.area[q], P.area[p]);
    EXPECT_EQ(Q.normal[q], P.normal[p]);
    EXPECT_EQ(Q.surface[q], P.surface[p]);
    ASSERT_EQ(Q.pieceOffsets[q + 1] - Q.pieceOffsets[q], P.pieceOffsets[p + 1] - P.pieceOffsets[p]);
    const std::vector<glm::dvec3> a(Q.vertices.begin() + Q.vertexOffsets[Q.pieceOffsets[q]],
                                    Q.vertices.begin() + Q.vertexOffsets[Q.pieceOffsets[q + 1]]);
    const std::vector<glm::dvec3> b(P.vertices.begin() + P.vertexOffsets[P.pieceOffsets[p]],
                                    P.vertices.begin() + P.vertexOffsets[P.pieceOffsets[p + 1]]);
    EXPECT_EQ(a, b);
  }
  for (size_t f = 0; f + 1 < P.surfacePatchOffsets.size(); ++f)
    for (PatchId q = Q.surfacePatchOffsets[f]; q < Q.surfacePatchOffsets[f + 1]; ++q)
      EXPECT_EQ(Q.surface[q], f);
  ASSERT_EQ(Q.cellPatch.size(), P.cellPatch.size());
  for (size_t c = 0; c < P.cellPatch.size(); ++c) {
    const PatchId p = P.cellPatch[c], q = Q.cellPatch[c];
    if (p == kInvalidPatch || !keep[p])
      EXPECT_EQ(q, kInvalidPatch);
    else
      EXPECT_EQ(oldOf[q], p);
  }
}

TEST(Patches, SplitCellsTileTheirCellAndLeaveTheOthersAsTheyWere) {
  // Error-driven refinement (refine.h) cuts chosen grid cells into 2 x 2 or 4 x 4 patches. Area
  // is conserved exactly (the sub-cells partition the cell's pieces: 1e-12, rounding of the
  // sums), a cell not split keeps its patch bit for bit, and the finer grid maps every cell of a
  // split one to a patch of that split.
  const GltfBuilder b = roomAndOddTriangle();
  const Built plain = build(b, 0.17);
  PatchSettings ps;
  ps.patchSize = 0.17;
  for (SurfaceId s = 0; s < plain.surfaces.surfaces.size(); ++s) {
    const glm::ivec2 g = plain.patches.gridSize[s];
    std::vector<uint8_t> split(size_t(g.x) * g.y, 1);
    for (size_t c = 0; c < split.size(); ++c) split[c] = c % 5 == 0 ? 4 : c % 3 == 0 ? 2 : 1;
    ps.cellSplit.push_back(split);
  }
  const Patches R = buildPatches(plain.level, plain.surfaces, ps);
  const Patches& P = plain.patches;
  EXPECT_GT(R.size(), 2 * P.size());
  for (SurfaceId s = 0; s < plain.surfaces.surfaces.size(); ++s) {
    const int K = R.gridFactor[s];
    const glm::ivec2 g = P.gridSize[s];
    ASSERT_EQ(R.gridSize[s], g * K) << "surface " << s;
    double sumP = 0.0, sumR = 0.0;
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p)
      sumP += P.area[p];
    for (PatchId p = R.surfacePatchOffsets[s]; p < R.surfacePatchOffsets[s + 1]; ++p)
      sumR += R.area[p];
    EXPECT_NEAR(sumR, sumP, 1e-12 * sumP) << "surface " << s;
    for (int j = 0; j < g.y; ++j)
      for (int i = 0; i < g.x; ++i) {
        const PatchId p = P.cellPatch[P.cellOffsets[s] + size_t(j) * g.x + i];
        const uint8_t sp = ps.cellSplit[s][size_t(j) * g.x + i];
        std::set<PatchId> in;
        for (int fj = j * K; fj < (j + 1) * K; ++fj)
          for (int fi = i * K; fi < (i + 1) * K; ++fi)
            in.insert(R.cellPatch[R.cellOffsets[s] + size_t(fj) * g.x * K + fi]);
        if (p == kInvalidPatch) {
          EXPECT_EQ(in, std::set<PatchId>{kInvalidPatch});
          continue;
        }
        in.erase(kInvalidPatch);  // a split cell the surface covers in part has empty sub-cells
        ASSERT_FALSE(in.empty());
        if (R.split[*in.begin()] == 1) {
          // Unsplit (asked to, or a cell that took in a sliver, or a sliver merged away): the
          // same patch, bit for bit.
          ASSERT_EQ(in.size(), 1u);
          const PatchId q = *in.begin();
          EXPECT_EQ(R.area[q], P.area[p]);
          EXPECT_EQ(R.centroid[q], P.centroid[p]);
          continue;
        }
        double area = 0.0;
        for (PatchId q : in) {
          EXPECT_EQ(R.split[q], sp);
          area += R.area[q];
        }
        EXPECT_NEAR(area, P.area[p], 1e-12 * P.area[p]);
        // A full interior cell becomes sp x sp patches of equal area.
        const glm::dvec2 ext =
            plain.surfaces.surfaces[s].boundsMax - plain.surfaces.surfaces[s].boundsMin;
        const double cellArea = (ext.x / g.x) * (ext.y / g.y);
        if (std::abs(P.area[p] - cellArea) < 1e-12 * cellArea && P.split[p] == 1 &&
            in.size() == size_t(sp) * sp) {
          for (PatchId q : in) EXPECT_NEAR(R.area[q], cellArea / (sp * sp), 1e-12 * cellArea);
        }
      }
  }
}

TEST(Patches, SplitCellsAverageTheTextureOverEachOfTheirPatches) {
  // The first cell of the grid cut 2 x 2: each of its patches, a quarter of the cell's width
  // along u, has the texture's mean over its own u range (the reconstruction integrated exactly
  // by the midpoint rule on 10^4 steps), the cells not split theirs. Tolerance 2e-3 as above.
  const auto [L, S] = texturedQuad();
  PatchSettings ps;
  ps.patchSize = 0.5;
  ps.cellSplit = {{2, 1, 1, 1}};
  const Patches P = buildPatches(L, S, ps);
  ASSERT_EQ(P.size(), 7u);
  for (size_t p = 0; p < P.size(); ++p) {
    const double u = glm::dot(P.centroid[p], glm::dvec3(1, 0, 0));
    const double v = glm::dot(P.centroid[p], glm::dvec3(0, 1, 0));
    const double half = P.split[p] == 2 ? 0.125 : 0.25;
    double mean = 0.0;
    for (int k = 0; k < 10000; ++k) {
      const double x = u - half + 2.0 * half * (k + 0.5) / 10000;
      mean += std::clamp(2.0 * (x - 0.25), 0.0, 1.0) / 10000;
    }
    const double expected = 0.8 * mean;
    EXPECT_NEAR(P.reflectance[p].r, expected, 2e-3) << "patch at u = " << u << ", v = " << v;
    EXPECT_NEAR(P.area[p], P.split[p] == 2 ? 1.0 / 16 : 0.25, 1e-15);
  }
}
