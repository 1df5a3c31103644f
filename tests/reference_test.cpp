// The path tracer (reference/pathtrace.h) against closed forms. Every check is within 3 of its
// own standard errors (seeds fixed, so a pass is repeatable; a correct estimator fails one such
// check about 0.3% of the time for an unlucky seed, never systematically), or exact where the
// estimator has no variance.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "ff_util.h"
#include "reference/pathtrace.h"

using namespace baker;
using namespace baker::test;

namespace {

Level levelOf(const GltfBuilder& b) {
  const std::string path = tempDir() + "/scene.gltf";
  b.write(path);
  return loadLevel(path);
}

void expectWithin3Sigma(const Estimate& e, const glm::dvec3& truth, const std::string& what) {
  for (int c = 0; c < 3; ++c) {
    EXPECT_GT(e.stderr_[c], 0.0) << what;
    EXPECT_NEAR(e.mean[c], truth[c], 3.0 * e.stderr_[c])
        << what << " channel " << c << ": " << e.mean[c] << " +- " << e.stderr_[c];
  }
}

}  // namespace

// The furnace: a closed room whose walls all emit E and reflect rho has B = E / (1 - rho)
// everywhere (the radiosity equation with every form-factor row summing to 1).
TEST(PathTracer, FurnaceGivesEOverOneMinusRho) {
  for (double rho : {0.5, 0.9, 0.99}) {
    GltfBuilder b;
    const int m = b.addMaterial({"furnace", glm::dvec3(rho), glm::dvec3(1.0), 2.0});
    b.addMesh(roomBox("room", {0, 0, 0}, {1, 1.5f, 0.8f}, m));
    const Level level = levelOf(b);
    const PathTracer pt(level, 0.995);
    const ReferenceResult r = pt.traceNodes(rho > 0.95 ? 4000 : 20000, 7, 0);
    ASSERT_EQ(r.nodes.size(), 1u);
    expectWithin3Sigma(r.nodes[0].radiosity, glm::dvec3(2.0 / (1.0 - rho)),
                       "rho " + std::to_string(rho));
    // H = B in the furnace (every point sees only walls of radiosity B).
    expectWithin3Sigma(r.nodes[0].irradiance, glm::dvec3(2.0 / (1.0 - rho)), "H");
  }
}

// A point light over a lone floor: nothing else reflects, so H(x) = I cos / r^2 at every point,
// with no variance (next-event estimation is exact, every continuation ray leaves: 1e-12
// relative, rounding); and the
// floor's area average is I Omega / A, Omega the solid angle of the floor seen from the light
// (a rectangle seen from above its centre: 4 asin(ab / sqrt((a^2 + h^2)(b^2 + h^2))), a and b
// its half sides).
TEST(PathTracer, PointLightOverAFloor) {
  GltfBuilder b;
  b.addMesh(quadXY("floor", {-2, -1}, {2, 1}, 0, false, -1));
  b.addPointLight("bulb", {0, 0, 1.5}, 10.0, {1.0, 0.5, 0.25});
  const Level level = levelOf(b);
  const PathTracer pt(level, 0.99);
  std::vector<ReferencePoint> probes;
  for (double x : {-1.5, -0.3, 0.0, 0.8})
    for (double y : {-0.7, 0.0, 0.4}) probes.push_back({{x, y, 0.0}, {0, 0, 1}});
  const std::vector<Estimate> H = pt.tracePoints(probes, 64, 3, 0);
  for (size_t k = 0; k < probes.size(); ++k) {
    const glm::dvec3 d = glm::dvec3(0, 0, 1.5) - probes[k].position;
    const double r2 = glm::dot(d, d), c = 1.5 / std::sqrt(r2);
    EXPECT_NEAR(H[k].mean.x, 10.0 * c / r2, 1e-12 * 10.0 * c / r2);
    EXPECT_NEAR(H[k].mean.z, 2.5 * c / r2, 1e-12 * 2.5 * c / r2);
    // No variance: the standard error is the rounding of sum-of-squares minus squared mean.
    EXPECT_LT(H[k].stderr_.x, 1e-6 * H[k].mean.x);
  }
  const double a = 2.0, bb = 1.0, h = 1.5;
  const double omega = 4.0 * std::asin(a * bb / std::sqrt((a * a + h * h) * (bb * bb + h * h)));
  const ReferenceResult r = pt.traceNodes(40000, 5, 0);
  expectWithin3Sigma(r.nodes[0].irradiance, 10.0 * omega / 8.0 * glm::dvec3(1.0, 0.5, 0.25),
                     "floor H");
}

