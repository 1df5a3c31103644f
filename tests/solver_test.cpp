// Solver tests against closed-form solutions and conservation laws. Every tolerance is stated
// with what bounds the error it allows.
#include "solver/solver.h"

#include <gtest/gtest.h>

#include <cmath>

#include "bspray/occluder.h"
#include "ff_util.h"
#include "pipeline/pipeline.h"
#include "reference/pathtrace.h"

using namespace baker;
using namespace baker::test;

namespace {

// Solver errors: a converged Gauss-Seidel sweep with residual r leaves |B - B*| <= r max(B) /
// (1 - rho) (the iteration contracts by rho); progressive refinement with unshot fraction u
// leaves at most u of the emitted flux undelivered. Tests solve to 1e-11 and assert 1e-6
// relative: room for 1/(1 - rho) = 1000 at rho = 0.999 and for the closed-room row sums being 1
// only to 1e-9.
constexpr double kTight = 1e-11;

SolverSettings tight(SolverMethod m, double tolerance = kTight) {
  SolverSettings s;
  s.method = m;
  s.tolerance = tolerance;
  s.maxIterations = 50000000;
  return s;
}

struct Solutions {
  Radiosity progressive, gaussSeidel;  // both on the balanced matrix, as `baker compare`
  Radiosity rawProgressive;            // on the hemicube's own rows, as `baker bake`
  double reciprocityDefect = 0.0;
};

Solutions solveBoth(const TestScene& scene, int res = 64, double tolerance = kTight) {
  FormFactorSettings fs;
  fs.resolution = res;
  FormFactorMatrix F = computeFormFactorMatrix(scene.patches, fs, scene.level.size());
  Solutions out;
  auto engine = makeFormFactorEngine(scene.patches, fs, scene.level.size());
  out.rawProgressive =
      solveProgressive(scene.patches, *engine, {}, tight(SolverMethod::Progressive, tolerance));
  balanceReciprocity(scene.patches, &F);
  out.reciprocityDefect = F.reciprocityDefect;
  out.gaussSeidel =
      solveGaussSeidel(scene.patches, F, {}, tight(SolverMethod::GaussSeidel, tolerance));
  MatrixRowEngine rows(F);
  out.progressive =
      solveProgressive(scene.patches, rows, {}, tight(SolverMethod::Progressive, tolerance));
  return out;
}

GltfBuilder furnaceRoom(double rho, double E) {
  GltfBuilder b;
  int m = b.addMaterial({"furnace", glm::dvec3(rho), glm::dvec3(1.0), E});
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1.5f, 0.8f}, m));
  return b;
}

// A closed room, a small ceiling light and a floating box (touching nothing).
GltfBuilder litRoom(bool withBox = true) {
  GltfBuilder b;
  int wall = b.addMaterial({"wall", {0.7, 0.6, 0.5}});
  int lamp = b.addMaterial({"lamp", {0.8, 0.8, 0.8}, {1.0, 0.9, 0.8}, 50.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall));
  b.addMesh(quadXY("lamp", {0.8f, 0.6f}, {1.2f, 0.9f}, 0.999f, true, lamp));
  if (withBox) {
    MeshSpec box = roomBox("box", {0.3f, 0.3f, 0.2f}, {0.7f, 0.8f, 0.5f}, wall);
    for (size_t k = 0; k < box.indices.size(); k += 3)
      std::swap(box.indices[k + 1], box.indices[k + 2]);
    b.addMesh(box);
  }
  return b;
}

}  // namespace

TEST(Solvers, FurnaceGivesEOverOneMinusRho) {
  // Every surface emits E and reflects rho in a closed room: B = E / (1 - rho) everywhere.
  // With the balanced matrix (rows sum to 1 and reciprocity holds exactly) that is exact for both
  // solvers, to the solver tolerance. On the hemicube's raw rows (reciprocity only approximate,
  // by the measured defect delta = max_j |sum_i A_i F_ij / A_j - 1|), shooting is off by at most
  // rho delta / (1 - rho (1 + delta)) relative: the uniform B leaves a residual of rho B delta.
  for (double rho : {0.5, 0.9, 0.99}) {
    SCOPED_TRACE(rho);
    TestScene s = makeScene(furnaceRoom(rho, 2.0), 0.25);
    Solutions r = solveBoth(s);
    const double expected = 2.0 / (1.0 - rho);
    for (const Radiosity* sol : {&r.progressive, &r.gaussSeidel}) {
      SCOPED_TRACE(toString(sol->method));
      EXPECT_TRUE(sol->converged);
      double worst = 0;
      for (PatchId p = 0; p < s.patches.size(); ++p)
        for (int c = 0; c < 3; ++c)
          worst = std::max(worst, std::abs(sol->B[p][c] - expected) / expected);
      EXPECT_LT(worst, 1e-6);
      EXPECT_NEAR(sol->H[0].x, expected, 1e-6 * expected);  // H = B: every surface sees the same B
    }
    const double d = r.reciprocityDefect;
    double worst = 0;
    for (PatchId p = 0; p < s.patches.size(); ++p)
      worst = std::max(worst, std::abs(r.rawProgressive.B[p].x - expected) / expected);
    EXPECT_GT(d, 0.0);
    if (rho * (1 + d) < 1) {
      EXPECT_LT(worst, rho * d / (1 - rho * (1 + d)) * (1 + 1e-6) + 1e-6) << "defect " << d;
    } else {
      // The max-norm bound does not apply (rho (1 + delta) >= 1; here 6.7% is measured at
      // rho = 0.99): the reason `compare` and Gauss-Seidel balance the matrix first.
      EXPECT_LT(worst, 0.5) << "defect " << d;
    }
  }
}

