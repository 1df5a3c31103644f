// Solid BSP against brute force (every triangle) and Embree on random segments, save/load,
// closedness, clipping.
#include "bspray/bsp.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <random>

#include "bspray/occluder.h"
#include "bspray/portals.h"
#include "common/error.h"
#include "ff_util.h"
#include "light/light.h"
#include "plan/plan.h"
#include "solver/solver.h"

using namespace baker;
using namespace baker::test;

namespace {

// A closed room with closed boxes floating inside it (every mesh watertight).
GltfBuilder sealedRoom() {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {4, 3, 2.5f}, -1));
  const glm::vec3 boxes[3][2] = {{{0.5f, 0.5f, 0.3f}, {1.5f, 1.2f, 1.1f}},
                                 {{2.2f, 1.4f, 0.2f}, {3.1f, 2.6f, 0.9f}},
                                 {{1.7f, 0.3f, 1.4f}, {2.9f, 0.9f, 2.1f}}};
  for (int k = 0; k < 3; ++k) {
    MeshSpec box = roomBox("box" + std::to_string(k), boxes[k][0], boxes[k][1], -1);
    for (size_t t = 0; t < box.indices.size(); t += 3)
      std::swap(box.indices[t + 1], box.indices[t + 2]);
    b.addMesh(box);
  }
  return b;
}

// Moller & Trumbore 1997 segment-triangle test, the segment shrunk by `offset` at both ends and
// each triangle moved `grow` (level units) outward along its normal and its corners the same away
// from its centroid (grow > 0: a slightly larger solid), or inward and toward it (grow < 0).
bool bruteForce(const Level& L, const glm::dvec3& a, const glm::dvec3& b, double offset,
                double grow) {
  const glm::dvec3 d = b - a;
  const double len = glm::length(d);
  const double t0 = offset / len, t1 = 1 - offset / len;
  for (size_t t = 0; t < L.triangleCount(); ++t) {
    glm::dvec3 v[3] = {L.cornerPosition[3 * t], L.cornerPosition[3 * t + 1],
                       L.cornerPosition[3 * t + 2]};
    const glm::dvec3 c = (v[0] + v[1] + v[2]) / 3.0;
    const glm::dvec3 n = glm::normalize(glm::cross(v[1] - v[0], v[2] - v[0]));
    for (auto& x : v) x = c + (x - c) * (1.0 + grow / glm::length(x - c)) + grow * n;
    const glm::dvec3 e1 = v[1] - v[0], e2 = v[2] - v[0], p = glm::cross(d, e2);
    const double det = glm::dot(e1, p);
    if (std::abs(det) < 1e-300) continue;
    const glm::dvec3 s = a - v[0];
    const double u = glm::dot(s, p) / det;
    if (u < 0 || u > 1) continue;
    const glm::dvec3 q = glm::cross(s, e1);
    const double w = glm::dot(d, q) / det;
    if (w < 0 || u + w > 1) continue;
    const double tt = glm::dot(e2, q) / det;
    if (tt > t0 && tt < t1) return true;
  }
  return false;
}

// Empty space by ray parity: from an empty point inside a closed room a ray crosses the room
// once and every closed solid twice (an odd total); from inside a solid or outside the room,
// an even total. The direction is irrational so it never runs along an edge.
bool emptyByParity(const Level& L, const glm::dvec3& p) {
  const glm::dvec3 d = glm::normalize(glm::dvec3(0.5773, 0.6180, 0.7071));
  int crossings = 0;
  for (size_t t = 0; t < L.triangleCount(); ++t) {
    const glm::dvec3 v0 = L.cornerPosition[3 * t], e1 = L.cornerPosition[3 * t + 1] - v0,
                     e2 = L.cornerPosition[3 * t + 2] - v0;
    const glm::dvec3 q = glm::cross(d, e2);
    const double det = glm::dot(e1, q);
    if (std::abs(det) < 1e-300) continue;
    const glm::dvec3 s = p - v0;
    const double u = glm::dot(s, q) / det;
    if (u < 0 || u > 1) continue;
    const glm::dvec3 r = glm::cross(s, e1);
    const double w = glm::dot(d, r) / det;
    if (w < 0 || u + w > 1) continue;
    if (glm::dot(e2, r) / det > 0) ++crossings;
  }
  return crossings % 2 == 1;
}

