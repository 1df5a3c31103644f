// Quake .map levels (issue 14): syntax errors with their line, brush polygons, the CSG of faces,
// the outside fill, WAD2 textures, and id's own maps sealed. Truth: exact areas of axis-aligned
// boxes (integer coordinates, so areas are exact in double), counts read off the files, and the
// seal flood's independent check (Embree along a leak path, tests/seal_test.cpp).
#include "level/quake_map.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <fstream>
#include <random>

#include "bspray/bsp.h"
#include "bspray/occluder.h"
#include "bspray/seal.h"
#include "common/error.h"
#include "ff_util.h"
#include "level/solid_index.h"
#include "level/wad.h"
#include "light/light.h"
#include "pipeline/pipeline.h"
#include "plan/plan.h"
#include "surface/surface.h"

using namespace baker;
using namespace baker::test;

namespace {

// An axis-aligned brush [lo, hi] in the standard format, each plane from three integer points
// wound so that (p0 - p1) x (p2 - p1) points out.
std::string box(glm::ivec3 lo, glm::ivec3 hi, const std::string& tex = "wall") {
  auto pt = [](int x, int y, int z) { return fmt::format("( {} {} {} )", x, y, z); };
  const int x0 = lo.x, y0 = lo.y, z0 = lo.z, x1 = hi.x, y1 = hi.y, z1 = hi.z;
  std::string s = "{\n";
  auto face = [&](const std::string& a, const std::string& b, const std::string& c) {
    s += a + " " + b + " " + c + " " + tex + " 0 0 0 1 1\n";
  };
  face(pt(x0, y1, z1), pt(x0, y0, z1), pt(x0, y0, z0));  // -x
  face(pt(x1, y0, z1), pt(x1, y1, z1), pt(x1, y1, z0));  // +x
  face(pt(x0, y0, z1), pt(x1, y0, z1), pt(x1, y0, z0));  // -y
  face(pt(x1, y1, z1), pt(x0, y1, z1), pt(x0, y1, z0));  // +y
  face(pt(x1, y1, z0), pt(x0, y1, z0), pt(x0, y0, z0));  // -z
  face(pt(x0, y0, z1), pt(x0, y1, z1), pt(x1, y1, z1));  // +z
  return s + "}\n";
}

std::string world(const std::string& brushes, const std::string& entities = "") {
  return "{\n\"classname\" \"worldspawn\"\n" + brushes + "}\n" + entities;
}

std::string light(glm::ivec3 o, int value = 300) {
  return fmt::format("{{\n\"classname\" \"light\"\n\"origin\" \"{} {} {}\"\n\"light\" \"{}\"\n}}\n",
                     o.x, o.y, o.z, value);
}

Level load(const std::string& text) {
  return loadQuakeMapFromMemory("t.map", text, "/nonexistent");
}

double totalArea(const Level& L) {
  double a = 0.0;
  for (size_t t = 0; t < L.triangleCount(); ++t)
    a += 0.5 * glm::length(glm::cross(L.cornerPosition[3 * t + 1] - L.cornerPosition[3 * t],
                                      L.cornerPosition[3 * t + 2] - L.cornerPosition[3 * t]));
  return a;
}

void expectError(const std::string& text, const std::string& needle) {
  try {
    load(text);
    ADD_FAILURE() << "no error for: " << needle;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

// Six wall brushes, 16 thick, around an inner room [0, 256] x [0, 192] x [0, 128].
std::string hollowRoom(bool hole = false) {
  std::string b = box({-16, -16, -16}, {272, 208, 0}) + box({-16, -16, 128}, {272, 208, 144}) +
                  box({-16, -16, 0}, {0, 208, 128}) + box({256, -16, 0}, {272, 208, 128}) +
                  box({0, 192, 0}, {256, 208, 128});
  if (hole)  // the wall y = 0 with a 32 x 32 window at x 112..144, z 48..80
    b += box({0, -16, 0}, {112, 0, 128}) + box({144, -16, 0}, {256, 0, 128}) +
         box({112, -16, 0}, {144, 0, 48}) + box({112, -16, 80}, {144, 0, 128});
  else
    b += box({0, -16, 0}, {256, 0, 128});
  return world(b, light({128, 96, 64}));
}

}  // namespace

TEST(QuakeMap, SyntaxErrorsNameTheLine) {
  const std::string good = world(box({0, 0, 0}, {64, 64, 64}));
  EXPECT_NO_THROW(load(good));
  expectError("{\n\"classname\" \"worldspawn\"\n" + box({0, 0, 0}, {64, 64, 64}), "never closed");
  expectError("{\n\"classname\" \"worldspawn\"\n{\n( 0 0 0 ) ( 1 0 0 ) ( 0 1 0 ) w 0 0 0 1 1\n",
              "line 3: this brush's '{' is never closed");
  expectError(world("{\n( 0 0 0 ) ( 1 0 0 ) ( 0 1 0 ) w 0 0 0 1 1\n}\n"), "distinct planes");
  // Six planes that enclose nothing: x <= 0 and x >= 64 (a box's +x face put at 0 and its -x
  // face at 64).
  std::string empty = box({64, 0, 0}, {0, 64, 64});
  expectError(world(empty), "enclose no volume");
  std::string bad = good;
  bad.replace(bad.find("( 0 64 64 )"), 11, "( 0 6x4 64 )");
  expectError(bad, "is not a number: '6x4'");
  expectError("{\n\"classname\" \"worldspawn\n}\n", "not closed");
  expectError("{\n\"classname\" \"info_null\"\n}\n", "not worldspawn");
  expectError("", "holds no entity");
  expectError(
      world(box({0, 0, 0}, {64, 64, 64})) + "{\n\"classname\" \"light\"\n\"origin\" \"1 2\"\n}\n",
      "is not three numbers");
  expectError(world("{\nbrushDef\n{\n}\n}\n"), "Quake 3");
  // A WAD named with --wad must exist; one named by the map that is missing is a warning.
  EXPECT_THROW(loadQuakeMapFromMemory("t.map", good, "/nonexistent", MapOptions{{"/no/such.wad"}}),
               InputError);
  const Level noWad = load(world(box({0, 0, 0}, {64, 64, 64}))
                               .insert(std::string("{\n\"classname\" \"worldspawn\"\n").size(),
                                       "\"wad\" \"gfx/none.wad\"\n"));
  ASSERT_FALSE(noWad.warnings.empty());
  EXPECT_NE(noWad.warnings[0].find("none.wad does not exist"), std::string::npos);
}

TEST(QuakeMap, ABrushIsItsSixFacesFacingOut) {
  const Level L = load(world(box({0, 0, 0}, {64, 32, 16})));
  ASSERT_EQ(L.triangleCount(), 12u);
  EXPECT_DOUBLE_EQ(totalArea(L), 2.0 * (64 * 32 + 64 * 16 + 32 * 16));
  // Every triangle faces away from the centre (Quake (32, 16, 8) is the Level's (32, 8, -16)).
  const glm::dvec3 centre(32, 8, -16);
  for (size_t t = 0; t < L.triangleCount(); ++t) {
    const glm::dvec3 a = L.cornerPosition[3 * t], b = L.cornerPosition[3 * t + 1],
                     c = L.cornerPosition[3 * t + 2];
    EXPECT_GT(glm::dot(glm::cross(b - a, c - a), (a + b + c) / 3.0 - centre), 0.0);
  }
  // Quake z up is the Level's y up; Quake y is the Level's -z.
  EXPECT_DOUBLE_EQ(L.boundsMax.y, 16.0);
  EXPECT_DOUBLE_EQ(L.boundsMin.z, -32.0);
  EXPECT_EQ(L.stats.mapBrushes, 1u);
  EXPECT_EQ(L.stats.mapFaces, 6u);
}

TEST(QuakeMap, Valve220FacesGiveTheSameBrush) {
  std::string v = world(box({0, 0, 0}, {64, 32, 16}));
  for (size_t at = v.find(" wall 0 0 0 1 1"); at != std::string::npos;
       at = v.find(" wall 0 0 0 1 1", at + 1))
    v.replace(at, 15, " wall [ 1 0 0 0 ] [ 0 -1 0 0 ] 0 1 1");
  const Level L = load(v);
  EXPECT_EQ(L.triangleCount(), 12u);
  EXPECT_DOUBLE_EQ(totalArea(L), 2.0 * (64 * 32 + 64 * 16 + 32 * 16));
}

TEST(QuakeMap, TouchingAndOverlappingBrushesLeaveNoInnerFaces) {
  // Two cubes touching at x = 64: the two faces there are hidden; 10 faces of 64^2 remain.
  const Level touching = load(world(box({0, 0, 0}, {64, 64, 64}) + box({64, 0, 0}, {128, 64, 64})));
  EXPECT_DOUBLE_EQ(totalArea(touching), 10.0 * 64 * 64);
  // Overlapping by half, sharing the top, bottom and side planes: the union's surface, coplanar
  // faces kept once: a 96 x 64 x 64 box.
  const Level overlap = load(world(box({0, 0, 0}, {64, 64, 64}) + box({32, 0, 0}, {96, 64, 64})));
  EXPECT_NEAR(totalArea(overlap), 2.0 * (96 * 64 + 96 * 64 + 64 * 64), 1e-6);
  // A small brush inside a big one leaves nothing of itself.
  const Level inside = load(world(box({0, 0, 0}, {64, 64, 64}) + box({16, 16, 16}, {32, 32, 32})));
  EXPECT_DOUBLE_EQ(totalArea(inside), 6.0 * 64 * 64);
  // Clip and trigger volumes are never drawn and hide nothing.
  const Level clip =
      load(world(box({0, 0, 0}, {64, 64, 64}) + box({32, 0, 0}, {96, 64, 64}, "clip")));
  EXPECT_DOUBLE_EQ(totalArea(clip), 6.0 * 64 * 64);
  EXPECT_EQ(clip.stats.mapSkippedBrushes, 1u);
  const Level trigger =
      load(world(box({0, 0, 0}, {64, 64, 64})) + "{\n\"classname\" \"trigger_once\"\n" +
           box({32, 0, 0}, {96, 64, 64}, "wall") + "}\n");
  EXPECT_DOUBLE_EQ(totalArea(trigger), 6.0 * 64 * 64);
}

// The outside fill: a sealed hollow room keeps exactly its inner faces (the walls' other faces
// only the void sees); with a window, it leaks through the window and keeps everything.
TEST(QuakeMap, OutsideFillKeepsTheRoomAndAWindowLeaks) {
  const std::string dir = tempDir();
  for (bool hole : {false, true}) {
    const std::string path = dir + (hole ? "/window.map" : "/room.map");
    std::ofstream(path) << hollowRoom(hole);
    const Scene s = prepareScene(path, PatchSettings{});
    if (!hole) {
      EXPECT_DOUBLE_EQ(totalArea(s.level), 2.0 * (256 * 192 + 256 * 128 + 192 * 128));
      EXPECT_GT(s.level.stats.mapOutsideTriangles, 0u);
    } else {
      bool warned = false;
      for (const std::string& w : s.warnings) warned |= w.find("leaks") != std::string::npos;
      EXPECT_TRUE(warned);
      EXPECT_EQ(s.level.stats.mapOutsideTriangles, 0u);
      const BakePlan plan = makePlan(s, PlanOptions{});
      ASSERT_TRUE(plan.seal.result.leak);
      bool throughWindow = false;  // a path point in the window's square (y = 0 in Quake)
      for (const glm::dvec3& p : plan.seal.result.leak->path)
        throughWindow |= std::abs(p.z) < 1e-6 && p.x >= 112 && p.x <= 144 && p.y >= 48 && p.y <= 80;
      EXPECT_TRUE(throughWindow);
    }
  }
}

TEST(QuakeMap, Wad2TexturesAndAPalette) {
  const std::string shared = std::getenv("BAKER_SHARED_DIR");
  const std::vector<WadTexture> t = readWad2(shared + "/data/quake-id/gfx/start.wad");
  EXPECT_EQ(t.size(), 73u);  // the directory's count: every lump is a miptex
  for (const WadTexture& x : t) EXPECT_EQ(x.pixels.size(), size_t(x.width) * x.height) << x.name;
  // A palette whose entry i is grey i / 255: the average is the mean of the decoded indices.
  const std::string dir = tempDir();
  std::string pal;
  for (int i = 0; i < 256; ++i) pal += std::string(3, char(i));
  std::ofstream(dir + "/palette.lmp", std::ios::binary) << pal;
  const std::vector<glm::dvec3> p = readPalette(dir + "/palette.lmp");
  EXPECT_DOUBLE_EQ(p[255].x, 1.0);
  EXPECT_NEAR(p[128].x, 0.2158605, 1e-6);  // sRGB 128/255 decoded (IEC 61966-2-1)
  double mean = 0.0;
  for (uint8_t i : t[0].pixels) mean += p[i].x;
  mean /= double(t[0].pixels.size());
  EXPECT_NEAR(averageColour(t[0], p).x, mean, 1e-12);
  std::ofstream(dir + "/short.lmp", std::ios::binary) << "abc";
  EXPECT_THROW(readPalette(dir + "/short.lmp"), InputError);
  std::ofstream(dir + "/bad.wad", std::ios::binary) << "WAD2\x05\0\0\0\xff\xff\0\0";
  EXPECT_THROW(readWad2(dir + "/bad.wad"), InputError);
}

// id's maps: every brush and light entity read (counted here from the text: blocks opened at
// brace depth 2, and classnames starting "light"), both sealed. The data README's 1,659 and
// 1,626 are all brace blocks, entities included (1,274 + 385 and 1,257 + 369).
TEST(QuakeMap, IdMapsAreReadAndSealed) {
  const std::string shared = std::getenv("BAKER_SHARED_DIR");
  for (const char* file : {"start.map", "e1m1.map"}) {
    const std::string path = shared + "/data/quake-id/" + file;
    std::ifstream in(path);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    uint64_t brushes = 0;
    int depth = 0;
    for (char ch : text) {  // the id maps have no braces inside strings or comments
      if (ch == '{' && ++depth == 2) ++brushes;
      if (ch == '}') --depth;
    }
    size_t lights = 0;
    for (size_t at = text.find("\"classname\""); at != std::string::npos;
         at = text.find("\"classname\"", at + 1)) {
      const size_t q = text.find('"', at + 11);
      lights += text.compare(q, 6, "\"light") == 0;
    }
    const Scene s = prepareScene(path, PatchSettings{});
    EXPECT_EQ(s.level.stats.mapBrushes, brushes) << file;
    EXPECT_EQ(s.level.stats.mapLightEntities, lights) << file;
    EXPECT_GT(s.level.stats.mapOutsideTriangles, 0u) << file;
    ASSERT_EQ(s.level.cameras.size(), 1u) << file;
    const BakePlan plan = makePlan(s, PlanOptions{});
    EXPECT_TRUE(plan.seal.sealed()) << file << ": " << plan.seal.reason;
    // Every id light is delay 0 (linear): the plan says they end at a distance (ericw's
    // culling by distance: no ray beyond it).
    bool culling = false;
    for (const std::string& e : plan.effects)
      culling |= e.find(fmt::format("{} of them end at a distance", lights)) != std::string::npos;
    EXPECT_TRUE(culling) << file;
    EXPECT_FALSE(plan.seal.result.leak) << file;
  }
}

// BSP shadows on id's maps equal Embree's: 20k segments per map from points 1 unit in front of
// random surface points (kept only outside every solid brush, the map's own statement of what
// is solid) to random light entities. Disagreements are allowed only where Embree's own answer
// changes when the segment moves by 4 BSP epsilons (grazing an edge), counted.
TEST(QuakeMap, BspShadowsEqualEmbreesOnIdMaps) {
  const std::string shared = std::getenv("BAKER_SHARED_DIR");
  for (const char* file : {"start.map", "e1m1.map"}) {
    const Scene s = prepareScene(shared + "/data/quake-id/" + file, PatchSettings{});
    PlanOptions o;
    BakePlan plan = makePlan(s, o);
    ASSERT_TRUE(plan.seal.bspExact()) << file << ": " << plan.seal.reason;
    const SolidBsp& bsp = *plan.bsp;
    const EmbreeOccluder embree(s.patches, s.level.size());
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    int tested = 0, disagree = 0, grazing = 0, occluded = 0;
    const double delta = 4.0 * bsp.epsilon;
    while (tested < 20000) {
      const size_t t = rng() % s.level.triangleCount();
      double a = u01(rng), b = u01(rng);
      if (a + b > 1) a = 1 - a, b = 1 - b;
      const glm::dvec3 p0 = s.level.cornerPosition[3 * t], p1 = s.level.cornerPosition[3 * t + 1],
                       p2 = s.level.cornerPosition[3 * t + 2];
      const glm::dvec3 n = glm::normalize(glm::cross(p1 - p0, p2 - p0));
      const glm::dvec3 x = p0 + a * (p1 - p0) + b * (p2 - p0) + 1.0 * n;
      bool inSolid = false;
      for (const ConvexVolume& v : s.level.solids) inSolid = inSolid || v.contains(x);
      if (inSolid) continue;
      const glm::dvec3 y = s.level.lights[rng() % s.level.lights.size()].position;
      ++tested;
      const bool e = embree.occluded(x, y), o2 = bsp.occluded(x, y);
      occluded += e;
      const bool graze = grazes(embree, x, y, delta);
      grazing += graze;
      disagree += (e != o2 && !graze);
    }
    std::printf("%s: %d of %d occluded, %d grazing, %d disagree\n", file, occluded, tested, grazing,
                disagree);
    EXPECT_EQ(disagree, 0) << file;
    EXPECT_LT(grazing, tested / 100) << file;
  }
}

// A spotlight aimed at an info_null 256 units below it, `angle` 60: the lit disc on the floor
// has radius 256 tan 30 = 147.80 (the cone's geometry, exact); inside it the value is the
// linear falloff times the angle factor, on the axis light - d (ericw-tools' delay 0 with
// _anglescale 0.5 and cos 1).
TEST(QuakeMap, SpotlightConeFromItsTarget) {
  const Level L = load(world(box({-512, -512, -16}, {512, 512, 0})) +
                       "{\n\"classname\" \"light\"\n\"origin\" \"0 0 256\"\n\"light\" \"400\"\n"
                       "\"angle\" \"60\"\n\"target\" \"spot1\"\n}\n"
                       "{\n\"classname\" \"info_null\"\n\"origin\" \"0 0 0\"\n"
                       "\"targetname\" \"spot1\"\n}\n");
  ASSERT_EQ(L.lights.size(), 1u);
  const PunctualLight& l = L.lights[0];
  EXPECT_EQ(l.type, LightType::Spot);
  EXPECT_NEAR(l.direction.y, -1.0, 1e-12);  // Quake -z is the Level's -y
  const glm::dvec3 up(0, 1, 0);
  glm::dvec3 dir;
  double dist;
  EXPECT_NEAR(punctualIrradiance(l, {0, 0, 0}, up, &dir, &dist).x, 400.0 - 256.0, 1e-9);
  const double edge = 256.0 * std::tan(30.0 * M_PI / 180.0);
  EXPECT_GT(punctualIrradiance(l, {edge - 0.5, 0, 0}, up, &dir, &dist).x, 0.0);
  EXPECT_EQ(punctualIrradiance(l, {edge + 0.5, 0, 0}, up, &dir, &dist).x, 0.0);
  EXPECT_EQ(punctualIrradiance(l, {0, 0, edge + 0.5}, up, &dir, &dist).x, 0.0);
}

// baked.glb of a map is in metres: one root node scales Quake units by 0.0254, and the asset
// says so.
TEST(QuakeMap, BakedGlbIsScaledToMetres) {
  const std::string dir = tempDir();
  std::ofstream(dir + "/room.map") << hollowRoom();
  const Scene s = prepareScene(dir + "/room.map", PatchSettings{});
  EXPECT_DOUBLE_EQ(s.level.metresPerUnit, 0.0254);
  BakeSettings b;
  b.level = dir + "/room.map";
  b.output.outDir = dir + "/out";
  b.lightmap.texelSize = 16.0;
  runBakePipeline(b, RunContext{});
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, dir + "/out/baked.glb")) << err;
  const tinygltf::Node* root = nullptr;
  for (int n : m.scenes[0].nodes) root = &m.nodes[size_t(n)];
  ASSERT_EQ(m.scenes[0].nodes.size(), 1u);
  ASSERT_EQ(root->scale.size(), 3u);
  EXPECT_DOUBLE_EQ(root->scale[0], 0.0254);
  EXPECT_FALSE(root->children.empty());
}