TEST(Solvers, EnergyIsConservedInAClosedRoom) {
  // Every joule emitted is absorbed, by fronts (A (1 - rho) H) or by the black back of the
  // single-sided lamp (seen by the ceiling above it): emitted = absorbed to 1e-6 relative, the
  // remainder being the unshot fraction (1e-11) and row-sum rounding (1e-9). Nothing escapes.
  TestScene s = makeScene(litRoom(), 0.1);
  Solutions r = solveBoth(s);
  for (const Radiosity* sol : {&r.progressive, &r.gaussSeidel, &r.rawProgressive}) {
    SCOPED_TRACE(toString(sol->method));
    for (int c = 0; c < 3; ++c) {
      EXPECT_GT(sol->energy.emitted[c], 0.0);
      EXPECT_GT(sol->energy.absorbedBackFaces[c], 0.0);
      EXPECT_NEAR(sol->energy.absorbed[c], sol->energy.emitted[c], 1e-6 * sol->energy.emitted[c]);
      EXPECT_NEAR(sol->energy.escaped[c], 0.0, 1e-6 * sol->energy.emitted[c]);
    }
  }
}

TEST(Solvers, ProgressiveAndGaussSeidelAgree) {
  // Both solve the same linear system (solver.cpp), so they agree to the solver tolerance:
  // 1e-4 relative per patch (the bar) with room to spare; patches darker than 1e-6 of
  // the brightest are compared absolutely (their relative error is all rounding).
  for (bool cornell : {false, true}) {
    SCOPED_TRACE(cornell ? "cornell" : "lit room");
    const TestScene s = cornell ? loadScene(std::string(std::getenv("BAKER_SOURCE_DIR")) +
                                                "/data/cornell/cornell_box.gltf",
                                            0.05)
                                : makeScene(litRoom(), 0.1);
    Solutions r = solveBoth(s);
    double maxB = 0;
    for (auto& b : r.gaussSeidel.B) maxB = std::max({maxB, b.x, b.y, b.z});
    double worst = 0;
    for (PatchId p = 0; p < s.patches.size(); ++p)
      for (int c = 0; c < 3; ++c) {
        const double g = r.gaussSeidel.B[p][c], q = r.progressive.B[p][c];
        worst = std::max(worst, std::abs(q - g) / std::max(std::abs(g), 1e-6 * maxB));
      }
    EXPECT_LT(worst, 1e-4);
  }
}

TEST(Solvers, InsideASphereEveryPatchSeesTheAverage) {
  // Inside a sphere F_ij = A_j / A (every point sees every area element with the same
  // cos cos / r^2 weight), so B_i = E_i + rho E_avg / (1 - rho) for any emission pattern. A
  // 24 x 48 UV sphere with the upper half emitting. Tolerance 1%: the facets' flatness moves
  // F_ij from A_j / A by the polygon-vs-sphere difference (about 0.5% here, measured) and the
  // hemicube at res 128 adds ~1e-3.
  GltfBuilder b;
  int lit = b.addMaterial({"lit", glm::dvec3(0.6), glm::dvec3(1.0), 3.0});
  int dark = b.addMaterial({"dark", glm::dvec3(0.6)});
  const int nu = 48, nv = 24;
  auto pos = [&](int i, int j) {
    const double th = M_PI * j / nv, ph = 2 * M_PI * i / nu;
    return glm::vec3(float(std::sin(th) * std::cos(ph)), float(std::sin(th) * std::sin(ph)),
                     float(std::cos(th)));
  };
  for (int half = 0; half < 2; ++half) {
    MeshSpec m;
    m.name = half ? "lower" : "upper";
    m.material = half ? dark : lit;
    for (int j = half * nv / 2; j < (half + 1) * nv / 2; ++j)
      for (int i = 0; i < nu; ++i) {
        // Each facet's triangles, wound to face the centre (checked, not assumed).
        const glm::vec3 a = pos(i, j), c = pos(i + 1, j), d = pos(i + 1, j + 1), e = pos(i, j + 1);
        auto tri = [&](glm::vec3 p, glm::vec3 q, glm::vec3 t) {
          if (glm::dot(glm::cross(q - p, t - p), p + q + t) > 0) std::swap(q, t);  // outward: flip
          const uint32_t base = uint32_t(m.positions.size());
          m.positions.insert(m.positions.end(), {p, q, t});
          m.indices.insert(m.indices.end(), {base, base + 1, base + 2});
        };
        if (j != 0) tri(a, c, d);
        if (j != nv - 1) tri(a, d, e);
      }
    b.addMesh(m);
  }
  TestScene s = makeScene(b, 1.0);  // one patch per facet
  Solutions r = solveBoth(s, 128);
  double A = 0, EA = 0;
  for (PatchId p = 0; p < s.patches.size(); ++p) {
    A += s.patches.area[p];
    EA += s.patches.area[p] * s.patches.emission[p].x;
  }
  const double Eavg = EA / A, rho = 0.6;
  double worst = 0;
  for (PatchId p = 0; p < s.patches.size(); ++p) {
    const double expected = s.patches.emission[p].x + rho * Eavg / (1 - rho);
    worst = std::max(worst, std::abs(r.gaussSeidel.B[p].x - expected) / expected);
  }
  EXPECT_LT(worst, 0.01);
}