// 100k segments between random points of empty space. Disagreements are allowed only for
// segments whose crossing of the solid is within the BSP's epsilon of its surface (the brute-
// force answer flips when every triangle is moved 2 epsilon out and grown, or in and shrunk);
// those are counted, and must be rare.
void checkAgainstBruteForce(const TestScene& s, int N) {
  ASSERT_TRUE(checkClosed(s.surfaces).closed);
  const SolidBsp bsp = buildSolidBsp(s.level, s.surfaces);
  EXPECT_GT(bsp.stats.nodes, 10u);
  const EmbreeOccluder embree(s.patches, s.level.size());
  std::mt19937_64 rng(42);
  const glm::dvec3 lo = s.level.boundsMin, hi = s.level.boundsMax;
  std::uniform_real_distribution<double> u01(0.001, 0.999);
  auto point = [&] {
    for (;;) {
      const glm::dvec3 p = lo + glm::dvec3(u01(rng), u01(rng), u01(rng)) * (hi - lo);
      if (emptyByParity(s.level, p)) return p;
    }
  };
  int disagreeBrute = 0, disagreeEmbree = 0, grazing = 0, occludedCount = 0;
  for (int k = 0; k < N; ++k) {
    const glm::dvec3 a = point(), b = point();
    ASSERT_FALSE(bsp.solidAt(a)) << a.x << " " << a.y << " " << a.z;
    const bool o = bsp.occluded(a, b);
    occludedCount += o;
    const bool bf = bruteForce(s.level, a, b, bsp.offset, 0.0);
    const bool graze = bruteForce(s.level, a, b, bsp.offset, 2 * bsp.epsilon) !=
                       bruteForce(s.level, a, b, bsp.offset, -2 * bsp.epsilon);
    grazing += graze;
    if (o != bf && !graze) ++disagreeBrute;
    if (o != embree.occluded(a, b) && !graze) ++disagreeEmbree;
  }
  std::printf(
      "%zu triangles, %lu nodes: occluded %d of %d, within epsilon of a surface %d (epsilon "
      "%.3g)\n",
      s.level.triangleCount(), (unsigned long)bsp.stats.nodes, occludedCount, N, grazing,
      bsp.epsilon);
  EXPECT_GT(occludedCount, N / 20);  // the contents do hide things
  EXPECT_LT(occludedCount, N - N / 20);
  EXPECT_EQ(disagreeBrute, 0);
  EXPECT_EQ(disagreeEmbree, 0);
  EXPECT_LT(grazing, N / 500);
}

}  // namespace

TEST(SolidBsp, AgreesWithBruteForceAndEmbreeOnRandomSegments) {
  checkAgainstBruteForce(makeScene(sealedRoom(), 10.0), 100000);
  // The closed Cornell box (made from ../shared/data/cornell): rotated blocks standing on the
  // floor, whose bottoms lie in the floor's plane facing the other way.
  checkAgainstBruteForce(loadScene(std::string(std::getenv("BAKER_SOURCE_DIR")) +
                                       "/data/cornell/cornell_box_closed.gltf",
                                   1.0),
                         100000);
}

TEST(SolidBsp, SaveLoadRoundTripAndDamagedFiles) {
  const TestScene s = makeScene(sealedRoom(), 10.0);
  const SolidBsp bsp = buildSolidBsp(s.level, s.surfaces);
  const std::string dir = tempDir(), path = dir + "/room.bsp";
  saveSolidBsp(bsp, path);
  const SolidBsp back = loadSolidBsp(path);
  ASSERT_EQ(back.plane.size(), bsp.plane.size());
  EXPECT_EQ(back.fingerprint, levelFingerprint(s.level, s.surfaces));
  // The depth sizes the stabbing stack, so a loaded tree must know the one the builder measured.
  EXPECT_EQ(back.stats.depth, bsp.stats.depth);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 4.5);
  for (int k = 0; k < 10000; ++k) {
    const glm::dvec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    ASSERT_EQ(back.occluded(a, b), bsp.occluded(a, b));
  }
  const std::vector<uint8_t> bytes = readFile(path);
  for (size_t cut : {size_t(0), size_t(5), size_t(20), bytes.size() / 2, bytes.size() - 1}) {
    writeFile(dir + "/cut.bsp", std::vector<uint8_t>(bytes.begin(), bytes.begin() + long(cut)));
    EXPECT_THROW(loadSolidBsp(dir + "/cut.bsp"), InputError) << "cut at " << cut;
  }
  std::vector<uint8_t> bad = bytes;
  bad[6] = 9;  // version
  writeFile(dir + "/ver.bsp", bad);
  EXPECT_THROW(loadSolidBsp(dir + "/ver.bsp"), InputError);
  bad = bytes;
  bad[42] = 0xFF;  // the first node's flags (after magic, version, fingerprint, eps, offset, count)
  writeFile(dir + "/flags.bsp", bad);
  EXPECT_THROW(loadSolidBsp(dir + "/flags.bsp"), InputError);
}