// The map fuzzer's first find (tests/data/deep_bsp.map): a brush soup whose solid BSP is deep
// enough that the recursive builder overflowed the call stack under AddressSanitizer. It now
// loads and floods, or is refused with an InputError or ComputeError; nothing else.
TEST(QuakeMap, FuzzedDeepTreeDoesNotOverflowTheStack) {
  const std::string path =
      std::string(std::getenv("BAKER_SOURCE_DIR")) + "/tests/data/deep_bsp.map";
  try {
    const Scene s = prepareScene(path, PatchSettings{});
    const BakePlan plan = makePlan(s, PlanOptions{});
    EXPECT_TRUE(plan.seal.checked || plan.shadows.method == ShadowMethod::None);
  } catch (const InputError&) {
  } catch (const ComputeError&) {
  }
}

// --- light as ericw-tools' `light` computes it ------------------------------------------------
//
// The unit mapping (docs/quake.md): a map's irradiance H is in ericw-tools' light units, the
// value its `light` sums at a luxel. Its Q1 lightmap stores min(255, 0.5 H) (-rangescale 0.5,
// gamma 1), its HDR lightmap H / 255. ericw's lightmaps are direct light only unless _bounce is
// on (none of the maps below turns it on), so each check below takes baker's direct light at the
// test's point, through the same sources and shadow rays the texels use.