TEST(Solvers, HardCasesStayFiniteAndAccurate) {
  const Solutions base = solveBoth(makeScene(litRoom(false), 0.1));
  auto nodeB = [](const TestScene& s, const Radiosity& r, NodeId n) {
    glm::dvec3 sum(0.0);
    double a = 0;
    for (PatchId p = 0; p < s.patches.size(); ++p)
      if (s.patches.node[p] == n) {
        sum += s.patches.area[p] * r.B[p];
        a += s.patches.area[p];
      }
    return sum / a;
  };
  const TestScene ref = makeScene(litRoom(false), 0.1);

  {
    SCOPED_TRACE("moved 1e5 from the origin");
    GltfBuilder b = litRoom(false);
    nlohmann::json j = b.json();
    for (auto& n : j["nodes"]) n["translation"] = {1e5, -1e5, 1e5};
    const std::string path = tempDir() + "/far.gltf";
    writeFile(path, j.dump());
    const TestScene far = loadScene(path, 0.1);
    ASSERT_EQ(far.patches.size(), ref.patches.size());
    Solutions r = solveBoth(far);
    // 1e-6: positions at 1e5 keep 1e-11 absolute precision in double, so the hemicube sees the
    // same picture except for pixel centres within that of an edge.
    for (NodeId n = 0; n < 2; ++n)
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(nodeB(far, r.gaussSeidel, n)[c], nodeB(ref, base.gaussSeidel, n)[c],
                    1e-6 * nodeB(ref, base.gaussSeidel, n)[c]);
  }
  {
    SCOPED_TRACE("rho = 0.999 furnace");
    const TestScene s = makeScene(furnaceRoom(0.999, 1.0), 0.5, 0.9995);  // 0.999 unclamped
    Solutions r = solveBoth(s);
    for (const Radiosity* sol : {&r.progressive, &r.gaussSeidel}) {
      EXPECT_TRUE(sol->converged) << toString(sol->method);
      for (PatchId p = 0; p < s.patches.size(); ++p)
        ASSERT_NEAR(sol->B[p].x, 1000.0, 1e-6 * 1000.0);
    }
  }
  {
    SCOPED_TRACE("an emitter 1e6 times brighter: linear superposition holds");
    // B is linear in E: solving with lamp E x 1e6 must give 1e6 x the lamp's share plus the
    // dim emitter's share. Checked by solving each alone and both together, to 1e-9 relative
    // (solver tolerance 1e-11 on a B range of 1e6).
    auto scene = [](double lampE, double dimE) {
      GltfBuilder b;
      int wall = b.addMaterial({"wall", {0.7, 0.6, 0.5}});
      int lamp = b.addMaterial({"lamp", {0.8, 0.8, 0.8}, {1, 1, 1}, lampE});
      int dim = b.addMaterial({"dim", {0.5, 0.5, 0.5}, {1, 1, 1}, dimE});
      b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall));
      b.addMesh(quadXY("lamp", {0.8f, 0.6f}, {1.2f, 0.9f}, 0.999f, true, lamp));
      b.addMesh(quadXY("dim", {0.2f, 0.2f}, {0.4f, 0.4f}, 0.001f, false, dim));
      return makeScene(b, 0.2);
    };
    const TestScene both = scene(1e6, 1.0), bright = scene(1e6, 1e-300), faint = scene(1e-300, 1.0);
    const Solutions rb = solveBoth(both), r1 = solveBoth(bright), r2 = solveBoth(faint);
    for (PatchId p = 0; p < both.patches.size(); ++p) {
      ASSERT_TRUE(std::isfinite(rb.progressive.B[p].x));
      const double sum = r1.gaussSeidel.B[p].x + r2.gaussSeidel.B[p].x;
      EXPECT_NEAR(rb.gaussSeidel.B[p].x, sum, 1e-9 * 1e6 + 1e-9 * sum);
    }
  }
  {
    SCOPED_TRACE("plates 1e-4 apart");
    // Two unit plates facing each other 1e-4 apart: F = 0.99990 (Howell C-11). Centre hemicubes
    // see the other plate over the whole hemisphere but a 1e-4 band at the horizon.
    GltfBuilder b;
    b.addMesh(quadXY("bottom", {0, 0}, {1, 1}, 0, false, -1));
    b.addMesh(quadXY("top", {0, 0}, {1, 1}, 1e-4f, true, -1));
    TestScene s = makeScene(b, 0.25);
    auto F = nodeFormFactors(s, FormFactorSettings{});
    EXPECT_NEAR(F[0][1], ffParallelRectangles(1, 1, 1e-4), 2e-3);
  }
  {
    SCOPED_TRACE("a floor cut into slivers of aspect 1e4");
    // The same room with its floor given as 1 x 1e-4 strips: grouping makes it one surface and
    // the patches are the same cells, so node radiosities match the plain room to 1e-6.
    GltfBuilder b;
    int wall = b.addMaterial({"wall", {0.7, 0.6, 0.5}});
    int lamp = b.addMaterial({"lamp", {0.8, 0.8, 0.8}, {1.0, 0.9, 0.8}, 50.0});
    MeshSpec room = roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall);
    room.indices.erase(room.indices.begin(), room.indices.begin() + 6);  // drop the floor...
    b.addMesh(room);
    b.addMesh(quadXY("lamp", {0.8f, 0.6f}, {1.2f, 0.9f}, 0.999f, true, lamp));
    MeshSpec floor;  // ...and add it back as 2 x 15000 strips along x, 1e-4 wide
    floor.name = "floor";
    floor.material = wall;
    const int strips = 15000;
    for (int k = 0; k <= strips; ++k) {
      const float y = 1.5f * k / strips;
      floor.positions.push_back({0, y, 0});
      floor.positions.push_back({2, y, 0});
    }
    for (uint32_t k = 0; k < strips; ++k)
      floor.indices.insert(floor.indices.end(),
                           {2 * k, 2 * k + 1, 2 * k + 3, 2 * k, 2 * k + 3, 2 * k + 2});
    b.addMesh(floor);
    TestScene s = makeScene(b, 0.1);
    Solutions r = solveBoth(s);
    // Node 0 here is the walls without the floor: compare the lamp's node and all energy.
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(r.gaussSeidel.energy.absorbed[c], base.gaussSeidel.energy.absorbed[c],
                  1e-6 * base.gaussSeidel.energy.absorbed[c]);
      EXPECT_NEAR(nodeB(s, r.gaussSeidel, 1)[c], nodeB(ref, base.gaussSeidel, 1)[c],
                  1e-3 * nodeB(ref, base.gaussSeidel, 1)[c]);
    }
  }
}

