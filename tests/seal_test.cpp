// Sealed levels as they are built (issue 13): closedness by the outside flood fill, leak paths,
// and BSP shadows that agree with Embree on levels no edge count calls closed.
//
// The levels are random rooms of boxes: boxes standing on the floor with no bottom face, boxes
// stacked on boxes, boxes against a wall with no face there, boxes touching boxes, every face cut
// into strips of different row counts (T-junctions everywhere), a lamp lying on the ceiling
// (coplanar overlap). The truth each test uses is independent of the flood: Embree's ray
// casts against the triangles, and where a hole was cut (its square in the wall's plane).
#include "bspray/seal.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "bspray/leakfile.h"
#include "bspray/occluder.h"
#include "common/numeric.h"
#include "ff_util.h"
#include "level/level.h"
#include "light/light.h"

using namespace baker;
using namespace baker::test;

namespace {

using Rng = std::mt19937_64;

double uniform(Rng& rng, double a, double b) {
  return std::uniform_real_distribution<double>(a, b)(rng);
}

// A rectangle o + s U + t V (s, t in [0, 1]), facing cross(U, V) (or the other way with flip),
// cut along U into 1-3 strips and each strip along V into its own 1-3 rows: the corners of one
// strip's rows lie on the next strip's edges (T-junctions).
void addRect(MeshSpec* m, glm::dvec3 o, glm::dvec3 U, glm::dvec3 V, bool flip, Rng& rng,
             bool cut = true) {
  auto cuts = [&](int n) {
    std::vector<double> c{0.0};
    for (int k = 1; k < n; ++k) c.push_back(uniform(rng, 0.15, 0.85));
    c.push_back(1.0);
    std::sort(c.begin(), c.end());
    return c;
  };
  const std::vector<double> su = cuts(cut ? int(rng() % 3) + 1 : 1);
  for (size_t i = 0; i + 1 < su.size(); ++i) {
    const std::vector<double> sv = cuts(cut ? int(rng() % 3) + 1 : 1);
    for (size_t j = 0; j + 1 < sv.size(); ++j) {
      const uint32_t base = uint32_t(m->positions.size());
      for (auto [a, b] : {std::pair{su[i], sv[j]}, std::pair{su[i + 1], sv[j]},
                          std::pair{su[i + 1], sv[j + 1]}, std::pair{su[i], sv[j + 1]}})
        m->positions.push_back(glm::vec3(o + a * U + b * V));
      if (flip)
        m->indices.insert(m->indices.end(), {base, base + 2, base + 1, base, base + 3, base + 2});
      else
        m->indices.insert(m->indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
    }
  }
}

enum Face { kBottom, kTop, kYLo, kYHi, kXLo, kXHi };

// Box [lo, hi] with outward faces (inward when `inward`), leaving out the faces in `omit`.
void addBox(MeshSpec* m, glm::dvec3 lo, glm::dvec3 hi, bool inward, std::vector<Face> omit,
            Rng& rng) {
  const glm::dvec3 d = hi - lo;
  const glm::dvec3 X(d.x, 0, 0), Y(0, d.y, 0), Z(0, 0, d.z);
  const struct {
    Face f;
    glm::dvec3 o, U, V;
  } faces[6] = {{kBottom, lo, Y, X}, {kTop, {lo.x, lo.y, hi.z}, X, Y},
                {kYLo, lo, X, Z},    {kYHi, {lo.x, hi.y, lo.z}, Z, X},
                {kXLo, lo, Z, Y},    {kXHi, {hi.x, lo.y, lo.z}, Y, Z}};
  for (const auto& f : faces)
    if (std::find(omit.begin(), omit.end(), f.f) == omit.end())
      addRect(m, f.o, f.U, f.V, inward, rng);
}

struct Hole {
  double side = 0.0;  // 0: none; else a square in the wall x = 0 centred at (y, z)
  double y = 0.0, z = 0.0;
};

struct BoxLevel {
  GltfBuilder builder;
  glm::dvec3 room{0.0};
  std::vector<std::pair<glm::dvec3, glm::dvec3>> solids;  // every box (solid inside)
  glm::dvec3 light{0.0};
  Hole hole;
};

bool insideAny(const BoxLevel& L, const glm::dvec3& p, double margin) {
  for (const auto& [lo, hi] : L.solids)
    if (glm::all(glm::greaterThan(p, lo - margin)) && glm::all(glm::lessThan(p, hi + margin)))
      return true;
  return false;
}

// Room [0, W] x [0, D] x [0, H], z up; `hole` is cut in the wall x = 0 when its side > 0;
// `crack` > 0 splits the wall x = W in two with a gap that wide (a T-junction on one side).
BoxLevel randomBoxLevel(uint64_t seed, double holeSide = 0.0, double crack = 0.0) {
  Rng rng(seed);
  BoxLevel L;
  L.room = {uniform(rng, 5, 8), uniform(rng, 4, 6), uniform(rng, 2.5, 3.5)};
  const double W = L.room.x, D = L.room.y, H = L.room.z;
  const int wall = L.builder.addMaterial({"wall", {0.6, 0.6, 0.6}});
  const int lamp = L.builder.addMaterial({"lamp", {0.8, 0.8, 0.8}, {1, 1, 1}, 10.0});
  MeshSpec room;
  room.name = "room";
  room.material = wall;
  // Floor, ceiling, walls y = 0, y = D facing in.
  addRect(&room, {0, 0, 0}, {W, 0, 0}, {0, D, 0}, false, rng);
  addRect(&room, {0, 0, H}, {0, D, 0}, {W, 0, 0}, false, rng);
  addRect(&room, {0, 0, 0}, {0, 0, H}, {W, 0, 0}, false, rng);
  addRect(&room, {0, D, 0}, {W, 0, 0}, {0, 0, H}, false, rng);
  // Wall x = 0 (normal +x), with the hole left out: four rectangles around it.
  if (holeSide > 0.0) {
    L.hole = {holeSide, uniform(rng, 0.3 * D, 0.7 * D), uniform(rng, 0.5 * H, 0.8 * H)};
    const double y0 = L.hole.y - holeSide / 2, y1 = L.hole.y + holeSide / 2;
    const double z0 = L.hole.z - holeSide / 2, z1 = L.hole.z + holeSide / 2;
    addRect(&room, {0, 0, 0}, {0, D, 0}, {0, 0, z0}, false, rng);
    addRect(&room, {0, 0, z1}, {0, D, 0}, {0, 0, H - z1}, false, rng);
    addRect(&room, {0, 0, z0}, {0, y0, 0}, {0, 0, z1 - z0}, false, rng, false);
    addRect(&room, {0, y1, z0}, {0, D - y1, 0}, {0, 0, z1 - z0}, false, rng, false);
  } else {
    addRect(&room, {0, 0, 0}, {0, D, 0}, {0, 0, H}, false, rng);
  }
  // Wall x = W (normal -x): whole, or two parts with a crack between them at y = c.
  if (crack > 0.0) {
    const double c = uniform(rng, 0.3 * D, 0.7 * D);
    addRect(&room, {W, 0, 0}, {0, 0, H}, {0, c, 0}, false, rng, false);
    addRect(&room, {W, c + crack, 0}, {0, 0, H}, {0, D - c - crack, 0}, false, rng);
  } else {
    addRect(&room, {W, 0, 0}, {0, 0, H}, {0, D, 0}, false, rng);
  }
  L.builder.addMesh(room);

  MeshSpec boxes;
  boxes.name = "boxes";
  boxes.material = wall;
  auto fits = [&](glm::dvec3 lo, glm::dvec3 hi) {
    for (const auto& [a, b] : L.solids)
      if (lo.x < b.x + 0.05 && a.x < hi.x + 0.05 && lo.y < b.y + 0.05 && a.y < hi.y + 0.05)
        return false;
    return true;
  };
  // Against the wall x = W: no face where it touches; on the floor: no bottom.
  const double dx = uniform(rng, 0.5, 1.0), dy = uniform(rng, 0.6, 1.2);
  const glm::dvec3 wlo(W - dx, uniform(rng, 0.2, D - dy - 0.2), 0.0);
  const glm::dvec3 whi = wlo + glm::dvec3(dx, dy, uniform(rng, 0.6, 1.5));
  addBox(&boxes, wlo, whi, false, {kBottom, kXHi}, rng);
  L.solids.push_back({wlo, whi});
  for (int k = 0, tries = 0; k < 4 && tries < 200; ++tries) {
    const glm::dvec3 s(uniform(rng, 0.4, 1.2), uniform(rng, 0.4, 1.2), uniform(rng, 0.3, 1.2));
    const glm::dvec3 lo(uniform(rng, 0.4, W - s.x - 0.4), uniform(rng, 0.2, D - s.y - 0.2), 0.0);
    if (!fits(lo, lo + s)) continue;
    addBox(&boxes, lo, lo + s, false, {kBottom}, rng);
    L.solids.push_back({lo, lo + s});
    if (k == 0) {  // a box touching this one at x = hi.x, both keeping their faces there
      const glm::dvec3 lo2(lo.x + s.x, lo.y + 0.1 * s.y, 0.0);
      const glm::dvec3 hi2(std::min(lo2.x + 0.5, W - 0.2), lo.y + 0.8 * s.y, 0.6 * s.z);
      addBox(&boxes, lo2, hi2, false, {kBottom}, rng);
      L.solids.push_back({lo2, hi2});
    }
    if (k == 1) {  // a box stacked on this one: no bottom, on the top face
      const glm::dvec3 lo2 = lo + glm::dvec3(0.2 * s.x, 0.2 * s.y, s.z);
      const glm::dvec3 hi2 = lo + glm::dvec3(0.7 * s.x, 0.8 * s.y, s.z + 0.5);
      addBox(&boxes, lo2, hi2, false, {kBottom}, rng);
      L.solids.push_back({lo2, hi2});
    }
    ++k;
  }
  L.builder.addMesh(boxes);
  // A lamp lying on the ceiling (coplanar with it, overlapping it, facing down).
  const glm::dvec3 lampLo(uniform(rng, 1, W - 2), uniform(rng, 1, D - 2), H);
  MeshSpec lampMesh;
  lampMesh.name = "lamp";
  lampMesh.material = lamp;
  addRect(&lampMesh, lampLo, {0, 0.8, 0}, {0.8, 0, 0}, false, rng, false);
  L.builder.addMesh(lampMesh);
  do {
    L.light = {uniform(rng, 0.5, W - 0.5), uniform(rng, 0.5, D - 0.5), uniform(rng, 0.5, H - 0.3)};
  } while (insideAny(L, L.light, 0.1));
  L.builder.addPointLight("bulb", L.light, 5.0);
  return L;
}

std::vector<SealSource> sources(const TestScene& s) {
  std::vector<SealSource> out;
  for (const LightPoint& l : lightPoints(s.level)) out.push_back({"light", l.position, {}});
  for (PatchId p = 0; p < s.patches.size(); ++p)
    if (s.patches.emission[p] != glm::dvec3(0.0))
      out.push_back({"lamp", s.patches.centroid[p], s.patches.normal[p]});
  return out;
}

// Light really gets out along the path: Embree finds nothing between consecutive points (each
// pair bounds one convex cell, which no surface crosses), and it ends outside the level's bounds.
void expectClearPath(const TestScene& s, const LeakPath& leak) {
  const EmbreeOccluder embree(s.patches, s.level.size());
  for (size_t k = 0; k + 1 < leak.path.size(); ++k)
    EXPECT_FALSE(embree.occluded(leak.path[k], leak.path[k + 1]))
        << "leak path segment " << k << " is blocked";
  const glm::dvec3 e = leak.to;
  EXPECT_TRUE(glm::any(glm::lessThan(e, s.level.boundsMin)) ||
              glm::any(glm::greaterThan(e, s.level.boundsMax)));
}

}  // namespace

// Edge counts call none of these closed (open box bottoms, T-junctions); the flood seals every
// one, the blocks are solid, and 100k segments between random points of the room's air agree
// with Embree except where moving the segment by 4 BSP epsilons changes Embree's own answer.
TEST(Seal, RandomBoxLevelsAreSealedAndTheirBspShadowsAreEmbrees) {
  const int kLevels = 8, kSegments = 12500;  // 100k segments in all
  int grazing = 0, disagree = 0, occluded = 0;
  for (int level = 0; level < kLevels; ++level) {
    const BoxLevel L = randomBoxLevel(1000 + level);
    const TestScene s = makeScene(L.builder, 10.0);
    EXPECT_FALSE(checkClosed(s.surfaces).closed) << "level " << level;  // what edges say
    SealedBsp b = buildSealedBsp(s.level, s.surfaces, sources(s));
    ASSERT_TRUE(b.seal.sealed) << "level " << level << ": " << b.seal.describe();
    EXPECT_TRUE(b.seal.exact) << "level " << level << ": " << b.seal.describe();
    EXPECT_FALSE(b.seal.leak);
    for (const auto& [lo, hi] : L.solids)
      EXPECT_TRUE(b.tree.solidAt(0.5 * (lo + hi))) << "level " << level << ": a block is empty";
    EXPECT_FALSE(b.tree.solidAt(L.light));
    EXPECT_TRUE(b.tree.solidAt(glm::dvec3(-0.5, 1.0, 1.0)));  // outside the room
    const EmbreeOccluder embree(s.patches, s.level.size());
    Rng rng(77 + level);
    auto air = [&] {
      for (;;) {
        const glm::dvec3 p(uniform(rng, 0.01, L.room.x - 0.01), uniform(rng, 0.01, L.room.y - 0.01),
                           uniform(rng, 0.01, L.room.z - 0.01));
        if (!insideAny(L, p, 0.01)) return p;
      }
    };
    const double delta = 4.0 * b.tree.epsilon;
    for (int k = 0; k < kSegments; ++k) {
      const glm::dvec3 a = air(), c = air();
      const bool e = embree.occluded(a, c), o = b.tree.occluded(a, c);
      occluded += e;
      const bool graze = grazes(embree, a, c, delta);
      grazing += graze;
      if (o != e && !graze) ++disagree;
    }
  }
  const int N = kLevels * kSegments;
  std::printf("box levels: %d of %d segments occluded, %d within 4 epsilon of an edge\n", occluded,
              N, grazing);
  EXPECT_EQ(disagree, 0);
  EXPECT_GT(occluded, N / 50);  // the blocks do hide things
  EXPECT_LT(grazing, N / 500);
}

// A square hole of side 1e-1 .. 1e-3 of the level's size in the wall x = 0: every level leaks, and
// the path from the light gets out through the hole (one of its points lies in the hole's square
// in the wall's plane, within the weld tolerance).
TEST(Seal, AHoleInAWallLeaksAndThePathPassesThroughIt) {
  for (double relative : {1e-1, 1e-2, 1e-3})
    for (int level = 0; level < 4; ++level) {
      const BoxLevel probe = randomBoxLevel(2000 + level);
      const double side = relative * glm::length(probe.room);
      const BoxLevel L = randomBoxLevel(2000 + level, side);
      const TestScene s = makeScene(L.builder, 10.0);
      const SealedBsp b = buildSealedBsp(s.level, s.surfaces, sources(s));
      ASSERT_TRUE(b.seal.leak) << "hole " << relative << " level " << level;
      const LeakPath& leak = *b.seal.leak;
      ASSERT_GE(leak.path.size(), 3u);
      const double tol = s.surfaces.stats.weldTolerance;
      bool through = false;
      for (const glm::dvec3& p : leak.path)
        through = through ||
                  (std::abs(p.x) <= b.tree.epsilon && std::abs(p.y - L.hole.y) <= side / 2 + tol &&
                   std::abs(p.z - L.hole.z) <= side / 2 + tol);
      EXPECT_TRUE(through) << "hole " << relative << " level " << level << ": "
                           << b.seal.describe();
      EXPECT_LT(leak.to.x, 0.0);  // out on the hole's side of the box around the level
      EXPECT_FALSE(b.seal.sealed);
      expectClearPath(s, leak);
    }
}

// A crack narrower than the weld tolerance (0.3 of it) between the two parts of a wall, one of
// them cut into strips (so the crack's sides do not weld vertex to vertex): closed.
TEST(Seal, ACrackBelowTheWeldToleranceIsClosed) {
  for (int level = 0; level < 4; ++level) {
    const double weld =
        makeScene(randomBoxLevel(3000 + level).builder, 10.0).surfaces.stats.weldTolerance;
    const BoxLevel L = randomBoxLevel(3000 + level, 0.0, 0.3 * weld);
    const TestScene s = makeScene(L.builder, 10.0);
    const SealedBsp b = buildSealedBsp(s.level, s.surfaces, sources(s));
    EXPECT_TRUE(b.seal.sealed) << "level " << level << ": " << b.seal.describe();
    // And ten times the weld tolerance is an opening.
    const BoxLevel wide = randomBoxLevel(3000 + level, 0.0, 10.0 * weld);
    const TestScene w = makeScene(wide.builder, 10.0);
    EXPECT_TRUE(buildSealedBsp(w.level, w.surfaces, sources(w)).seal.leak) << "level " << level;
  }
}

// A zero-thickness panel in a sealed room: sealed, but the BSP cannot block rays through it, so
// it is not exact (and says where).
TEST(Seal, AZeroThicknessPanelIsSealedButNotExact) {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {4, 3, 2.5f}, -1));
  b.addMesh(quadXY("panel", {1, 1}, {2, 2}, 1.0f, false, -1));
  b.addPointLight("bulb", {3, 2, 2}, 1.0);
  const TestScene s = makeScene(b, 10.0);
  const SealedBsp sb = buildSealedBsp(s.level, s.surfaces, sources(s));
  EXPECT_TRUE(sb.seal.sealed) << sb.seal.describe();
  EXPECT_FALSE(sb.seal.exact);
  ASSERT_TRUE(sb.seal.thinSurfaceAt);
  EXPECT_NEAR(sb.seal.thinSurfaceAt->z, 1.0, 1e-6);
}

