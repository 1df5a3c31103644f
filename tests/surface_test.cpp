// Surface grouping tests: counts that follow from the construction of each scene, and plane
// and frame invariants. Tolerances: exact inputs (small integers in float) make areas exact to
// double rounding, so area checks use 1e-12 relative.
#include "surface/surface.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "gltf_builder.h"

using namespace baker;
using namespace baker::test;

namespace {

Surfaces surfacesOf(const GltfBuilder& b, Level* levelOut = nullptr) {
  const std::string path = tempDir() + "/s.gltf";
  b.write(path);
  Level L = loadLevel(path);
  Surfaces s = buildSurfaces(L);
  if (levelOut) *levelOut = std::move(L);
  return s;
}

}  // namespace

TEST(Surfaces, ClosedBoxGivesSixSurfaces) {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 2, 3}, -1));
  Level L;
  Surfaces s = surfacesOf(b, &L);
  ASSERT_EQ(s.surfaces.size(), 6u);
  double total = 0;
  for (const Surface& f : s.surfaces) {
    total += f.area;
    EXPECT_EQ(f.triangleCount, 2u);
    // Orthonormal, right-handed frame.
    EXPECT_NEAR(glm::length(f.axisU), 1.0, 1e-12);
    EXPECT_NEAR(glm::dot(f.axisU, f.normal), 0.0, 1e-12);
    EXPECT_NEAR(glm::dot(glm::cross(f.axisU, f.axisV), f.normal), 1.0, 1e-12);
    // A room's surfaces face inward.
    EXPECT_GT(glm::dot(f.normal, glm::dvec3(0.5, 1.0, 1.5) - f.origin), 0.0);
    // axisU follows a box edge: the 2D bounds are the face's exact size.
    const glm::dvec2 ext = f.boundsMax - f.boundsMin;
    EXPECT_NEAR(ext.x * ext.y, f.area, 1e-12 * f.area);
  }
  EXPECT_NEAR(total, 2 * (1 * 2 + 2 * 3 + 1 * 3), 1e-12 * total);
  EXPECT_EQ(s.stats.boundaryEdges, 0u);  // closed
}

TEST(Surfaces, TJunctionFloorIsOneSurface) {
  // One big triangle pair on the left half, the right half cut into 4 x 4 small quads: the
  // shared line x = 1 has one long edge on the left and four short ones on the right.
  GltfBuilder b;
  MeshSpec m;
  m.name = "floor";
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.indices = {0, 1, 2, 0, 2, 3};
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) {
      uint32_t base = uint32_t(m.positions.size());
      float x0 = 1 + i * 0.25f, y0 = j * 0.25f;
      m.positions.insert(
          m.positions.end(),
          {{x0, y0, 0}, {x0 + 0.25f, y0, 0}, {x0 + 0.25f, y0 + 0.25f, 0}, {x0, y0 + 0.25f, 0}});
      m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
    }
  b.addMesh(m);
  Surfaces s = surfacesOf(b);
  ASSERT_EQ(s.surfaces.size(), 1u);
  EXPECT_NEAR(s.surfaces[0].area, 2.0, 1e-12);
  EXPECT_EQ(s.surfaces[0].triangleCount, 34u);
}

TEST(Surfaces, CoplanarButSeparateQuadsAreTwo) {
  GltfBuilder b;
  MeshSpec m = quadXY("tiles", {0, 0}, {1, 1}, 0, false, -1);
  MeshSpec q2 = quadXY("x", {1.5f, 0}, {2.5f, 1}, 0, false, -1);
  for (auto& p : q2.positions) m.positions.push_back(p);
  for (auto i : q2.indices) m.indices.push_back(i + 4);
  b.addMesh(m);
  EXPECT_EQ(surfacesOf(b).surfaces.size(), 2u);
}

TEST(Surfaces, DifferentMaterialsSplit) {
  GltfBuilder b;
  int red = b.addMaterial({"red", {0.8, 0.1, 0.1}});
  int blue = b.addMaterial({"blue", {0.1, 0.1, 0.8}});
  // Two adjacent coplanar quads in one node: same plane, shared edge, different materials.
  nlohmann::json j;
  MeshSpec a = quadXY("left", {0, 0}, {1, 1}, 0, false, red);
  MeshSpec c = quadXY("right", {1, 0}, {2, 1}, 0, false, blue);
  b.addMesh(a);
  b.addMesh(c);
  Level L;
  Surfaces s = surfacesOf(b, &L);
  ASSERT_EQ(s.surfaces.size(), 2u);
  EXPECT_NE(s.surfaces[0].material, s.surfaces[1].material);
}