TEST(Solvers, PatchesTenThousandTimesSmallerThanTheirNeighbours) {
  // A 1 mm x 1 mm lamp (area 1e-6, against 1e-2 for the 0.1 m patches around it) with E = 1e4,
  // against a 0.1 m lamp with E = 1: the same flux, 0.9 m above the floor. The floor's average
  // irradiance must agree to 2%: a 0.1 m source at 0.9 m differs from a point source by about
  // (0.1 / 0.9)^2 = 1.2% in its form factors. Both solutions finite, energy conserved to 1e-6.
  auto room = [](float half, double E) {
    GltfBuilder b;
    int wall = b.addMaterial({"wall", {0.6, 0.6, 0.6}});
    int lamp = b.addMaterial({"lamp", {0.5, 0.5, 0.5}, {1, 1, 1}, E});
    b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, wall));
    b.addMesh(quadXY("lamp", {1 - half, 0.75f - half}, {1 + half, 0.75f + half}, 0.9f, true, lamp));
    return makeScene(b, 0.1);
  };
  const TestScene tiny = room(0.0005f, 1e4), plain = room(0.05f, 1.0);
  // SPEC.md's Gauss-Seidel criterion is relative to the largest B, here the 1e4 lamp: at 1e-11
  // it would allow 1e-7 changes in a room whose B is ~1e-2. Solving to 1e-15 keeps the room's
  // error below 1e-9 (B_max 1e4 carries 1e-12 rounding, so 1e-15 is still reachable).
  const Solutions a = solveBoth(tiny, 64, 1e-15), c = solveBoth(plain);
  auto floorH = [](const TestScene& s, const Radiosity& r) {
    double num = 0, den = 0;
    for (PatchId p = 0; p < s.patches.size(); ++p)
      if (s.patches.node[p] == 0 && s.patches.normal[p].z > 0.5 && s.patches.centroid[p].z < 1e-6) {
        num += s.patches.area[p] * r.H[p].x;
        den += s.patches.area[p];
      }
    return num / den;
  };
  for (const Radiosity* sol : {&a.progressive, &a.gaussSeidel}) {
    SCOPED_TRACE(toString(sol->method));
    for (PatchId p = 0; p < tiny.patches.size(); ++p)
      ASSERT_TRUE(std::isfinite(sol->B[p].x) && std::isfinite(sol->H[p].x));
    EXPECT_NEAR(sol->energy.absorbed.x, sol->energy.emitted.x, 1e-6 * sol->energy.emitted.x);
  }
  const double ht = floorH(tiny, a.gaussSeidel), hp = floorH(plain, c.gaussSeidel);
  EXPECT_GT(ht, 0.0);
  EXPECT_NEAR(ht, hp, 0.02 * hp);
  EXPECT_NEAR(floorH(tiny, a.progressive), ht, 1e-4 * ht);
}

TEST(Solvers, OvershootingReachesTheSameAnswerInFewerShots) {
  // Over-relaxed shooting (w = 1.2) solves the same system: B within 1e-6 of plain shooting at
  // tolerance 1e-11, in fewer shots (measured: about half on closed rooms).
  const TestScene s = makeScene(litRoom(), 0.1);
  FormFactorSettings fs;
  fs.resolution = 64;
  FormFactorMatrix F = computeFormFactorMatrix(s.patches, fs, s.level.size());
  MatrixRowEngine rows(F);
  SolverSettings plain = tight(SolverMethod::Progressive), over = plain;
  over.overshoot = 1.2;
  const Radiosity a = solveProgressive(s.patches, rows, {}, plain),
                  b = solveProgressive(s.patches, rows, {}, over);
  ASSERT_TRUE(a.converged && b.converged);
  EXPECT_LT(b.iterations, a.iterations);
  for (PatchId p = 0; p < s.patches.size(); ++p)
    EXPECT_NEAR(b.B[p].x, a.B[p].x, 1e-6 * std::max(a.B[p].x, 1e-3));
}

TEST(Solvers, OpenLevelToleranceCountsOnlyLightThatCanStillLand) {
  // Issue 7: two parallel plates 0.5 apart, the lower one emitting, both reflecting 0.5: most
  // light escapes sideways. Stopping when the unshot light that can still land on a plate is
  // below T of the emitted flux takes no more shots than counting all unshot light, and its
  // absorbed energy is within T x emitted of the converged answer (conservation: what is still
  // unshot and can land is at most that much), for every channel.
  GltfBuilder b;
  const int emit = b.addMaterial({"emit", glm::dvec3(0.5), glm::dvec3(1.0)});
  const int grey = b.addMaterial({"grey", glm::dvec3(0.5)});
  b.addMesh(quadXY("low", {0, 0}, {1, 1}, 0, false, emit));
  b.addMesh(quadXY("high", {0, 0}, {1, 1}, 0.5f, true, grey));
  TestScene s = makeScene(b, 0.1);
  FormFactorSettings fs;
  const double T = 1e-3;
  auto solve = [&](bool absorbable, double tol) {
    auto engine = makeFormFactorEngine(s.patches, fs, s.level.size());
    SolverSettings ss = tight(SolverMethod::Progressive, tol);
    ss.absorbableTolerance = absorbable;
    ss.ambient = false;
    return solveProgressive(s.patches, *engine, {}, ss);
  };
  const Radiosity rule = solve(true, T), full = solve(false, T), exact = solve(false, kTight);
  EXPECT_LE(rule.iterations, full.iterations);
  EXPECT_LE(rule.absorbableUnshot, T);
  EXPECT_GT(rule.finalValue, rule.absorbableUnshot);  // some unshot light would escape
  EXPECT_GT(exact.energy.escaped.x, 0.3 * exact.energy.emitted.x);
  for (int c = 0; c < 3; ++c) {
    EXPECT_LE(exact.energy.absorbed[c] - rule.energy.absorbed[c],
              T * exact.energy.emitted[c] * (1 + 1e-9));
    EXPECT_GE(exact.energy.absorbed[c] - rule.energy.absorbed[c], -1e-12 * exact.energy.emitted[c]);
  }
}