// The leak files: leak.pts has one "x y z" a line, the path's points in order; leak.gltf loads in
// tinygltf without error or warning: one LINE_STRIP of the path's points, placed by its node.
TEST(Seal, LeakFilesParse) {
  const BoxLevel L = randomBoxLevel(4000, 0.3);
  const TestScene s = makeScene(L.builder, 10.0);
  const SealedBsp b = buildSealedBsp(s.level, s.surfaces, sources(s));
  ASSERT_TRUE(b.seal.leak);
  const std::string dir = tempDir();
  const std::vector<std::string> names = writeLeakFiles(*b.seal.leak, dir);
  ASSERT_EQ(names.size(), 2u);
  std::ifstream pts(dir + "/leak.pts");
  std::string line;
  size_t k = 0;
  while (std::getline(pts, line)) {
    std::istringstream in(line);
    glm::dvec3 p;
    std::string rest;
    ASSERT_TRUE(in >> p.x >> p.y >> p.z) << line;
    EXPECT_FALSE(in >> rest) << line;
    ASSERT_LT(k, b.seal.leak->path.size());
    EXPECT_LT(glm::length(p - b.seal.leak->path[k]), 1e-6 * glm::length(L.room));
    ++k;
  }
  EXPECT_EQ(k, b.seal.leak->path.size());
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadASCIIFromFile(&m, &err, &warn, dir + "/leak.gltf")) << err;
  EXPECT_TRUE(err.empty() && warn.empty()) << err << warn;
  ASSERT_EQ(m.meshes.size(), 1u);
  ASSERT_EQ(m.meshes[0].primitives.size(), 1u);
  EXPECT_EQ(m.meshes[0].primitives[0].mode, TINYGLTF_MODE_LINE_STRIP);
  const tinygltf::Accessor& a =
      m.accessors[size_t(m.meshes[0].primitives[0].attributes["POSITION"])];
  EXPECT_EQ(a.count, b.seal.leak->path.size());
  ASSERT_EQ(m.nodes.size(), 1u);
  ASSERT_EQ(m.nodes[0].translation.size(), 3u);
  EXPECT_NEAR(m.nodes[0].translation[0], b.seal.leak->path[0].x, 1e-9);
}

