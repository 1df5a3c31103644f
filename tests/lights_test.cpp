// Punctual lights: direct irradiance against the closed forms SPEC.md gives (I cos / r^2,
// I cos for directional, glTF's spot falloff), shadows, and energy with a light inside a room.
#include <gtest/gtest.h>

#include <cmath>

#include "bspray/occluder.h"
#include "ff_util.h"
#include "light/light.h"
#include "solver/solver.h"

using namespace baker;
using namespace baker::test;

TEST(PunctualLights, PointLightFollowsTheInverseSquareLaw) {
  // A 4 x 4 floor under a point light at height 2, offset from the centre. H0 is evaluated at
  // each patch centroid (one sample), so it must equal I cos(theta) / r^2 there to rounding.
  GltfBuilder b;
  b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, -1));
  b.addPointLight("bulb", {0.3, -0.4, 2.0}, 10.0, {1.0, 0.5, 0.25});
  TestScene s = makeScene(b, 0.5);
  EmbreeOccluder occ(s.patches, s.level.size());
  auto H = patchDirectIrradiance(s.level, s.patches, occ, 1, 1, 1);
  ASSERT_EQ(H.size(), s.patches.size());
  for (PatchId p = 0; p < s.patches.size(); ++p) {
    const glm::dvec3 d = glm::dvec3(0.3, -0.4, 2.0) - s.patches.centroid[p];
    const double r = glm::length(d), cosT = d.z / r;
    EXPECT_NEAR(H[p].x, 10.0 * cosT / (r * r), 1e-12);
    EXPECT_NEAR(H[p].z, 0.25 * 10.0 * cosT / (r * r), 1e-12);
  }
}

TEST(PunctualLights, BoxCastsAShadow) {
  // A 0.5-wide plate at height 1 under a light at height 2: patch centroids whose segment to the
  // light passes through the plate get nothing; the rest get the full inverse-square value.
  GltfBuilder b;
  b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, -1));
  b.addMesh(quadXY("plate", {-0.25f, -0.25f}, {0.25f, 0.25f}, 1.0f, true, -1));
  b.addPointLight("bulb", {0, 0, 2}, 10.0);
  TestScene s = makeScene(b, 0.25);
  EmbreeOccluder occ(s.patches, s.level.size());
  auto H = patchDirectIrradiance(s.level, s.patches, occ, 1, 1, 1);
  int shadowed = 0, lit = 0;
  for (PatchId p = 0; p < s.patches.size(); ++p) {
    if (s.patches.node[p] != 0) continue;
    const glm::dvec3 c = s.patches.centroid[p];
    // The shadow of the plate on the floor is [-0.5, 0.5]^2 (similar triangles, ratio 2); a
    // margin of one patch half-width keeps the test off the edge itself.
    const double m = std::max(std::abs(c.x), std::abs(c.y));
    if (m < 0.5 - 0.13) {
      EXPECT_EQ(H[p].x, 0.0) << "patch at " << c.x << ", " << c.y;
      ++shadowed;
    } else if (m > 0.5 + 0.13) {
      EXPECT_GT(H[p].x, 0.0);
      ++lit;
    }
  }
  EXPECT_GT(shadowed, 0);
  EXPECT_GT(lit, 0);
}

TEST(PunctualLights, SpotAndDirectionalFalloff) {
  PunctualLight spot;
  spot.type = LightType::Spot;
  spot.position = {0, 0, 1};
  spot.direction = {0, 0, -1};
  spot.innerCone = 0.2;
  spot.outerCone = 0.4;
  spot.intensity = 3.0;
  glm::dvec3 dir;
  double dist;
  // Inside the inner cone: full I / r^2 cos; outside the outer cone: nothing; between: the
  // glTF smooth falloff ((cd - cos outer) / (cos inner - cos outer))^2.
  EXPECT_NEAR(punctualIrradiance(spot, {0, 0, 0}, {0, 0, 1}, &dir, &dist).x, 3.0, 1e-12);
  const double x = std::tan(0.5);
  EXPECT_EQ(punctualIrradiance(spot, {x, 0, 0}, {0, 0, 1}, &dir, &dist).x, 0.0);
  const double a = 0.3, xm = std::tan(a), r2 = 1 + xm * xm;
  const double t = (std::cos(a) - std::cos(0.4)) / (std::cos(0.2) - std::cos(0.4));
  EXPECT_NEAR(punctualIrradiance(spot, {xm, 0, 0}, {0, 0, 1}, &dir, &dist).x,
              3.0 * std::cos(a) / r2 * t * t, 1e-12);
  PunctualLight sun;
  sun.type = LightType::Directional;
  sun.direction = glm::normalize(glm::dvec3(1, 0, -1));
  sun.intensity = 2.0;
  EXPECT_NEAR(punctualIrradiance(sun, {5, 5, 0}, {0, 0, 1}, &dir, &dist).x, 2.0 / std::sqrt(2.0),
              1e-12);
}