namespace {

std::string cornellPath(const char* file) {
  return std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/cornell/" + file;
}

baker::BakeResult bakeCornell(const char* file, SolverMethod method, double tolerance) {
  BakeSettings b;
  b.level = cornellPath(file);
  b.solver.method = method;
  b.solver.tolerance = tolerance;
  b.lightmap.texelSize = 0.02;  // coarse: the patch solution is what is checked
  return runBakePipeline(b, RunContext{});
}

}  // namespace

// Patches in contact (the closed Cornell box's floor under its blocks, which have no bottoms)
// shoot from their exposed part: before, a hemicube whose centre was under a block sent that
// patch's light into the block's inside, where it was absorbed by back faces (0.36% of all the
// light emitted). Conservation is the truth: in a closed room nothing escapes, and nothing but
// the lamp's own back (facing the ceiling 0.1 mm away) faces a back. Bound: 1e-4 of the emitted
// light, twenty times below what the old placement lost.
TEST(Solvers, ContactPatchesShootFromTheirExposedPart) {
  const BakeResult r = bakeCornell("cornell_box_closed.gltf", SolverMethod::Progressive, 1e-3);
  for (int c = 0; c < 3; ++c)
    EXPECT_LT(r.solution.energy.absorbedBackFaces[c], 1e-4 * r.solution.energy.emitted[c]) << c;
}

// The hierarchical solver's exact links gather B from a source patch's part their receiver
// sees. A floor patch running under a block has B averaged over all of it, the hidden part
// reflecting nothing, so seen from the block's wall (which sees only the exposed part) it must
// shine with E + (B - E) / share. It shone with B: the Cornell blocks came out 0.81% (short)
// and 0.50% (tall) dark against the path tracer, the only nodes below it. Truth: the path
// tracer at its default 0.1% standard error per node. Bound 0.5% per channel: the
// hierarchical solver's own spread elsewhere at the default link tolerance (walls +0.2-0.4%
// against a 32 M-path reference) plus that 0.1%; measured +0.26% and -0.02%.
TEST(Solvers, HierarchicalBlocksSeeTheFloorBesideThemAtItsExposedRadiosity) {
  const BakeResult r = bakeCornell("cornell_box.gltf", SolverMethod::Hierarchical, 1e-4);
  const PathTracer tracer(r.scene.level, 0.99);
  const ReferenceResult ref = tracer.traceNodesOrDefault(0, 1, 0);
  const auto nodes = nodeSolutions(r.scene, r.solution);
  int checked = 0;
  for (size_t n = 0; n < nodes.size(); ++n) {
    const std::string& name = r.scene.level.nodes[n].name;
    if (name != "short_block" && name != "tall_block") continue;
    for (int c = 0; c < 3; ++c) {
      const double truth = ref.nodes[n].radiosity.mean[c];
      EXPECT_NEAR(nodes[n].radiosity[c], truth, 5e-3 * truth) << name << " channel " << c;
    }
    ++checked;
  }
  EXPECT_EQ(checked, 2);
}

// A floor patch wholly under a block (no bottom face: the box stands on the floor) receives
// nothing, so its B is exactly 0 in every solver: the hemicube at its centre sees only the
// block's back faces, and the hierarchical solver's links give it no exposed area. Before the
// exposed share of such a patch was 0 (it stayed 1), the hierarchical solver lit the Cornell
// floor under the blocks up to B = 0.0375 (5% of the floor's; this test failed on patch 57,
// under the tall block).
TEST(Solvers, PatchesWhollyUnderABlockStayDark) {
  for (SolverMethod m :
       {SolverMethod::Progressive, SolverMethod::GaussSeidel, SolverMethod::Hierarchical}) {
    SCOPED_TRACE(toString(m));
    const BakeResult r = bakeCornell("cornell_box.gltf", m, 1e-4);
    const Patches& P = r.scene.patches;
    NodeId floor = 0;
    for (NodeId n = 0; n < r.scene.level.nodes.size(); ++n)
      if (r.scene.level.nodes[n].name == "floor") floor = n;
    int under = 0;
    for (const char* blockName : {"short_block", "tall_block"}) {
      NodeId block = 0;
      for (NodeId n = 0; n < r.scene.level.nodes.size(); ++n)
        if (r.scene.level.nodes[n].name == blockName) block = n;
      // The block's footprint on the floor (y up), from its patches' vertices.
      glm::dvec2 lo(1e300), hi(-1e300);
      for (PatchId p = 0; p < P.size(); ++p)
        if (P.node[p] == block)
          for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q)
            for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
              lo = glm::min(lo, glm::dvec2(P.vertices[v].x, P.vertices[v].z));
              hi = glm::max(hi, glm::dvec2(P.vertices[v].x, P.vertices[v].z));
            }
      // The footprint is a rotated square; a patch inside the disc inscribed in the square of
      // its bounding box's short side over sqrt 2 is surely under it, at any rotation.
      const glm::dvec2 c = 0.5 * (lo + hi);
      const double inner = 0.5 * std::min(hi.x - lo.x, hi.y - lo.y) / std::sqrt(2.0);
      for (PatchId p = 0; p < P.size(); ++p) {
        if (P.node[p] != floor) continue;
        bool inside = true;
        for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q)
          for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v)
            inside =
                inside && glm::length(glm::dvec2(P.vertices[v].x, P.vertices[v].z) - c) < inner;
        if (!inside) continue;
        ++under;
        EXPECT_EQ(r.solution.B[p], glm::dvec3(0.0)) << blockName << ", patch " << p;
      }
    }
    EXPECT_GT(under, 0);
  }
}