namespace {

glm::dvec3 quakeToLevel(glm::dvec3 q) { return {q.x, q.z, -q.y}; }

std::string ericwMap(const std::string& file) {
  return std::string(std::getenv("BAKER_SHARED_DIR")) + "/data/quake-ericw/" + file;
}

// The surface of `s` whose plane holds x (level axes) with normal n, and whose triangles
// contain it; kInvalidId when none does.
SurfaceId surfaceAt(const Scene& s, const glm::dvec3& x, const glm::dvec3& n) {
  for (SurfaceId sid = 0; sid < s.surfaces.surfaces.size(); ++sid) {
    const Surface& f = s.surfaces.surfaces[sid];
    if (glm::dot(f.normal, n) < 0.999 || std::abs(glm::dot(f.normal, x) - f.offset) > 1e-6)
      continue;
    if (s.surfaces.contains(s.level, sid, f.toPlane(x), 1e-9)) return sid;
  }
  return kInvalidId;
}

// Direct light at a point of a map (Quake coordinates and normal) with the bake's own plan,
// occluder and sources; lights with a light style are left out when `staticOnly` (ericw's
// style-0 lightmap). Also gives the emission of the surface there.
glm::dvec3 directLightAt(const std::string& path, glm::dvec3 point, glm::dvec3 normal,
                         bool staticOnly, glm::dvec3* emission = nullptr) {
  Scene s = prepareScene(path, PatchSettings{});
  if (staticOnly)
    std::erase_if(s.level.lights, [](const PunctualLight& l) { return l.style != 0; });
  PlanOptions o;
  o.simulateAll = true;  // every emitter lit per texel: the sources a texel sums, all of them
  BakePlan plan = makePlan(s, o);
  const std::unique_ptr<Occluder> occ = makeOccluder(&plan, &s, o);
  const glm::dvec3 x = quakeToLevel(point), n = quakeToLevel(normal);
  const SurfaceId sid = surfaceAt(s, x, n);
  EXPECT_NE(sid, kInvalidId) << "no surface at the test point";
  if (sid == kInvalidId) return glm::dvec3(NAN);
  if (emission) *emission = s.level.materials[s.surfaces.surfaces[sid].material].emission;
  const LightSources lights = makeLightSources(s.level, s.surfaces, s.patches, plan.split,
                                               SourceRegions{}, o.emitterPoints);
  Receiver receiver;
  selectForSurface(lights, sid, &receiver);
  ShadowRays rays{*occ, 2.0 * s.level.size() + 1.0};
  LightScratch scratch;
  glm::dvec3 H(0.0);
  addDirectIrradiance(lights, receiver, x, n, rays, scratch, &H);
  return H;
}

// ericw's Q1 luxel byte for a light value (rangescale 0.5, brightest channel clamped to 255 with
// the hue kept, rounded).
glm::ivec3 ericwLuxel(glm::dvec3 v) {
  v *= 0.5;
  const double top = std::max({v.x, v.y, v.z});
  if (top > 255.0) v *= 255.0 / top;
  return glm::ivec3(glm::round(v));
}

}  // namespace