TEST(SolidBsp, OpenLevelsAreReportedWithWhereTheyLeak) {
  // The measured Cornell box is open at z = 0: the open edges found lie on that opening.
  const TestScene s = loadScene(
      std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/cornell/cornell_box.gltf", 1.0);
  const Closedness c = checkClosed(s.surfaces);
  EXPECT_FALSE(c.closed);
  EXPECT_GT(c.openEdges, 0u);
  ASSERT_FALSE(c.openEdgeSamples.empty());
  bool atFront = false;
  for (const glm::dvec3& p : c.openEdgeSamples) atFront |= std::abs(p.z) < 1e-6;
  EXPECT_TRUE(atFront);
}

TEST(SolidBsp, ClipStopsJustBeforeTheFirstWall) {
  // From the room's middle through the wall x = 4: the clipped end is `offset` short of it.
  const TestScene s = makeScene(sealedRoom(), 10.0);
  const SolidBsp bsp = buildSolidBsp(s.level, s.surfaces);
  const glm::dvec3 a(3.5, 2.0, 1.2), b(6.0, 2.0, 1.2);
  EXPECT_TRUE(bsp.occluded(a, b));
  const glm::dvec3 c = bsp.clip(a, b);
  EXPECT_NEAR(c.x, 4.0 - bsp.offset, 1e-9);
  EXPECT_FALSE(bsp.solidAt(c));
  // A segment that touches no surface is returned whole.
  EXPECT_EQ(bsp.clip(a, glm::dvec3(3.6, 2.1, 1.3)), glm::dvec3(3.6, 2.1, 1.3));
}

TEST(SolidBsp, DegenerateSegmentsOnPlanesEdgesAndVertices) {
  // The sealed room: box0 spans [0.5, 1.5] x [0.5, 1.2] x [0.3, 1.1].
  const TestScene s = makeScene(sealedRoom(), 10.0);
  const SolidBsp bsp = buildSolidBsp(s.level, s.surfaces);
  // Starting and ending on surfaces (floor to ceiling, a patch centroid to another): the offset
  // rule moves both ends into the room, so the segment is free.
  EXPECT_FALSE(bsp.occluded({3.5, 0.2, 0.0}, {3.5, 0.2, 2.5}));
  // Running along a plane: on the floor (z = 0), and along box0's top face plane (z = 1.1)
  // beside it: within epsilon of a plane counts as its front, so both are free.
  EXPECT_FALSE(bsp.occluded({0.2, 0.1, 0.0}, {3.8, 2.9, 0.0}));
  EXPECT_FALSE(bsp.occluded({0.1, 2.0, 1.1}, {3.9, 2.0, 1.1}));
  // Lying exactly in box0's top face (over the box): on the front of that plane, free; a hair
  // below it, inside the solid, blocked.
  EXPECT_FALSE(bsp.occluded({0.6, 0.8, 1.1}, {1.4, 0.8, 1.1}));
  EXPECT_TRUE(bsp.occluded({0.6, 0.8, 1.1 - 10 * bsp.epsilon}, {1.4, 0.8, 1.1 - 10 * bsp.epsilon}));
  // Through box0's vertex (1.5, 1.2, 1.1) exactly, from outside to outside without entering:
  // free; the same line shifted 1 cm into the box: blocked.
  const glm::dvec3 v(1.5, 1.2, 1.1), d = glm::normalize(glm::dvec3(1, -1, 1));
  EXPECT_FALSE(bsp.occluded(v - 0.3 * d, v + 0.3 * d));
  EXPECT_TRUE(bsp.occluded(v - 0.3 * d + glm::dvec3(-0.01, -0.01, -0.01),
                           v + 0.3 * d + glm::dvec3(-0.01, -0.01, -0.01)));
  // Along box0's top-front edge (y = 0.5, z = 1.1): free (on both faces' fronts); through the
  // box's middle: blocked.
  EXPECT_FALSE(bsp.occluded({0.2, 0.5, 1.1}, {1.8, 0.5, 1.1}));
  EXPECT_TRUE(bsp.occluded({0.2, 0.85, 0.7}, {1.8, 0.85, 0.7}));
}

namespace {

// Two 3 x 3 x 2 rooms of unit cells along x, with a one-cell corridor between them when
// `doorway` (cells x = 3), or a cell of solid between them otherwise.
std::vector<glm::ivec3> twoRoomCells(bool doorway) {
  std::vector<glm::ivec3> cells;
  for (int x = 0; x < 7; ++x)
    for (int y = 0; y < 3; ++y)
      for (int z = 0; z < 2; ++z)
        if (x != 3) cells.push_back({x, y, z});
  if (doorway) cells.push_back({3, 1, 0});
  return cells;
}

// Area of the patches west (or east) of the gap's middle, x = 3.5, whose reachability is `value`.
double patchAreaOf(const TestScene& s, const std::vector<uint8_t>& reachable, bool west,
                   bool value) {
  double a = 0.0;
  for (PatchId p = 0; p < s.patches.size(); ++p)
    if ((s.patches.centroid[p].x < 3.5) == west && bool(reachable[p]) == value)
      a += s.patches.area[p];
  return a;
}

}  // namespace

TEST(Portals, OneRoomWithSolidsInsideIsOneRegion) {
  // The room and its three floating boxes: the boxes are solid, the space around them one
  // region. A light anywhere in it reaches every patch.
  GltfBuilder b = sealedRoom();
  b.addPointLight("lamp", {2.0, 2.0, 2.0}, 10.0);
  const TestScene s = makeScene(b, 0.5);
  const Reachability r =
      findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
  ASSERT_TRUE(r.decided) << r.reason;
  EXPECT_EQ(r.regions, 1u) << r.reason;
  EXPECT_EQ(r.litRegions, 1u);
  EXPECT_EQ(r.unreachablePatches, 0u);
  EXPECT_GT(r.portals, 0u);  // the room is many cells
}

TEST(Portals, SealedRoomsAreSeparateRegionsAndADoorwayJoinsThem) {
  // A point light in the west room. Without the doorway the east room is a region of its own:
  // every patch east of the gap is unreachable, every patch west reachable (the area sums are
  // exact: each patch is wholly on one side). With the doorway, one region, all reachable.
  for (bool doorway : {false, true}) {
    SCOPED_TRACE(doorway ? "doorway" : "sealed");
    GltfBuilder b;
    b.addMesh(voxelRooms("rooms", twoRoomCells(doorway), 1.0f, -1));
    b.addPointLight("lamp", {1.5, 1.5, 1.5}, 10.0);
    const TestScene s = makeScene(b, 0.5);
    ASSERT_TRUE(checkClosed(s.surfaces).closed);
    const Reachability r =
        findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
    ASSERT_TRUE(r.decided) << r.reason;
    EXPECT_EQ(r.regions, doorway ? 1u : 2u) << r.reason;
    EXPECT_EQ(r.litRegions, 1u);
    const double roomArea = 2 * (3 * 3 + 3 * 2 + 3 * 2);  // one 3 x 3 x 2 room's walls
    EXPECT_NEAR(patchAreaOf(s, r.reachable, true, true), roomArea + (doorway ? 1.0 : 0.0), 1e-9);
    EXPECT_NEAR(patchAreaOf(s, r.reachable, false, false), doorway ? 0.0 : roomArea, 1e-9);
    EXPECT_NEAR(r.unreachableArea, doorway ? 0.0 : roomArea, 1e-9);
  }
}

TEST(Portals, EveryLightSourceSeedsItsRegionAndDirectionalLightsDecideNothing) {
  // A light in each sealed room: both regions lit. An emitting panel on the east room's ceiling
  // instead of the second light does the same. A directional light: not decided.
  GltfBuilder two;
  two.addMesh(voxelRooms("rooms", twoRoomCells(false), 1.0f, -1));
  two.addPointLight("west", {1.5, 1.5, 1.5}, 10.0);
  two.addPointLight("east", {5.5, 1.5, 1.5}, 10.0);
  TestScene s = makeScene(two, 0.5);
  Reachability r =
      findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
  EXPECT_EQ(r.litRegions, 2u);
  EXPECT_EQ(r.unreachablePatches, 0u);

  GltfBuilder panel;
  const int lamp = panel.addMaterial({"lamp", glm::dvec3(0.5), glm::dvec3(1.0), 3.0});
  panel.addMesh(voxelRooms("rooms", twoRoomCells(false), 1.0f, -1));
  MeshSpec cube = voxelRooms("lamp", {{0, 0, 0}}, 0.2f, lamp);
  for (size_t t = 0; t < cube.indices.size(); t += 3)
    std::swap(cube.indices[t + 1], cube.indices[t + 2]);  // outward
  cube.translation = {5.4, 1.4, 1.0};
  panel.addMesh(cube);
  s = makeScene(panel, 0.5);
  r = findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
  ASSERT_TRUE(r.decided) << r.reason;
  EXPECT_EQ(r.regions, 2u);
  EXPECT_EQ(r.litRegions, 1u);
  EXPECT_NEAR(patchAreaOf(s, r.reachable, true, false), 2 * (3 * 3 + 3 * 2 + 3 * 2),
              1e-9);  // west dark

  GltfBuilder sun;
  sun.addMesh(voxelRooms("rooms", twoRoomCells(false), 1.0f, -1));
  sun.addPointLight("west", {1.5, 1.5, 1.5}, 10.0);
  s = makeScene(sun, 0.5);
  s.level.lights.push_back({"sun", LightType::Directional});
  r = findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
  EXPECT_FALSE(r.decided);
  EXPECT_NE(r.reason.find("directional"), std::string::npos) << r.reason;
  EXPECT_EQ(std::count(r.reachable.begin(), r.reachable.end(), 1), long(s.patches.size()));
}

TEST(Portals, UnreachablePatchesReceiveNothingInTheFullSolution) {
  // The rule's claim against an independent method: random closed levels of unit cells, a
  // 4 x 2 grid of room slots (2 x 2 x 2 cells each, walls one cell thick), each slot a room
  // with probability 0.8, neighbours along x joined by a one-cell doorway with probability 0.5:
  // rooms joined and sealed in every pattern. A point light in a random room. Every patch the
  // portals call unreachable must receive exactly nothing in a full progressive solve on
  // hemicube rows (to 1e-9 unshot): no row of a lit patch may put anything on it, so no bounce
  // either. And the rule must find something on some levels, or the test proves nothing.
  std::mt19937_64 rng(2026);
  std::bernoulli_distribution room(0.8), door(0.5);
  int closedLevels = 0, withDark = 0;
  for (int trial = 0; trial < 12; ++trial) {
    std::vector<glm::ivec3> cells;
    bool slot[4][2];
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 2; ++j) {
        slot[i][j] = room(rng);
        for (int dx = 0; dx < 2 && slot[i][j]; ++dx)
          for (int dz = 0; dz < 2; ++dz)
            for (int y = 0; y < 2; ++y) cells.push_back({3 * i + dx, y, 3 * j + dz});
      }
    for (int i = 0; i + 1 < 4; ++i)
      for (int j = 0; j < 2; ++j)
        if (slot[i][j] && slot[i + 1][j] && door(rng)) cells.push_back({3 * i + 2, 0, 3 * j});
    if (cells.size() < 2) continue;
    GltfBuilder b;
    b.addMesh(voxelRooms("cells", cells, 1.0f, b.addMaterial({"grey", glm::dvec3(0.7)})));
    const glm::ivec3 c = cells[std::uniform_int_distribution<size_t>(0, cells.size() - 1)(rng)];
    b.addPointLight("bulb", glm::dvec3(c) + glm::dvec3(0.37, 0.61, 0.53), 5.0);
    const TestScene s = makeScene(b, 0.5);
    if (!checkClosed(s.surfaces).closed) continue;
    ++closedLevels;
    EmbreeOccluder occ(s.patches, s.level.size());
    const Reachability r =
        findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
    ASSERT_TRUE(r.decided) << r.reason;
    withDark += r.unreachablePatches > 0;
    const auto H0 = patchDirectIrradiance(s.level, s.patches, occ, 1, 1, 0);
    auto engine = makeFormFactorEngine(s.patches, FormFactorSettings{}, s.level.size());
    SolverSettings ss;
    ss.tolerance = 1e-9;
    const Radiosity full = solveProgressive(s.patches, *engine, H0, ss);
    for (PatchId p = 0; p < s.patches.size(); ++p) {
      if (r.reachable[p]) continue;
      ASSERT_EQ(full.H[p], glm::dvec3(0.0))
          << "trial " << trial << ": patch " << p << " at " << s.patches.centroid[p].x << " "
          << s.patches.centroid[p].y << " " << s.patches.centroid[p].z;
    }
  }
  std::printf("%d closed levels of 12, %d with unreachable patches\n", closedLevels, withDark);
  EXPECT_EQ(closedLevels, 12);  // the slots never touch along an edge only
  EXPECT_GE(withDark, 3);
}

