// The plan's rules on the BakePlan value (src/plan), each against what the scene makes true by
// construction: nothing emits, nothing reflects, nothing can shadow (a convex room), a closed
// level, sealed rooms no light can reach (their area known exactly).
#include "plan/plan.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "bspray/bsp.h"
#include "common/error.h"
#include "ff_util.h"
#include "light/light.h"

using namespace baker;
using namespace baker::test;

namespace {

Scene planScene(const GltfBuilder& b, double patchSize) {
  const std::string path = tempDir() + "/plan.gltf";
  b.write(path);
  PatchSettings ps;
  ps.patchSize = patchSize;
  return prepareScene(path, ps);
}

bool skips(const BakePlan& plan, const std::string& name) {
  return std::any_of(plan.skipped.begin(), plan.skipped.end(),
                     [&](const Skip& k) { return k.name == name; });
}

size_t skipCount(const BakePlan& plan, const std::string& name) {
  return size_t(std::count_if(plan.skipped.begin(), plan.skipped.end(),
                              [&](const Skip& k) { return k.name == name; }));
}

// A closed grey room with a closed emitting block inside it: closed, not convex.
GltfBuilder roomWithLamp(glm::dvec3 wallColour = glm::dvec3(0.5)) {
  GltfBuilder b;
  const int wall = b.addMaterial({"wall", wallColour});
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.0), glm::dvec3(1.0), 4.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 2, 2}, wall));
  b.addMesh(solidBox("lamp", {0.9f, 0.9f, 1.5f}, {1.1f, 1.1f, 1.7f}, lamp));
  return b;
}

}  // namespace

TEST(Plan, NothingEmitsSkipsTheSolveUnlessEverythingIsSimulated) {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, -1));
  const Scene s = planScene(b, 0.25);
  PlanOptions o;
  BakePlan plan = makePlan(s, o);
  EXPECT_TRUE(plan.effects.empty());
  EXPECT_TRUE(skips(plan, "lighting"));
  noteDirectLight(&plan, s, {}, o);
  EXPECT_TRUE(plan.nothingEmits);
  EXPECT_TRUE(skips(plan, "formfactors and solve"));
  o.simulateAll = true;
  BakePlan all = makePlan(s, o);
  noteDirectLight(&all, s, {}, o);
  EXPECT_FALSE(all.nothingEmits);
  EXPECT_FALSE(skips(all, "formfactors and solve"));
}

TEST(Plan, ALightOutsideAClosedRoomLightsNothing) {
  // The light sits outside the sealed room: every patch faces inward, so the direct light H0 on
  // every patch is exactly 0 (the closed room blocks every segment), and so is the solution.
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, -1));
  b.addPointLight("outside", {3, 0.5, 0.5}, 10.0);
  Scene s = planScene(b, 0.25);
  PlanOptions o;
  BakePlan plan = makePlan(s, o);
  EXPECT_FALSE(plan.nothingEmits);  // not known before the light is traced
  ASSERT_TRUE(plan.shadows.needed);
  std::unique_ptr<Occluder> occ = makeOccluder(&plan, &s, o);
  const std::vector<glm::dvec3> H0 = patchDirectIrradiance(s.level, s.patches, *occ, 1, 1, 1);
  for (const glm::dvec3& h : H0) ASSERT_EQ(h, glm::dvec3(0.0));
  noteDirectLight(&plan, s, H0, o);
  EXPECT_TRUE(plan.nothingEmits);
}

TEST(Plan, ZeroReflectanceMeansOneBounceAndIsSaidOnce) {
  const Scene s = planScene(roomWithLamp(glm::dvec3(0.0)), 0.25);
  PlanOptions o;
  BakePlan plan = makePlan(s, o);
  EXPECT_TRUE(plan.noReflection);
  EXPECT_EQ(skipCount(plan, "interreflection"), 1u);  // info's generic entry
  noteDirectLight(&plan, s, {}, o);
  EXPECT_TRUE(plan.noReflection);
  EXPECT_EQ(skipCount(plan, "interreflection"), 1u);  // replaced by bake's, not added to
  o.simulateAll = true;
  BakePlan all = makePlan(s, o);
  noteDirectLight(&all, s, {}, o);
  EXPECT_FALSE(all.noReflection);
  EXPECT_EQ(skipCount(all, "interreflection"), 0u);
}