// ericw-tools test_ltface.cc "lightBlack": q1_light_black.map's only light is a spotlight (light
// 1000, angle 30) aimed away from the wall at x = 1056; the luxel at (1056, 1300, 972) facing -x
// is black. Exact: the point is outside the cone.
TEST(EricwLuxels, LightBlackSpotlightLeavesTheWallBlack) {
  const glm::dvec3 H =
      directLightAt(ericwMap("q1_light_black.map"), {1056, 1300, 972}, {-1, 0, 0}, true);
  EXPECT_EQ(ericwLuxel(H), glm::ivec3(0));
  EXPECT_EQ(H, glm::dvec3(0.0));
}

// ericw-tools test_ltface.cc "hdr": q1_hdrtest.map, the floor at (0, 0, 48): black in the 8-bit
// lightmap, (0.00215912, 0.0018692, 0.00126648) in the HDR one (the style-5 light is in another
// lightmap). Tolerance 1%: ericw checks its E5BGR9 output to 1e-5 absolute; those values are
// whole multiples of that format's step here (2^-17 = 7.63e-6, 0.35% of red), and its luxel is
// the nearest sample of its own 16-unit grid, not our exact point. Our value at the point is
// 0.58%, 0.69%, 0.59% above theirs (an inverse-square light 412 units away, an 8-unit
// height difference: a few tenths of a unit of sample position, or one quantisation step).
TEST(EricwLuxels, HdrTestFloorMatchesTheHdrLightmap) {
  const glm::dvec3 H = directLightAt(ericwMap("q1_hdrtest.map"), {0, 0, 48}, {0, 0, 1}, true);
  const glm::dvec3 expected(0.00215912, 0.0018692, 0.00126648);
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(H[c] / 255.0, expected[c], 0.01 * expected[c]) << c << ": " << H[c] / 255.0;
  EXPECT_EQ(ericwLuxel(H), glm::ivec3(0));
}