// Pandora is open in places (issue 13): the flood finds a leak, and the path it reports is a real
// way out (every segment clear to Embree, ending outside the bounds).
TEST(Seal, PandoraLeaksThroughARealOpening) {
  const TestScene s = loadScene(
      std::string(std::getenv("BAKER_SHARED_DIR")) + "/data/interior/pandora-emissive.glb", 1e9);
  const SealedBsp b = buildSealedBsp(s.level, s.surfaces, sources(s));
  ASSERT_TRUE(b.seal.leak) << b.seal.describe();
  std::printf("pandora: %s\n", b.seal.describe().c_str());
  expectClearPath(s, *b.seal.leak);
}
// The level shipped for this (data/blocks, scripts/make_blocks.py): touching boxes, T-junctions
// everywhere, open box bottoms. Edge counts call it open; the flood seals it, exactly.
TEST(Seal, ShippedBlocksLevelIsSealedAndExact) {
  const TestScene s =
      loadScene(std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/blocks/blocks.gltf", 10.0);
  EXPECT_GT(s.surfaces.stats.boundaryEdges, 100u);
  const SealedBsp b = buildSealedBsp(s.level, s.surfaces, sources(s));
  EXPECT_TRUE(b.seal.sealed) << b.seal.describe();
  EXPECT_TRUE(b.seal.exact) << b.seal.describe();
  EXPECT_EQ(b.seal.emptyRegions, 1u);  // the workshop and the store, joined by the doorway
}