TEST(PunctualLights, LightInAClosedRoomConservesEnergy) {
  // All light the bulb delivers is absorbed: emitted (sum A H0) = absorbed to 1e-6 (solver
  // tolerance 1e-11, closed-room row sums exact to 1e-9).
  GltfBuilder b;
  int wall = b.addMaterial({"wall", {0.6, 0.5, 0.4}});
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall));
  b.addPointLight("bulb", {1.0, 0.7, 0.6}, 5.0);
  TestScene s = makeScene(b, 0.15);
  EmbreeOccluder occ(s.patches, s.level.size());
  auto H0 = patchDirectIrradiance(s.level, s.patches, occ, 1, 1, 1);
  FormFactorSettings fs;
  fs.resolution = 64;
  auto engine = makeFormFactorEngine(s.patches, fs, s.level.size());
  SolverSettings ss;
  ss.tolerance = 1e-11;
  Radiosity r = solveProgressive(s.patches, *engine, H0, ss);
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(r.energy.absorbed[c], r.energy.emitted[c], 1e-6 * r.energy.emitted[c]);
}

TEST(DirectSplit, HdirectIsExactlyTheFirstBounceOfTheTexelEmitters) {
  // The contract between patches and texels (light.h): Hdirect is the light texels recompute,
  // the first bounce of the emitters DirectSplit marks, and nothing else. Checked against an
  // independent solve by superposition (the radiosity system is linear in E): a Gauss-Seidel
  // solve in which only the marked lamp emits and nothing reflects gives exactly that first
  // bounce. The split solve is progressive on the same balanced matrix, so the two differ only by
  // the solvers' tolerances (1e-12 of the emitted flux): 1e-9 relative.
  GltfBuilder b;
  const int wall = b.addMaterial({"wall", {0.6, 0.5, 0.4}});
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.5), glm::dvec3(1.0), 8.0});
  const int panel = b.addMaterial({"panel", glm::dvec3(0.5), glm::dvec3(0.3), 1.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall));
  b.addMesh(quadXY("lamp", {0.8f, 0.6f}, {1.2f, 0.9f}, 0.99f, true, lamp));
  b.addMesh(quadXY("panel", {0.1f, 0.1f}, {0.7f, 1.4f}, 0.99f, true, panel));
  TestScene s = makeScene(b, 0.2);
  FormFactorSettings fs;
  fs.resolution = 64;
  FormFactorMatrix F = computeFormFactorMatrix(s.patches, fs, s.level.size());
  balanceReciprocity(s.patches, &F);
  DirectSplit split;
  split.texelEmitter.assign(s.patches.size(), 0);
  for (PatchId p = 0; p < s.patches.size(); ++p)
    split.texelEmitter[p] = s.level.nodes[s.patches.node[p]].name == "lamp";
  SolverSettings ss;
  ss.tolerance = 1e-12;
  ss.directEmitters = split.texelEmitter;
  MatrixRowEngine rows(F);
  const Radiosity withSplit = solveProgressive(s.patches, rows, {}, ss);

  Patches lampOnly = s.patches;  // only the lamp emits, nothing reflects
  for (PatchId p = 0; p < lampOnly.size(); ++p) {
    if (!split.direct(p)) lampOnly.emission[p] = glm::dvec3(0.0);
    lampOnly.reflectance[p] = glm::dvec3(0.0);
  }
  SolverSettings gs;
  gs.tolerance = 1e-12;
  const Radiosity firstBounce = solveGaussSeidel(lampOnly, F, {}, gs);
  double worst = 0.0, scale = 0.0;
  for (PatchId p = 0; p < s.patches.size(); ++p) scale = std::max(scale, firstBounce.H[p].x);
  for (PatchId p = 0; p < s.patches.size(); ++p)
    for (int c = 0; c < 3; ++c)
      worst = std::max(worst, std::abs(withSplit.Hdirect[p][c] - firstBounce.H[p][c]) / scale);
  EXPECT_LT(worst, 1e-9);
  // And what the texels take from the patches, H - Hdirect, is never negative: the lamp's first
  // bounce is part of H.
  for (PatchId p = 0; p < s.patches.size(); ++p)
    for (int c = 0; c < 3; ++c)
      EXPECT_GE(withSplit.H[p][c] - withSplit.Hdirect[p][c], -1e-12 * scale) << p;
  // Without texels (an empty split) every emitter's first bounce is direct.
  EXPECT_TRUE(DirectSplit{}.direct(0));
}