// Gauss-Seidel stops when the largest change is `tolerance` of the largest *reflected* light,
// not of the largest B: the Cornell box's lamp (B 109) made the walls (B about 1) stop 10% short
// at 1e-3 before. Truth: the same solve run to 1e-10; every node within 2e-3 relative (the
// tolerance, with a factor of 2 for the slowest-converging node's remaining geometric tail).
TEST(Solvers, GaussSeidelToleranceIsRelativeToReflectedLight) {
  const BakeResult coarse = bakeCornell("cornell_box.gltf", SolverMethod::GaussSeidel, 1e-3);
  const BakeResult tight = bakeCornell("cornell_box.gltf", SolverMethod::GaussSeidel, 1e-10);
  const auto a = nodeSolutions(coarse.scene, coarse.solution),
             b = nodeSolutions(tight.scene, tight.solution);
  for (size_t n = 0; n < a.size(); ++n)
    for (int c = 0; c < 3; ++c)
      if (b[n].radiosity[c] > 0.0) {
        EXPECT_NEAR(a[n].radiosity[c], b[n].radiosity[c], 2e-3 * b[n].radiosity[c])
            << coarse.scene.level.nodes[n].name;
      }
}

// Issue 12: a furnace baked end to end (loader, patches, hemicube rows, the bake's progressive
// solve) is uniform, B = E / (1 - rho) at every patch to 1e-6, up to rho = 0.999, once the shot
// rows are balanced for reciprocity (--balance-rows). The solver tolerance 1e-12 leaves 1e-9
// after the 1 / (1 - rho) = 1000 of the slowest case (measured 2e-13 .. 5e-10). Without the
// balance the raw rows' column sums are not 1 and the furnace is not uniform (measured 2.8% ..
// 6.5% at rho 0.5 .. 0.999; at rho 0.5 the wall patches along the floor and ceiling come out
// 1-3% low and those between them 1-2.5% high: centre-sampled rows misjudge a neighbour across
// a corner): the test asserts that too, so it can fail both ways.
TEST(Solvers, FurnaceBakedWithProgressiveRefinementIsExact) {
  for (double rho : {0.5, 0.9, 0.99, 0.999}) {
    SCOPED_TRACE(rho);
    const std::string path = tempDir() + "/furnace.gltf";
    furnaceRoom(rho, 1.0).write(path);
    const double expected = 1.0 / (1.0 - rho);
    double worst[2] = {0.0, 0.0};
    for (bool balance : {false, true}) {
      BakeSettings b;
      b.level = path;
      b.patch.patchSize = 0.25;
      b.patch.maxReflectance = 0.999;
      b.solver.tolerance = 1e-12;
      b.solver.maxIterations = 100000000;  // rho 0.999: about 3e4 shots per patch
      b.solver.balanceRows = balance;
      b.lightmaps = false;
      // Every wall's first bounce by Lambert's contour integral (exact per point in a convex
      // room, so H0 = E at every sub-point): the default budget leaves the sixth wall to the
      // hemicube rows, and a first bounce half integrated, half rasterised is uniform only to
      // the rows' 3e-3 (measured).
      b.lightmap.texelEmitterBudget = INFINITY;
      const BakeResult r = runBakePipeline(b, RunContext{});
      EXPECT_EQ(r.solution.balance.balanced, balance);
      for (PatchId p = 0; p < r.scene.patches.size(); ++p)
        for (int c = 0; c < 3; ++c)
          worst[balance] =
              std::max(worst[balance], std::abs(r.solution.B[p][c] - expected) / expected);
    }
    EXPECT_LT(worst[1], 1e-6);
    EXPECT_GT(worst[0], 1e-4);
  }
}