// An emitting square over a parallel, black one (Howell C-11): the receiver's average H is E
// F12 (equal areas), the only light there is.
TEST(PathTracer, EmittingSquareOverAParallelOne) {
  GltfBuilder b;
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.0), glm::dvec3(1.0), 3.0});
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  b.addMesh(quadXY("receiver", {0, 0}, {1, 1}, 0, false, black));
  b.addMesh(quadXY("emitter", {0, 0}, {1, 1}, 0.5f, true, lamp));
  const Level level = levelOf(b);
  const PathTracer pt(level, 0.99);
  const ReferenceResult r = pt.traceNodes(40000, 11, 0);
  const double F = ffParallelRectangles(1, 1, 0.5);
  expectWithin3Sigma(r.nodes[0].irradiance, glm::dvec3(3.0 * F), "receiver H");
  EXPECT_EQ(r.nodes[1].radiosity.mean, glm::dvec3(3.0));  // B = E, nothing to reflect
}

// Energy balance of a closed room: everything emitted is absorbed, sum of E A = sum of
// (1 - rho) H A over the nodes (the lamp is doubleSided, so both its sides are surfaces and its
// back absorbs what reaches it like any wall). The node estimates are independent (separate
// streams), so the standard error of the sum is the root of the sum of squares.
TEST(PathTracer, ClosedRoomAbsorbsWhatItEmits) {
  GltfBuilder b;
  const int wall = b.addMaterial({"wall", {0.7, 0.6, 0.5}});
  MaterialSpec lampSpec{"lamp", {0.8, 0.8, 0.8}, {1.0, 0.9, 0.8}, 50.0};
  lampSpec.doubleSided = true;
  const int lamp = b.addMaterial(lampSpec);
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall));
  b.addMesh(quadXY("lamp", {0.8f, 0.6f}, {1.2f, 0.9f}, 0.9f, true, lamp));
  MeshSpec box = solidBox("box", {0.3f, 0.3f, 0.0f}, {0.7f, 0.8f, 0.5f}, wall);
  b.addMesh(box);
  const Level level = levelOf(b);
  const PathTracer pt(level, 0.99);
  const ReferenceResult r = pt.traceNodes(30000, 13, 0);
  glm::dvec3 emitted(0.0), absorbed(0.0), var(0.0);
  for (const NodeReference& n : r.nodes) {
    emitted += n.emission * n.area;
    const glm::dvec3 k = (1.0 - n.reflectance) * n.area;
    absorbed += k * n.irradiance.mean;
    var += k * k * n.irradiance.stderr_ * n.irradiance.stderr_;
  }
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(absorbed[c], emitted[c], 3.0 * std::sqrt(var[c])) << c;
}

// Counter-based random numbers: the same seed gives the same answer, bit for bit, on one
// thread or two.
TEST(PathTracer, AnswerDoesNotDependOnThreads) {
  GltfBuilder b;
  const int m = b.addMaterial({"w", glm::dvec3(0.6), glm::dvec3(1.0), 1.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, m));
  const Level level = levelOf(b);
  const PathTracer pt(level, 0.99);
  const ReferenceResult one = pt.traceNodes(5000, 21, 1), two = pt.traceNodes(5000, 21, 2);
  EXPECT_EQ(one.nodes[0].radiosity.mean, two.nodes[0].radiosity.mean);
  EXPECT_EQ(one.nodes[0].radiosity.stderr_, two.nodes[0].radiosity.stderr_);
  const ReferenceResult other = pt.traceNodes(5000, 22, 2);
  EXPECT_NE(one.nodes[0].radiosity.mean, other.nodes[0].radiosity.mean);
}