TEST(Portals, RegionsDoNotDependOnScaleOrPosition) {
  // The sealed two-room level at 0.1 mm cells, at 10 km cells, and 1000 km from the origin: the
  // portal step's thresholds are relative to the level's size, so the same 2 regions and the
  // same unreachable share (exactly half the walls' area) come out every time.
  for (const auto& [cell, shift] :
       std::vector<std::pair<float, double>>{{1e-4f, 0.0}, {1e4f, 0.0}, {1.0f, 1e6}}) {
    SCOPED_TRACE(cell);
    GltfBuilder b;
    MeshSpec rooms = voxelRooms("rooms", twoRoomCells(false), cell, -1);
    rooms.translation = {shift, shift, -shift};
    b.addMesh(rooms);
    b.addPointLight(
        "lamp", glm::dvec3(1.5, 1.5, 1.5) * double(cell) + glm::dvec3(shift, shift, -shift), 10.0);
    const TestScene s = makeScene(b, 0.5 * cell);
    ASSERT_TRUE(checkClosed(s.surfaces).closed);
    const Reachability r =
        findReachable(s.level, s.patches, buildSolidBsp(s.level, s.surfaces), lightPoints(s.level));
    ASSERT_TRUE(r.decided) << r.reason;
    EXPECT_EQ(r.regions, 2u);
    EXPECT_EQ(r.litRegions, 1u);
    double total = 0.0;
    for (double a : s.patches.area) total += a;
    EXPECT_NEAR(r.unreachableArea / total, 0.5, 1e-6);  // float positions: rounding of the areas
  }
}