// ericw-tools test_ltface.cc "surface lights minlight": the faces of q1_surflight_minlight.map's
// surface light (texture "light", light 100, _color 255 127.5 0) read 50-75, 25-35, 0: a
// surface light's own face is lit to its light value (its "minlight"), halved by rangescale.
// Ours: the face's exitance (100, 50, 0) plus the direct light arriving there. The second half
// of that test (the same on a liquid face) is not reproduced: liquids are not baked here.
TEST(EricwLuxels, SurfaceLightFaceIsLitToItsValue) {
  glm::dvec3 E(0.0);
  const glm::dvec3 H = directLightAt(ericwMap("q1_surflight_minlight.map"), {-3264, -1664, -560},
                                     {-1, 0, 0}, true, &E);
  EXPECT_EQ(E, glm::dvec3(100, 50, 0));
  const glm::ivec3 v = ericwLuxel(E + H);
  EXPECT_GE(v.x, 50);
  EXPECT_LE(v.x, 75);
  EXPECT_GE(v.y, 25);
  EXPECT_LE(v.y, 35);
  EXPECT_EQ(v.z, 0);
}

namespace {

// The hollow room of hollowRoom() with its ceiling (z 128..144) split: `sky` over x 96..160,
// y 64..128 (a 64 x 64 skylight), wall elsewhere; worldspawn keys added.
std::string skylightRoom(const std::string& worldKeys, const std::string& sky = "sky1") {
  const std::string b = box({-16, -16, -16}, {272, 208, 0}) + box({-16, -16, 0}, {0, 208, 128}) +
                        box({256, -16, 0}, {272, 208, 128}) + box({0, 192, 0}, {256, 208, 128}) +
                        box({0, -16, 0}, {256, 0, 128}) + box({-16, -16, 128}, {96, 208, 144}) +
                        box({160, -16, 128}, {272, 208, 144}) +
                        box({96, -16, 128}, {160, 64, 144}) + box({96, 128, 128}, {160, 208, 144}) +
                        box({96, 64, 128}, {160, 128, 144}, sky);
  return "{\n\"classname\" \"worldspawn\"\n" + worldKeys + b + "}\n";
}

}  // namespace