// Every emitting surface lit per point (an unlimited budget, 4 points each), Embree shadow
// rays: the direct light at a point of one receiving surface, as texels take it.
struct EmitterProbe {
  EmitterProbe(const TestScene& s, SurfaceId receiving)
      : lights(makeLightSources(s.level, s.surfaces, s.patches,
                                chooseDirectSplit(s.level, s.surfaces, s.patches, INFINITY, 4), {},
                                4)),
        occ(s.patches, s.level.size()),
        far(2.0 * s.level.size() + 1.0) {
    selectForSurface(lights, receiving, &receiver);
  }
  // The red channel of the direct irradiance at x with unit normal n.
  double at(const glm::dvec3& x, const glm::dvec3& n) const {
    ShadowRays rays{occ, far};
    LightScratch scratch;
    glm::dvec3 h(0.0);
    addDirectIrradiance(lights, receiver, x, n, rays, scratch, &h);
    return h.x;
  }
  LightSources lights;
  EmbreeOccluder occ;
  double far;
  Receiver receiver;
};

TEST(EmitterLight, PenumbraOfAStraightEdgeFollowsTheVisibleRectanglesFormFactor) {
  // A 0.5 x 0.5 lamp facing down at height 2, a black panel at height 1 covering x < 0, a floor.
  // From floor point P the panel hides the lamp's points with x < -P.x (similar triangles: the
  // segment to a lamp point crosses height 1 halfway), so the light at P is E times the form
  // factor of the rectangle [max(-P.x, -0.25), 0.25] x [-0.25, 0.25] two above it: Howell B-3 by
  // superposition, which knows nothing of the emitter's points. Fully lit and fully hidden the
  // estimate is exact (the contour integral, every detection point agreeing); in the penumbra
  // the visible share is counted on each of the lamp's 4 patches at its 2 x 2 fine points, so
  // a shadow edge across a patch is off by at most half a column of them, with the cosine
  // weighting across the patch: within 0.15 of the unshadowed light. A missed penumbra would be
  // off by the whole visible or hidden part, up to 0.5 of it at the middle.
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  const double E = 3.0;
  const int glow = b.addMaterial({"glow", glm::dvec3(0.0), glm::dvec3(1.0), float(E)});
  b.addMesh(quadXY("floor", {-3, -3}, {3, 3}, 0.0f, false, black));
  b.addMesh(quadXY("panel", {-4, -4}, {0, 4}, 1.0f, true, black));
  b.addMesh(quadXY("lamp", {-0.25f, -0.25f}, {0.25f, 0.25f}, 2.0f, true, glow));
  const TestScene s = makeScene(b, 0.25);
  SurfaceId floor = 0;
  for (SurfaceId f = 0; f < s.surfaces.surfaces.size(); ++f)
    if (s.surfaces.surfaces[f].normal.z > 0.9 && s.surfaces.surfaces[f].offset < 0.5) floor = f;
  const EmitterProbe probe(s, floor);
  // The form factor from P to [x0, x1] x [y0, y1] at height c above it (sides parallel).
  auto rectangle = [](glm::dvec3 p, double x0, double x1, double y0, double y1, double c) {
    auto corner = [&](double a, double b2) {
      if (a == 0.0 || b2 == 0.0) return 0.0;
      return (a > 0 ? 1.0 : -1.0) * (b2 > 0 ? 1.0 : -1.0) *
             ffPointToCornerRectangle(std::abs(a), std::abs(b2), c);
    };
    return corner(x1 - p.x, y1 - p.y) - corner(x0 - p.x, y1 - p.y) - corner(x1 - p.x, y0 - p.y) +
           corner(x0 - p.x, y0 - p.y);
  };
  int penumbra = 0;
  for (int i = 0; i <= 40; ++i) {
    const glm::dvec3 p(-0.6 + 1.2 * i / 40.0, 0.07, 0.0);
    const double full = E * rectangle(p, -0.25, 0.25, -0.25, 0.25, 2.0);
    const double x0 = std::max(-p.x, -0.25);
    const double exact = x0 < 0.25 ? E * rectangle(p, x0, 0.25, -0.25, 0.25, 2.0) : 0.0;
    const double h = probe.at(p, glm::dvec3(0, 0, 1));
    if (p.x > 0.26) {
      EXPECT_NEAR(h, full, 1e-9 * full) << "lit at x " << p.x;
    } else if (p.x < -0.26) {
      EXPECT_EQ(h, 0.0) << "hidden at x " << p.x;
    } else {
      ++penumbra;
      EXPECT_NEAR(h, exact, 0.15 * full) << "penumbra at x " << p.x;
    }
  }
  EXPECT_GE(penumbra, 15);
}