TEST(SolidBsp, StabbingADeepTreeKeepsEveryFarPart) {
  // A chain of 300 planes x > 1 - k / 1000 (back: the next node of the chain, front: a node of
  // its own with two empty leaves), ending in a solid leaf behind the last: the solid cell is
  // x < 0.701. A segment along x from 0 splits at every node of the chain, walks behind first
  // and keeps the front part on the stack, 300 deep: more than the walk's on-stack array, so the
  // heap stack is used. Solid iff the segment reaches x < 0.701 (exact: the planes are 1e-3
  // apart, far beyond the 1e-9 epsilon).
  SolidBsp t;
  const int n = 300;
  for (int k = 0; k < n; ++k) {
    t.plane.push_back({1.0, 0.0, 0.0, 1.0 - k / 1000.0});  // front: x > 1 - k/1000
    t.front.push_back(n + k);
    t.back.push_back(k + 1 < n ? k + 1 : kSolidLeaf);
  }
  for (int k = 0; k < n; ++k) {
    t.plane.push_back({0.0, 1.0, 0.0, 1e6});  // y > 1e6: never reached, both sides empty
    t.front.push_back(kEmptyLeaf);
    t.back.push_back(kEmptyLeaf);
  }
  t.boundsMin.assign(2 * n, glm::dvec3(0.0));
  t.boundsMax.assign(2 * n, glm::dvec3(1.0));
  t.epsilon = 1e-9;
  t.offset = 0.0;
  t.stats.depth = n + 1;
  // Both ways of evaluating a plane: as a general plane (dot product) and as an axis-aligned one.
  for (const uint8_t chainAxis : {uint8_t(3), uint8_t(0)}) {
    t.axis.assign(n, chainAxis);
    t.axis.resize(2 * n, chainAxis == 3 ? 3 : 1);
    EXPECT_TRUE(t.occluded({0.0, 0, 0}, {2.0, 0, 0}));
    EXPECT_TRUE(t.occluded({2.0, 0, 0}, {0.5, 0, 0}));
    EXPECT_FALSE(t.occluded({0.75, 0, 0}, {2.0, 0, 0}));  // stays in x >= 0.701: empty cells only
    EXPECT_FALSE(t.occluded({1.5, 1, 0}, {0.71, -1, 0}));
  }
}