// A sun enters only through sky (ericw-tools light.rst, _sunlight): straight down (the default
// _sun_mangle), the floor under the skylight gets _sunlight times the angle factor, 1 at normal
// incidence; under the opaque ceiling nothing. Tilted 45 degrees toward +x, the lit patch moves
// 128 units (the room's height) toward +x and the value is 200 (0.5 + 0.5 cos 45). Exact: the
// points are 16+ units from any shadow edge.
TEST(QuakeSun, SunlightEntersThroughSkyFacesOnly) {
  const std::string dir = tempDir();
  std::ofstream(dir + "/down.map") << skylightRoom("\"_sunlight\" \"200\"\n");
  std::ofstream(dir + "/tilted.map")
      << skylightRoom("\"_sunlight\" \"200\"\n\"_sun_mangle\" \"0 -45 0\"\n");
  const glm::dvec3 up(0, 0, 1);
  EXPECT_NEAR(directLightAt(dir + "/down.map", {128, 96, 0}, up, false).x, 200.0, 1e-9);
  EXPECT_EQ(directLightAt(dir + "/down.map", {32, 32, 0}, up, false).x, 0.0);
  EXPECT_EQ(directLightAt(dir + "/down.map", {240, 96, 0}, up, false).x, 0.0);
  const double tilted = 200.0 * (0.5 + 0.5 * std::cos(M_PI / 4));
  EXPECT_NEAR(directLightAt(dir + "/tilted.map", {240, 96, 0}, up, false).x, tilted, 1e-9);
  EXPECT_EQ(directLightAt(dir + "/tilted.map", {128, 96, 0}, up, false).x, 0.0);
  // The same sun with the skylight made an ordinary wall: no way in, and the plan says so.
  std::ofstream(dir + "/nosky.map") << skylightRoom("\"_sunlight\" \"200\"\n", "wall");
  Scene s = prepareScene(dir + "/nosky.map", PatchSettings{});
  const BakePlan plan = makePlan(s, PlanOptions{});
  bool said = false;
  for (const auto& k : plan.skipped) said = said || k.name == "sun";
  EXPECT_TRUE(said);
  EXPECT_EQ(directLightAt(dir + "/nosky.map", {128, 96, 0}, up, false).x, 0.0);
}