TEST(Surfaces, NeverSpanTwoNodes) {
  GltfBuilder b;
  b.addMesh(quadXY("a", {0, 0}, {1, 1}, 0, false, -1));
  b.addMesh(quadXY("b", {1, 0}, {2, 1}, 0, false, -1));  // same plane, shared edge
  Surfaces s = surfacesOf(b);
  ASSERT_EQ(s.surfaces.size(), 2u);
  EXPECT_NE(s.surfaces[0].node, s.surfaces[1].node);
}

TEST(Surfaces, FoldedQuadIsTwoAndTinyBendIsOne) {
  // Two triangles sharing an edge at 1 degree: two surfaces. At 2e-4 degree (the far corner
  // 3.5e-6 off the plane, under the plane tolerance 1e-5 L = 1.7e-5): one. The distance test is
  // the stricter of the two for any triangle longer than 1e-5 L / 0.1 degree = 0.6% of L.
  for (double deg : {1.0, 2e-4}) {
    SCOPED_TRACE(deg);
    GltfBuilder b;
    MeshSpec m;
    m.name = "fold";
    const float z = float(std::tan(deg * M_PI / 180.0));
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, z}};
    m.indices = {0, 1, 2, 0, 2, 3};
    b.addMesh(m);
    EXPECT_EQ(surfacesOf(b).surfaces.size(), deg > 0.5 ? 2u : 1u);
  }
}

TEST(Surfaces, DoubleSidedMakesBothSides) {
  GltfBuilder b;
  int m = b.addMaterial({"leaf", {0.5, 0.5, 0.5}, {0, 0, 0}, 1.0, true});
  b.addMesh(quadXY("leaf", {0, 0}, {1, 1}, 0, false, m));
  Surfaces s = surfacesOf(b);
  ASSERT_EQ(s.surfaces.size(), 2u);
  EXPECT_NEAR(glm::dot(s.surfaces[0].normal, s.surfaces[1].normal), -1.0, 1e-12);
}

TEST(Surfaces, FarFromOriginAndRotatedGivesTheSameSurfaces) {
  // The same room at the origin, and rotated about a non-axis direction and moved 1e5 away.
  auto areas = [](const Surfaces& s) {
    std::vector<double> a;
    for (auto& f : s.surfaces) a.push_back(f.area);
    std::sort(a.begin(), a.end());
    return a;
  };
  GltfBuilder b0, b1;
  b0.addMesh(roomBox("room", {0, 0, 0}, {1, 2, 3}, -1));
  MeshSpec m = roomBox("room", {0, 0, 0}, {1, 2, 3}, -1);
  const glm::dvec4 q = glm::normalize(glm::dvec4(0.3, -0.5, 0.2, 0.79));
  m.rotation = {q.x, q.y, q.z, q.w};
  m.translation = {1e5, 1e5, -1e5};
  b1.addMesh(m);
  Surfaces s0 = surfacesOf(b0), s1 = surfacesOf(b1);
  ASSERT_EQ(s0.surfaces.size(), s1.surfaces.size());
  auto a0 = areas(s0), a1 = areas(s1);
  // 1e-9 relative: positions at 1e5 carry double rounding of 1e5 * 1e-16 = 1e-11 absolute.
  for (size_t i = 0; i < a0.size(); ++i) EXPECT_NEAR(a0[i], a1[i], 1e-9 * a0[i]);
  for (size_t i = 0; i < s0.surfaces.size(); ++i) {
    const glm::dvec2 e0 = s0.surfaces[i].boundsMax - s0.surfaces[i].boundsMin;
    const glm::dvec2 e1 = s1.surfaces[i].boundsMax - s1.surfaces[i].boundsMin;
    EXPECT_NEAR(e0.x, e1.x, 1e-9);
    EXPECT_NEAR(e0.y, e1.y, 1e-9);
  }
}