// A closed box sunk into a glTF room's floor and wall x = 0 buries the faces under and behind it.
// Embree's five rays meet the buried wall's (or floor's) front face inside the box and called
// all 21 points below open; the room's closed convex meshes (closedConvexMeshes: here the box
// alone, not the inward room, the open-bottomed crate, the doubleSided cube or the lamp) now
// answer first. Truth: the box's coordinates.
TEST(Occluder, ClosedConvexMeshesBuryWhatTheyAreSunkInto) {
  GltfBuilder b;
  const int wall = b.addMaterial({"wall", {0.7, 0.7, 0.7}});
  const int glass = b.addMaterial({"glass", {0.7, 0.7, 0.7}, {0, 0, 0}, 1.0, true});
  const int lamp = b.addMaterial({"lamp", {0.8, 0.8, 0.8}, {1, 1, 1}, 20.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {10, 10, 3}, wall));
  b.addMesh(quadXY("lamp", {4.5f, 4.5f}, {5.5f, 5.5f}, 2.99f, true, lamp));
  auto outward = [](MeshSpec m) {
    for (size_t t = 0; t < m.indices.size(); t += 3) std::swap(m.indices[t + 1], m.indices[t + 2]);
    return m;
  };
  b.addMesh(outward(roomBox("box", {-0.5f, 2, -0.5f}, {1, 4, 1}, wall)));
  MeshSpec crate = outward(roomBox("crate", {6, 6, 0}, {7, 7, 1}, wall));
  crate.indices.erase(crate.indices.begin(), crate.indices.begin() + 6);  // no bottom: not closed
  b.addMesh(crate);
  b.addMesh(outward(roomBox("cube", {6, 2, 0}, {7, 3, 1}, glass)));  // doubleSided: no solid side
  const std::string path = tempDir() + "/sunk.gltf";
  b.write(path);
  const Scene s = prepareScene(path, PatchSettings{});
  const std::vector<ConvexVolume> solids = closedConvexMeshes(s.level);
  ASSERT_EQ(solids.size(), 1u);
  EXPECT_EQ(solids[0].lo, glm::dvec3(-0.5, 2, -0.5));
  EXPECT_EQ(solids[0].hi, glm::dvec3(1, 4, 1));
  EmbreeOccluder embree(s.patches, s.level.size());
  useLevelSolids(s.level, &embree);
  for (double x : {0.05, 0.5, 0.95})
    for (double y : {2.05, 3.0, 3.95}) {
      EXPECT_TRUE(embree.enclosed({x, y, 0}, {0, 0, 1})) << "floor " << x << " " << y;
      EXPECT_TRUE(embree.enclosed({0, y, x}, {1, 0, 0})) << "wall " << y << " " << x;
    }
  EXPECT_FALSE(embree.enclosed({3, 3, 0}, {0, 0, 1}));    // open floor
  EXPECT_FALSE(embree.enclosed({1.2, 3, 0}, {0, 0, 1}));  // beside the box
  EXPECT_FALSE(embree.enclosed({0, 3, 1.2}, {1, 0, 0}));  // the wall above it
  EXPECT_FALSE(embree.enclosed({1, 3, 0.5}, {1, 0, 0}));  // the box's own face, seen
  // The open crate's floor is still enclosed by the rays (they meet its inside).
  EXPECT_TRUE(embree.enclosed({6.5, 6.5, 0}, {0, 0, 1}));
}