// The bake gives patches the lamp's first bounce by the contour integral at sub-points
// (pipeline sampleEmitters), not by its hemicube row. Energy as SPEC.md counts it must hold all
// the same: `emitted` is the lamp's sum A E exactly (1e-12: a sum of the same products), and in
// a closed room nothing escapes but the quadrature's error in the landed direct light (the mean
// of 2 x 2 to 4 x 4 points per patch, and 4 visibility points on the lamp in the floating box's
// penumbra): within 0.5% of what was emitted, measured 0.080% in every channel. The progressive
// tolerance is a share of that emitted flux (the sum of channels), so the bake stops where it is
// asked to: its final unshot fraction is at most the tolerance (measured 1.0e-4 at 1e-4).
//
// The same with error-driven refinement (patch/refine.h), which solves again on patches split
// where the indirect light jumps: the lamp is counted once and nothing is lost either; also
// where refinement finds nothing to split and solves the same patches again at the bake's
// settings (that solve once added the lamp's first bounce a second time: on the Cornell box the
// floor's B doubled and `emitted` was 1.8 times the lamp's flux). With lightmaps the patches take
// their direct light from the texels' sample points (TexelDirect), which must land the same flux.
TEST(Solvers, BakedClosedRoomCountsTheLampsEmissionAndLosesNone) {
  const std::string path = tempDir() + "/litroom.gltf";
  litRoom(true).write(path);
  struct Case {
    int passes;
    double threshold;
    bool lightmaps;
  };
  std::vector<glm::dvec3> unrefinedB[2];  // without and with lightmaps
  for (const Case& k : {Case{0, 0.05, false}, Case{1, 0.05, false}, Case{1, 100.0, false},
                        Case{0, 0.05, true}, Case{1, 100.0, true}}) {
    BakeSettings b;
    b.level = path;
    b.patch.patchSize = 0.1;
    b.lightmaps = k.lightmaps;
    b.lightmap.texelSize = 0.03;
    b.refinement.passes = k.passes;
    b.refinement.threshold = k.threshold;
    const BakeResult r = runBakePipeline(b, RunContext{});
    const RefinementPlan& rp = r.plan.refinement;
    std::printf("refine %d, threshold %g, lightmaps %d: %llu -> %llu patches, %llu cells split\n",
                k.passes, k.threshold, int(k.lightmaps), (unsigned long long)rp.firstPatches,
                (unsigned long long)rp.patches, (unsigned long long)rp.cellsRefined);
    if (k.passes > 0 && k.threshold < 1.0) {
      ASSERT_GT(rp.cellsRefined, 0u);
      EXPECT_GT(rp.patches, rp.firstPatches);
    }
    std::vector<glm::dvec3>& same = unrefinedB[k.lightmaps ? 1 : 0];
    if (k.passes == 0) same = r.solution.B;
    if (k.passes > 0 && k.threshold > 1.0) {
      // Nothing split: the same patches and the same settings as the unrefined bake, so the
      // same answer to rounding (with lightmaps too: the patches are prepared again for the
      // bake's own solve, with the texels' direct light).
      ASSERT_EQ(rp.cellsRefined, 0u);
      ASSERT_EQ(r.solution.B.size(), same.size());
      for (size_t p = 0; p < same.size(); ++p)
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(r.solution.B[p][c], same[p][c], 1e-9 * (1.0 + same[p][c]));
    }
    EXPECT_EQ(rp.patches, r.scene.patches.size());
    const Patches& P = r.scene.patches;
    glm::dvec3 lamp(0.0);
    for (PatchId p = 0; p < P.size(); ++p) lamp += P.area[p] * P.emission[p];
    ASSERT_GT(lamp.x, 0.0);
    ASSERT_FALSE(r.plan.split.texelEmitter.empty());
    const Energy& e = r.solution.energy;
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(e.emitted[c], lamp[c], 1e-12 * lamp[c]);
      EXPECT_NEAR(e.absorbed[c] + e.unshot[c], e.emitted[c], 5e-3 * e.emitted[c]);
      std::printf("channel %d: escaped %.4f%% of emitted, unshot %.2e\n", c,
                  100 * e.escaped[c] / e.emitted[c], e.unshot[c] / e.emitted[c]);
    }
    EXPECT_LE(r.solution.finalValue, b.solver.tolerance);
    std::printf("final unshot fraction %.3g, %llu shots\n", r.solution.finalValue,
                (unsigned long long)r.solution.iterations);
    // The lamp's own B is its emission plus what it reflects of the room's light.
    for (PatchId p = 0; p < P.size(); ++p) {
      if (P.emission[p] == glm::dvec3(0.0)) continue;
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(r.solution.B[p][c], P.emission[p][c] + P.reflectance[p][c] * r.solution.H[p][c],
                    1e-12 * r.solution.B[p][c]);
    }
  }
}

// ---- Hierarchical radiosity (solver/hierarchical.cpp) -------------------------------------

namespace {

SolverSettings hierarchical(double linkTolerance) {
  SolverSettings s = tight(SolverMethod::Hierarchical, 1e-10);
  s.linkTolerance = linkTolerance;
  return s;
}

// The area-weighted mean H over the patches of one node.
glm::dvec3 nodeMeanH(const Patches& P, const Radiosity& r, NodeId node) {
  glm::dvec3 sum(0.0);
  double area = 0.0;
  for (PatchId p = 0; p < P.size(); ++p)
    if (P.node[p] == node) sum += P.area[p] * r.H[p], area += P.area[p];
  return sum / area;
}

}  // namespace

TEST(Hierarchical, ParallelSquaresConvergeToHowell) {
  // An emitting unit square 0.5 over a black one (Howell C-11, F = 0.4152): the receiver's mean
  // H is E F. Links between the two are point transfers (error O(delta^2) of the bound, delta
  // the nodes' size over their distance) or, for pairs too near, the contour integral with
  // rays; the error shrinks with the link tolerance. Measured 0.31% at tolerance 0.02 and
  // 0.039% at 0.001; bars 1% and 0.1% (a receiver gathers several links, each allowed its
  // error, and another patch layout lands them differently), and it must shrink.
  GltfBuilder b;
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.0), glm::dvec3(1.0), 3.0});
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  b.addMesh(quadXY("receiver", {0, 0}, {1, 1}, 0, false, black));
  b.addMesh(quadXY("emitter", {0, 0}, {1, 1}, 0.5f, true, lamp));
  const TestScene s = makeScene(b, 0.1);
  const double exact = 3.0 * ffParallelRectangles(1, 1, 0.5);
  NoOccluder none;
  double last = 1e9;
  for (const auto& [eps, bar] : {std::pair{0.02, 0.01}, std::pair{0.001, 0.001}}) {
    SCOPED_TRACE(eps);
    const Radiosity r = solveHierarchical(s.patches, none, nullptr, {}, hierarchical(eps), 0, 1);
    EXPECT_TRUE(r.converged);
    EXPECT_GT(r.links, 0u);
    const double err = std::abs(nodeMeanH(s.patches, r, 0).x - exact) / exact;
    EXPECT_LT(err, bar);
    EXPECT_LT(err, last);
    last = err;
  }
}