// The dome (_sunlight2) as sky faces emitting: under the 64 x 64 skylight 128 units up, the
// floor's centre receives _sunlight2 times the form factor from a point to that square (Howell
// B-3, four corner rectangles of 32 x 32 at height 128), exactly as a uniform sky seen through
// the opening would give. Tolerance 1e-9 relative: the per-texel emitter light is Lambert's
// contour integral, exact for an unoccluded polygon. A vertical sky face takes the dome's
// average: (_sunlight2 + _sunlight3) / 2.
TEST(QuakeSun, DomeLightIsTheSkyFacesEmitting) {
  const std::string dir = tempDir();
  std::ofstream(dir + "/dome.map")
      << skylightRoom("\"_sunlight2\" \"100\"\n\"_sunlight3\" \"20\"\n");
  const double F = 4.0 * ffPointToCornerRectangle(32, 32, 128);
  const glm::dvec3 H = directLightAt(dir + "/dome.map", {128, 96, 0}, {0, 0, 1}, false);
  EXPECT_NEAR(H.x, 100.0 * F, 1e-9 * 100.0 * F);
  Scene s = prepareScene(dir + "/dome.map", PatchSettings{});
  size_t skyPatches = 0;
  for (PatchId p = 0; p < s.patches.size(); ++p) {
    if (!s.patches.sky[p]) continue;
    ++skyPatches;
    // Only the face looking down is left; a patch's emission is an area average (rounding).
    EXPECT_NEAR(s.patches.emission[p].x, 100.0, 1e-12);
  }
  EXPECT_GT(skyPatches, 0u);
  const Level cube = load(
      "{\n\"classname\" \"worldspawn\"\n\"_sunlight2\" \"100\"\n"
      "\"_sunlight3\" \"20\"\n" +
      box({0, 0, 0}, {64, 64, 64}, "sky4") + "}\n");
  ASSERT_EQ(cube.materials.size(), 6u);  // one per face direction
  std::vector<double> e;
  for (const Material& m : cube.materials) {
    EXPECT_TRUE(m.sky);
    e.push_back(m.emission.x);
  }
  std::sort(e.begin(), e.end());  // looking up (the top), sideways (4), down (the bottom)
  EXPECT_EQ(e, (std::vector<double>{20, 60, 60, 60, 60, 100}));
}

// start.map under a sky dome: its sky faces emit, and the map must stay sealed. It did not when
// an emitting patch stood for itself by its centroid: a patch of several pieces can be L-shaped
// (start's sky slab at Quake z 368 has one), its centroid off the patch and inside the sky brush
// next to it, which is the void, and the flood then reported a leak from there.
TEST(QuakeSun, IdMapUnderADomeStaysSealed) {
  const std::string shared = std::getenv("BAKER_SHARED_DIR");
  std::ifstream in(shared + "/data/quake-id/start.map");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t at = text.find('\n', text.find("\"worldspawn\""));
  ASSERT_NE(at, std::string::npos);
  text.insert(at + 1, "\"_sunlight2\" \"60\"\n");
  const std::string dir = tempDir();
  std::ofstream(dir + "/start_dome.map") << text;
  Scene s = prepareScene(dir + "/start_dome.map", PatchSettings{},
                         {shared + "/data/quake-id/gfx/start.wad"});
  const BakePlan plan = makePlan(s, PlanOptions{});
  EXPECT_TRUE(plan.seal.sealed()) << plan.seal.reason;
  EXPECT_EQ(plan.shadows.method, ShadowMethod::Bsp);
}