TEST(Plan, ShadowMethodFollowsTheGeometryAndTheRequest) {
  PlanOptions o;
  // A bare room is convex: no surface can shadow another, so no ray (and it says so).
  GltfBuilder bare;
  bare.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, -1));
  const Scene convex = planScene(bare, 0.25);
  BakePlan p = makePlan(convex, o);
  EXPECT_EQ(p.shadows.method, ShadowMethod::None);
  EXPECT_TRUE(skips(p, "shadow rays"));
  // --simulate-all traces them anyway; the room is closed, so through the solid BSP.
  PlanOptions all = o;
  all.simulateAll = true;
  EXPECT_EQ(makePlan(convex, all).shadows.method, ShadowMethod::Bsp);
  // A block inside: closed and not convex -> the solid BSP; --shadows embree wins.
  const Scene closed = planScene(roomWithLamp(), 0.25);
  ASSERT_TRUE(checkClosed(closed.surfaces).closed);
  EXPECT_EQ(makePlan(closed, o).shadows.method, ShadowMethod::Bsp);
  PlanOptions embree = o;
  embree.shadows = ShadowMethod::Embree;
  EXPECT_EQ(makePlan(closed, embree).shadows.method, ShadowMethod::Embree);
  // Open: a floor and a wall (the wall shadows the floor) -> Embree: the outside flood reaches
  // every cell, and the plan says so.
  GltfBuilder open;
  open.addMesh(quadXY("floor", {0, 0}, {2, 2}, 0, false, -1));
  MeshSpec wall = quadXY("wall", {0, 0}, {2, 1}, 0, false, -1);
  wall.rotation = {0.7071067811865476, 0, 0, 0.7071067811865476};  // +90 degrees about x
  wall.translation = {0, 1, 0};
  open.addMesh(wall);
  Scene openScene = planScene(open, 0.25);
  BakePlan op = makePlan(openScene, o);
  EXPECT_EQ(op.shadows.method, ShadowMethod::Embree);
  EXPECT_TRUE(op.seal.checked);
  EXPECT_FALSE(op.seal.sealed());
  EXPECT_NE(op.seal.reason.find("no empty space is enclosed"), std::string::npos) << op.seal.reason;
  EXPECT_NE(op.shadows.reason.find("(seal)"), std::string::npos) << op.shadows.reason;
  // Asked for the BSP on an open level: refused when the occluder is made (exit 4).
  PlanOptions bsp = o;
  bsp.shadows = ShadowMethod::Bsp;
  BakePlan bp = makePlan(openScene, bsp);
  EXPECT_EQ(bp.shadows.method, ShadowMethod::Bsp);
  EXPECT_THROW(makeOccluder(&bp, &openScene, bsp), ComputeError);
  // Shadow rays are needed by lightmaps or punctual lights, by nothing else.
  PlanOptions patchesOnly = o;
  patchesOnly.lightmaps = false;
  EXPECT_FALSE(makePlan(closed, patchesOnly).shadows.needed);
  EXPECT_TRUE(makePlan(closed, o).shadows.needed);
  EXPECT_FALSE(makePlan(closed, patchesOnly).lightmapsSkipped.empty());
}

TEST(Plan, SealedRoomsNoLightReachesAreLeftOutWithTheirExactArea) {
  // Room A (0..1)^3 holds the lamp; room B (1.01..2) x (0..1)^2 is sealed and dark. Its inner
  // walls have area 2 (0.99 + 0.99 + 1) = 5.96: exactly what the plan must leave out (1e-9: sums
  // of patch areas in double).
  GltfBuilder b;
  const int grey = b.addMaterial({"grey", glm::dvec3(0.5)});
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.0), glm::dvec3(1.0), 5.0});
  b.addMesh(roomBox("roomA", {0, 0, 0}, {1, 1, 1}, grey));
  b.addMesh(roomBox("roomB", {1.01f, 0, 0}, {2, 1, 1}, grey));
  b.addMesh(solidBox("lamp", {0.45f, 0.45f, 0.8f}, {0.55f, 0.55f, 0.9f}, lamp));
  const Scene s = planScene(b, 0.1);
  PlanOptions o;
  BakePlan plan = makePlan(s, o);
  planReachability(&plan, s, nullptr, o);
  ASSERT_TRUE(plan.reachability.checked) << plan.reachability.reason;
  ASSERT_TRUE(plan.cutsPatches());
  const double roomB = 2.0 * ((2.0 - 1.01f) * 1.0 + (2.0 - 1.01f) * 1.0 + 1.0);
  EXPECT_NEAR(plan.reachability.result.unreachableArea, roomB, 1e-6);
  EXPECT_TRUE(skips(plan, "unreachable surfaces"));
  EXPECT_EQ(plan.regions.surface.size(), s.surfaces.surfaces.size());
  // Every patch called unreachable lies in room B (x > 1.01), every reachable one does not.
  for (PatchId p = 0; p < s.patches.size(); ++p)
    EXPECT_EQ(plan.reachability.result.reachable[p] == 0, s.patches.centroid[p].x > 1.005) << p;
  // No BSP, no check; the reason names why.
  PlanOptions embree = o;
  embree.shadows = ShadowMethod::Embree;
  BakePlan e = makePlan(s, embree);
  planReachability(&e, s, nullptr, embree);
  EXPECT_FALSE(e.reachability.checked);
  EXPECT_NE(e.reachability.reason.find("embree"), std::string::npos);
  EXPECT_FALSE(e.cutsPatches());
}