TEST(Hierarchical, FurnaceGivesEOverOneMinusRho) {
  // A closed room where every surface emits E and reflects rho: B = E / (1 - rho) everywhere.
  // Unlike the balanced matrix (exact to 1e-6 above), the links' form factors sum to 1 over a
  // receiver only to the link tolerance, and each bounce repeats the error: the worst patch
  // measured 1.4% / 4.7% (rho 0.5 / 0.9) at link tolerance 0.02, 0.70% / 2.5% at 0.01, 0.16% /
  // 0.57% at 0.005, 0.07% / 0.27% at 0.002: linear in the tolerance, times about 1 / (1 - rho)
  // / 4. Asserted at 0.005: 1% (the 0.9 case's 0.57% with room for another patch layout).
  for (double rho : {0.5, 0.9}) {
    SCOPED_TRACE(rho);
    const TestScene s = makeScene(furnaceRoom(rho, 2.0), 0.25);
    NoOccluder none;  // a convex room: nothing shadows anything
    const Radiosity r = solveHierarchical(s.patches, none, nullptr, {}, hierarchical(0.005), 0, 1);
    const double expected = 2.0 / (1.0 - rho);
    EXPECT_TRUE(r.converged);
    double worst = 0.0;
    for (PatchId p = 0; p < s.patches.size(); ++p)
      for (int c = 0; c < 3; ++c)
        worst = std::max(worst, std::abs(r.B[p][c] - expected) / expected);
    EXPECT_LT(worst, 0.01);
  }
}

TEST(Hierarchical, ThreadCountDoesNotChangeTheAnswer) {
  // Random numbers come from (seed, receiver, source), pairs are split in a fixed order and
  // links joined in task order: one thread and two give the same bits. (It failed while the
  // breadth-first part of the refinement ended at a pair count that grew with the threads.)
  const TestScene s = makeScene(litRoom(), 0.1);
  EmbreeOccluder occ(s.patches, s.level.size());
  const Radiosity one = solveHierarchical(s.patches, occ, nullptr, {}, hierarchical(0.02), 1, 7);
  const Radiosity two = solveHierarchical(s.patches, occ, nullptr, {}, hierarchical(0.02), 2, 7);
  EXPECT_EQ(one.links, two.links);
  for (PatchId p = 0; p < s.patches.size(); ++p) EXPECT_EQ(one.B[p], two.B[p]) << p;
}

TEST(Hierarchical, AgreesWithGaussSeidelOnAShadowedRoom) {
  // The lit room with a floating box (shadows, a cluster of six faces): the hierarchical
  // solver's node B within 2% of Gauss-Seidel's over the balanced hemicube matrix (two
  // independent form-factor methods: rays and contour integrals against rasterised hemicubes at
  // 256 pixels). Measured 0.13-1.4% (hierarchical brighter in every channel); the bar is the
  // furnace test's bound at twice this test's tolerance.
  const TestScene s = makeScene(litRoom(), 0.1);
  Solutions ref = solveBoth(s, 256, 1e-8);
  EmbreeOccluder occ(s.patches, s.level.size());
  const Radiosity hr = solveHierarchical(s.patches, occ, nullptr, {},
                                         hierarchical(SolverSettings().linkTolerance), 0, 1);
  for (NodeId n = 0; n < s.level.nodes.size(); ++n) {
    const glm::dvec3 g = nodeMeanH(s.patches, ref.gaussSeidel, n);
    const glm::dvec3 h = nodeMeanH(s.patches, hr, n);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(h[c], g[c], 0.02 * g[c]) << "node " << n;
  }
}

TEST(Solvers, SampledRowsConserveEnergyAndDoNotDependOnThreads) {
  // Progressive refinement with every row but the lamp's first sampled by rays (threshold share
  // 1): a sampled row sums to the share of its rays that hit a front, so each shot still moves
  // exactly its flux: emitted = absorbed to 1e-6 in the closed lit room, as with hemicube rows
  // (EnergyIsConservedInAClosedRoom), and nothing escapes. Each row's rays come from a
  // counter-based stream keyed by its patch, so one thread and two give the same bits.
  TestScene s = makeScene(litRoom(), 0.1);
  FormFactorSettings fs;
  fs.resolution = 64;
  fs.sampledRowShare = 1.0;
  fs.sampledRowRays = 1024;
  std::vector<Radiosity> sols;
  for (unsigned threads : {1u, 2u}) {
    auto engine = makeFormFactorEngine(s.patches, fs, s.level.size(), threads);
    sols.push_back(
        solveProgressive(s.patches, *engine, {}, tight(SolverMethod::Progressive, 1e-9)));
  }
  const Radiosity& r = sols[0];
  EXPECT_TRUE(r.converged);
  EXPECT_GT(r.sampledRows, s.patches.size() / 2);
  for (int c = 0; c < 3; ++c) {
    EXPECT_GT(r.energy.absorbedBackFaces[c], 0.0);
    EXPECT_NEAR(r.energy.absorbed[c], r.energy.emitted[c], 1e-6 * r.energy.emitted[c]);
    EXPECT_NEAR(r.energy.escaped[c], 0.0, 1e-6 * r.energy.emitted[c]);
  }
  EXPECT_EQ(sols[0].B, sols[1].B);
  EXPECT_EQ(sols[0].sampledRowRays, sols[1].sampledRowRays);
}