// The solids' grid index answers as the plain loop over every brush does (ConvexVolume::contains,
// the definition): on e1m1's 1,257 brushes, at points uniform in their bounds and at points just
// either side of random brush faces (where the answer turns), equal at every one.
TEST(QuakeMap, SolidIndexAnswersAsEveryBrushDoes) {
  const std::string path = std::string(std::getenv("BAKER_SHARED_DIR")) + "/data/quake-id/e1m1.map";
  const Level level = loadQuakeMap(path);
  ASSERT_GT(level.solids.size(), 1000u);
  const SolidIndex index(level.solids);
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const ConvexVolume& v : level.solids) lo = glm::min(lo, v.lo), hi = glm::max(hi, v.hi);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  int inside = 0, tested = 0;
  for (int k = 0; k < 40000; ++k) {
    glm::dvec3 p;
    if (k % 2 == 0) {  // anywhere in (and a little beyond) the bounds
      const glm::dvec3 t(u01(rng), u01(rng), u01(rng));
      p = lo - 8.0 + t * (hi - lo + 16.0);
    } else {  // on a face's plane of a random brush, inside its bounds, moved off by +-0.01
      const ConvexVolume& v = level.solids[rng() % level.solids.size()];
      const glm::dvec4& q = v.planes[rng() % v.planes.size()];
      const glm::dvec3 n(q);
      const glm::dvec3 x = v.lo + glm::dvec3(u01(rng), u01(rng), u01(rng)) * (v.hi - v.lo);
      p = x + (q.w - glm::dot(n, x) + (u01(rng) < 0.5 ? -0.01 : 0.01)) * n;
    }
    bool any = false;
    for (const ConvexVolume& v : level.solids) any = any || v.contains(p);
    inside += any;
    ++tested;
    ASSERT_EQ(index.contains(p), any) << p.x << " " << p.y << " " << p.z;
  }
  // Both answers occur often enough for the equality to mean something.
  EXPECT_GT(inside, tested / 10);
  EXPECT_LT(inside, tested - tested / 10);
  EXPECT_FALSE(index.contains(glm::dvec3(NAN)));
}

// A door in its frame: a func_door brush sunk into the floor and the wall (a brush entity does
// not cut world faces, as in qbsp), so the world faces under it are buried inside the door.
// The occluders a bake makes (the map's brushes answering enclosed(), useLevelSolids) must say
// so, also at floor points whose rays toward the wall meet the wall's front face inside the door
// (Embree's five rays alone called those open: e1m1's doors), and must say open where the floor
// is seen; so must the sealed tree's own cells, a second method. Truth: the door's box.
TEST(QuakeMap, FacesBuriedInADoorAreEnclosedForEmbreeAsForTheBsp) {
  const std::string dir = tempDir();
  const std::string path = dir + "/door.map";
  // Quake coordinates; the room's floor is z = 0, the wall y = 0 (hollowRoom). The door spans
  // x 96..160, y -8..24, z -8..64: it covers the floor for y 0..24 and the wall for z 0..64.
  const std::string door =
      "{\n\"classname\" \"func_door\"\n" + box({96, -8, -8}, {160, 24, 64}, "door") + "}\n";
  std::ofstream(path) << hollowRoom() + door;
  const Scene s = prepareScene(path, PatchSettings{});
  const BakePlan plan = makePlan(s, PlanOptions{});
  ASSERT_TRUE(plan.seal.bspExact()) << plan.seal.reason;
  BspOccluder bsp(plan.bsp);
  EmbreeOccluder embree(s.patches, s.level.size());
  const BspOccluder tree(plan.bsp);  // the tree's cells alone
  useLevelSolids(s.level, &bsp);
  useLevelSolids(s.level, &embree);
  const auto at = [](double x, double y, double z) { return glm::dvec3(x, z, -y); };  // toLevel
  const glm::dvec3 up = at(0, 0, 1), intoRoom = at(0, 1, 0);
  for (const Occluder* occ :
       {static_cast<const Occluder*>(&embree), static_cast<const Occluder*>(&bsp),
        static_cast<const Occluder*>(&tree)}) {
    SCOPED_TRACE(occ == &tree ? "the tree's cells" : occ->name());
    for (double x : {100.0, 128.0, 156.0}) {
      // Floor under the door, nearest the wall first (its 60-degree rays meet the buried wall).
      for (double y : {2.0, 12.0, 22.0})
        EXPECT_TRUE(occ->enclosed(at(x, y, 0), up)) << x << " " << y;
      for (double z : {2.0, 32.0, 62.0})  // the wall behind the door
        EXPECT_TRUE(occ->enclosed(at(x, 0, z), intoRoom)) << x << " " << z;
      // Floor in front of the door and wall above it: seen.
      EXPECT_FALSE(occ->enclosed(at(x, 40, 0), up)) << x;
      EXPECT_FALSE(occ->enclosed(at(x, 0, 96), intoRoom)) << x;
    }
  }
}