// Emission leaves an emitter's front only (SPEC.md). A vertical emitting panel (x = 1, facing
// +x, E = 3) under a ceiling (z = 2, facing down) that spans both sides of it: ceiling points at
// x > 1 see the panel's front, those at x < 1 its back. The point evaluation takes the contour
// integral's |F|, blind to the side, and the per-surface preselection passes the ceiling (part
// of it is in front), so points behind got the same light as their mirror images in front
// (pandora's ceilings were lit by the backs of light fixtures, up to 100 times their direct
// light). Truth in front: E times the form factor by brute-force quadrature of
// cos cos / (pi r^2) over the panel on a 1000 x 1000 grid (relative error about 1e-6; bound 1e-4).
TEST(EmitterLight, NothingReachesPointsBehindAnEmitter) {
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  const int glow = b.addMaterial({"glow", glm::dvec3(0.0), glm::dvec3(1.0), 3.0});
  b.addMesh(quadXY("ceiling", {0, 0}, {2, 1}, 2.0f, true, black));
  MeshSpec panel;
  panel.name = "panel";
  panel.material = glow;
  panel.positions = {{1, 0, 0.5f}, {1, 1, 0.5f}, {1, 1, 1.5f}, {1, 0, 1.5f}};  // normal +x
  panel.indices = {0, 1, 2, 0, 2, 3};
  b.addMesh(panel);
  const TestScene s = makeScene(b, 0.25);
  SurfaceId ceiling = 0;
  for (SurfaceId f = 0; f < s.surfaces.surfaces.size(); ++f)
    if (s.surfaces.surfaces[f].normal.z < -0.9) ceiling = f;
  const EmitterProbe probe(s, ceiling);
  auto lightAt = [&](glm::dvec3 x) { return probe.at(x, glm::dvec3(0, 0, -1)); };
  const glm::dvec3 front(1.5, 0.4, 2.0), behind(0.5, 0.4, 2.0);
  double F = 0.0;
  const int n = 1000;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const glm::dvec3 y(1.0, (i + 0.5) / n, 0.5 + (j + 0.5) / n), d = y - front;
      const double r2 = glm::dot(d, d), r = std::sqrt(r2);
      F += (-d.z / r) * (-d.x / r) / (M_PI * r2) / (double(n) * n);
    }
  EXPECT_NEAR(lightAt(front), 3.0 * F, 1e-4 * 3.0 * F);
  EXPECT_EQ(lightAt(behind), 0.0);
}
