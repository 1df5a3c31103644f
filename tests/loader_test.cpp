// Loader tests: modes, index types, transforms, materials, and bad input of every kind the
// issue lists. Each bad file must raise InputError naming the file, never crash.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "common/error.h"
#include "gltf_builder.h"
#include "level/level.h"

using namespace baker;
using namespace baker::test;

namespace {

double triangleArea(const Level& L, size_t t) {
  auto a = L.cornerPosition[3 * t], b = L.cornerPosition[3 * t + 1],
       c = L.cornerPosition[3 * t + 2];
  return 0.5 * glm::length(glm::cross(b - a, c - a));
}
glm::dvec3 triangleNormal(const Level& L, size_t t) {
  auto a = L.cornerPosition[3 * t], b = L.cornerPosition[3 * t + 1],
       c = L.cornerPosition[3 * t + 2];
  return glm::normalize(glm::cross(b - a, c - a));
}

// Expects loading `path` to fail with InputError whose message names the file and contains `what`.
void expectBad(const std::string& path, const std::string& what) {
  SCOPED_TRACE(path);
  try {
    loadLevel(path);
    ADD_FAILURE() << "loaded without error; expected: " << what;
  } catch (const InputError& e) {
    EXPECT_EQ(e.code(), ExitCode::BadInput);
    EXPECT_NE(e.formatted().find(path), std::string::npos) << e.formatted();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(Loader, IndexTypesAndModesGiveTheSameSquare) {
  // A unit square as TRIANGLES (u8, u16, u32, non-indexed), STRIP and FAN: area 1, normal +z.
  const std::string dir = tempDir();
  struct Case {
    int mode;
    int type;
    std::vector<uint32_t> idx;
    std::vector<glm::vec3> pos;
  };
  const std::vector<glm::vec3> quad = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  std::vector<Case> cases = {
      {4, 5121, {0, 1, 2, 0, 2, 3}, quad},
      {4, 5123, {0, 1, 2, 0, 2, 3}, quad},
      {4, 5125, {0, 1, 2, 0, 2, 3}, quad},
      {4, 0, {}, {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 0, 0}, {1, 1, 0}, {0, 1, 0}}},
      {5, 5123, {1, 2, 0, 3}, quad},  // strip: (1,2,0), (0,2,3)... both CCW
      {6, 5123, {0, 1, 2, 3}, quad},  // fan: (1,2,0), (2,3,0)
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    GltfBuilder b;
    MeshSpec m;
    m.name = "square";
    m.positions = cases[i].pos;
    m.indices = cases[i].idx;
    m.mode = cases[i].mode;
    if (cases[i].type) m.indexComponentType = cases[i].type;
    b.addMesh(m);
    const std::string path = dir + "/m" + std::to_string(i) + ".gltf";
    b.write(path);
    Level L = loadLevel(path);
    ASSERT_EQ(L.triangleCount(), 2u);
    double area = 0;
    for (size_t t = 0; t < 2; ++t) {
      area += triangleArea(L, t);
      EXPECT_NEAR(triangleNormal(L, t).z, 1.0, 1e-12);  // exact data: only rounding
    }
    EXPECT_NEAR(area, 1.0, 1e-12);
  }
}

TEST(Loader, GlbAndGltfAgree) {
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 3, 4}, -1));
  b.write(dir + "/a.gltf");
  b.write(dir + "/a.glb");
  Level a = loadLevel(dir + "/a.gltf"), g = loadLevel(dir + "/a.glb");
  ASSERT_EQ(a.triangleCount(), 12u);
  ASSERT_EQ(g.triangleCount(), 12u);
  for (size_t i = 0; i < a.cornerPosition.size(); ++i)
    EXPECT_EQ(a.cornerPosition[i], g.cornerPosition[i]);
}

TEST(Loader, ExternalBufferAndMissingBuffer) {
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(quadXY("q", {0, 0}, {1, 1}, 0, false, -1));
  writeFile(dir + "/ext.gltf", b.json(true, "ext.bin").dump());
  writeFile(dir + "/ext.bin", b.bin());
  EXPECT_EQ(loadLevel(dir + "/ext.gltf").triangleCount(), 2u);
  writeFile(dir + "/missing.gltf", b.json(true, "nowhere.bin").dump());
  expectBad(dir + "/missing.gltf", "nowhere.bin");
}

TEST(Loader, TransformsKeepFrontsUnderMirroring) {
  // A room mirrored by scale (-1, 1, 1): every inward normal must still point inward.
  const std::string dir = tempDir();
  for (int variant = 0; variant < 3; ++variant) {
    SCOPED_TRACE(variant);
    GltfBuilder b;
    MeshSpec m = roomBox("room", {0, 0, 0}, {1, 2, 3}, -1);
    if (variant == 0) m.scale = {-1, 1, 1};
    if (variant == 1)
      m.matrix = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 5, 6, 7, 1};  // mirror y, move
    if (variant == 2) {
      m.rotation = {0.2, 0.3, 0.1, 0.927};
      m.translation = {1e5, -3, 2};
    }
    b.addMesh(m);
    b.write(dir + "/t.gltf");
    Level L = loadLevel(dir + "/t.gltf");
    glm::dvec3 center = 0.5 * (L.boundsMin + L.boundsMax);
    if (variant == 2) {
      // The bounds of a rotated box are not centred on it: use the corner average.
      center = glm::dvec3(0.0);
      for (auto& p : L.cornerPosition) center += p;
      center /= double(L.cornerPosition.size());
    }
    for (size_t t = 0; t < L.triangleCount(); ++t) {
      glm::dvec3 c =
          (L.cornerPosition[3 * t] + L.cornerPosition[3 * t + 1] + L.cornerPosition[3 * t + 2]) /
          3.0;
      EXPECT_GT(glm::dot(triangleNormal(L, t), center - c), 0.0) << "triangle " << t;
    }
    EXPECT_EQ(L.stats.flippedNodes, variant == 2 ? 0u : 1u);
  }
}

TEST(Loader, NodeHierarchyComposesParentFirst) {
  const std::string dir = tempDir();
  GltfBuilder b;
  MeshSpec m = quadXY("child", {0, 0}, {1, 1}, 0, false, -1);
  int child = b.addMesh(m);
  (void)child;
  // A parent that scales by 2 then moves by (10, 0, 0); the child moves by (1, 0, 0) locally.
  nlohmann::json j = b.json();
  j["nodes"][0]["translation"] = {1, 0, 0};
  j["nodes"].push_back(
      {{"name", "parent"}, {"children", {0}}, {"translation", {10, 0, 0}}, {"scale", {2, 2, 2}}});
  j["scenes"][0]["nodes"] = {1};
  writeFile(dir + "/h.gltf", j.dump());
  Level L = loadLevel(dir + "/h.gltf");
  // world = T(10) S(2) T(1): local (0,0,0) -> (12, 0, 0).
  EXPECT_DOUBLE_EQ(L.boundsMin.x, 12.0);
  EXPECT_DOUBLE_EQ(L.boundsMax.x, 14.0);
  ASSERT_EQ(L.nodes.size(), 2u);
  EXPECT_EQ(L.nodes[0].name, "parent");
  EXPECT_EQ(L.nodes[1].name, "child");
}

TEST(Loader, MaterialsEmissionStrengthAndDefaults) {
  const std::string dir = tempDir();
  GltfBuilder b;
  MaterialSpec lamp{"lamp", {0.8, 0.7, 0.6}, {1.0, 0.5, 0.25}, 40.0, true};
  int m = b.addMaterial(lamp);
  b.addMesh(quadXY("lit", {0, 0}, {1, 1}, 0, false, m));
  b.addMesh(quadXY("plain", {2, 0}, {3, 1}, 0, false, -1));
  b.addPointLight("bulb", {0, 0, 2}, 5.0, {1, 0.5, 0.5});
  b.write(dir + "/m.gltf");
  Level L = loadLevel(dir + "/m.gltf");
  ASSERT_EQ(L.materials.size(), 2u);
  EXPECT_EQ(L.materials[0].emission, glm::dvec3(40.0, 20.0, 10.0));
  EXPECT_EQ(L.materials[0].reflectance, glm::dvec3(0.8, 0.7, 0.6));
  EXPECT_TRUE(L.materials[0].doubleSided);
  EXPECT_EQ(L.materials[1].name, "default");
  EXPECT_EQ(L.materials[1].reflectance, glm::dvec3(1.0));
  ASSERT_EQ(L.lights.size(), 1u);
  EXPECT_EQ(L.lights[0].position, glm::dvec3(0, 0, 2));
  EXPECT_EQ(L.lights[0].intensity, 5.0);
  EXPECT_EQ(L.lights[0].color, glm::dvec3(1, 0.5, 0.5));
}

TEST(Loader, BaseColorTextureIsDecodedFromSrgb) {
  // A 2x1 PNG: sRGB 188 is linear 0.5 (to 0.3%), sRGB 255 is 1.
  const std::string dir = tempDir();
  const unsigned char px[6] = {188, 188, 188, 255, 255, 255};
  auto out = OIIO::ImageOutput::create(dir + "/t.png");
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(2, 1, 3, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out->open(dir + "/t.png", spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
  out->close();
  GltfBuilder b;
  MaterialSpec ms{"tex", {1, 1, 1}, {0, 0, 0}, 1.0, false};
  ms.baseColorTexture = b.addImage("t.png");
  int m = b.addMaterial(ms);
  MeshSpec q = quadXY("q", {0, 0}, {1, 1}, 0, false, m);
  q.uv0 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  b.addMesh(q);
  b.write(dir + "/t.gltf");
  Level L = loadLevel(dir + "/t.gltf");
  ASSERT_EQ(L.textures.size(), 1u);
  EXPECT_NEAR(L.textures[0].rgb[0], 0.5029, 1e-3);  // ((188/255 + 0.055)/1.055)^2.4
  EXPECT_FLOAT_EQ(L.textures[0].rgb[3], 1.0f);
}

TEST(Loader, DegenerateTrianglesAreDroppedAndCounted) {
  const std::string dir = tempDir();
  GltfBuilder b;
  MeshSpec m;
  m.name = "mixed";
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0},   // fine
                 {0, 0, 0}, {1, 0, 0}, {2, 0, 0},   // collinear
                 {3, 3, 3}, {3, 3, 3}, {3, 3, 3}};  // a point
  b.addMesh(m);
  b.write(dir + "/d.gltf");
  Level L = loadLevel(dir + "/d.gltf");
  EXPECT_EQ(L.triangleCount(), 1u);
  EXPECT_EQ(L.stats.degenerateTriangles, 2u);
  ASSERT_FALSE(L.warnings.empty());
}

TEST(Loader, PointsAndLinesAreSkippedWithACount) {
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(quadXY("q", {0, 0}, {1, 1}, 0, false, -1));
  MeshSpec pts;
  pts.name = "points";
  pts.positions = {{0, 0, 0}, {1, 1, 1}};
  pts.mode = 0;
  b.addMesh(pts);
  MeshSpec lines = pts;
  lines.name = "lines";
  lines.mode = 1;
  b.addMesh(lines);
  b.write(dir + "/p.gltf");
  Level L = loadLevel(dir + "/p.gltf");
  EXPECT_EQ(L.triangleCount(), 2u);
  EXPECT_EQ(L.stats.skippedPointPrimitives, 1u);
  EXPECT_EQ(L.stats.skippedLinePrimitives, 1u);
}

TEST(Loader, BadInputIsRejectedWithTheFileAndTheReason) {
  const std::string dir = tempDir();
  expectBad(dir + "/nothing.gltf", "does not exist");
  writeFile(dir + "/empty.gltf", std::string());
  expectBad(dir + "/empty.gltf", "empty");
  writeFile(dir + "/junk.gltf", std::string("{ \"asset\": {\"version\": \"2.0\"}, \"nodes\": [ "));
  expectBad(dir + "/junk.gltf", "not valid");

  GltfBuilder good;
  good.addMesh(quadXY("q", {0, 0}, {1, 1}, 0, false, -1));
  nlohmann::json base = good.json();

  nlohmann::json j = base;
  j["accessors"][0]["count"] = 1000;  // positions run past their view
  writeFile(dir + "/range.gltf", j.dump());
  expectBad(dir + "/range.gltf", "run past the end");

  j = base;
  j["bufferViews"][0]["byteLength"] = 100000;  // view past its buffer
  writeFile(dir + "/view.gltf", j.dump());
  expectBad(dir + "/view.gltf", "");

  GltfBuilder nan;
  MeshSpec m = quadXY("q", {0, 0}, {1, 1}, 0, false, -1);
  m.positions[2].x = std::nanf("");
  nan.addMesh(m);
  nan.write(dir + "/nan.gltf");
  expectBad(dir + "/nan.gltf", "NaN");

  GltfBuilder inf;
  m = quadXY("q", {0, 0}, {1, 1}, 0, false, -1);
  m.positions[1].y = INFINITY;
  inf.addMesh(m);
  inf.write(dir + "/inf.gltf");
  expectBad(dir + "/inf.gltf", "infinite");

  GltfBuilder idx;
  m = quadXY("q", {0, 0}, {1, 1}, 0, false, -1);
  m.indices[4] = 17;
  idx.addMesh(m);
  idx.write(dir + "/index.gltf");
  expectBad(dir + "/index.gltf", "out of range");

  GltfBuilder req;
  req.addMesh(quadXY("q", {0, 0}, {1, 1}, 0, false, -1));
  req.extensionsRequired = {"KHR_draco_mesh_compression"};
  req.write(dir + "/draco.gltf");
  expectBad(dir + "/draco.gltf", "KHR_draco_mesh_compression");

  j = base;
  j["nodes"][0]["children"] = {0};  // a cycle
  writeFile(dir + "/cycle.gltf", j.dump());
  expectBad(dir + "/cycle.gltf", "cycle");

  j = base;
  j["materials"] = {{{"name", "hot"}, {"emissiveFactor", {17, 12, 4}}}};
  j["meshes"][0]["primitives"][0]["material"] = 0;
  writeFile(dir + "/emissive.gltf", j.dump());
  expectBad(dir + "/emissive.gltf", "emissiveFactor");

  j = base;
  j["meshes"][0]["primitives"][0]["attributes"].erase("POSITION");
  writeFile(dir + "/nopos.gltf", j.dump());
  expectBad(dir + "/nopos.gltf", "POSITION");
}

TEST(Loader, EveryTruncationOfAGlbIsRejectedCleanly) {
  // Every prefix of a valid .glb must give InputError, never a crash (run under ASan in CI's
  // sanitizer job). 12 triangles: every header, chunk and buffer boundary is crossed.
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, -1));
  b.write(dir + "/full.glb");
  std::vector<uint8_t> bytes = readFile(dir + "/full.glb");
  ASSERT_NO_THROW(loadLevelFromMemory("full.glb", bytes.data(), bytes.size(), dir));
  int rejected = 0;
  for (size_t n = 0; n < bytes.size(); ++n) {
    try {
      loadLevelFromMemory("cut.glb", bytes.data(), n, dir);
    } catch (const InputError&) {
      ++rejected;
    }
  }
  EXPECT_EQ(rejected, int(bytes.size()));
}

TEST(Loader, EveryTruncationOfAGltfIsRejectedCleanly) {
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(quadXY("q", {0, 0}, {1, 1}, 0, false, -1));
  const std::string text = b.json().dump();
  int rejected = 0;
  for (size_t n = 0; n < text.size(); n += 7) {
    try {
      loadLevelFromMemory("cut.gltf", reinterpret_cast<const unsigned char*>(text.data()), n, dir);
    } catch (const InputError&) {
      ++rejected;
    }
  }
  EXPECT_EQ(rejected, int((text.size() + 6) / 7));
}

TEST(Loader, SharedCornellAndRawConversion) {
  const char* shared = std::getenv("BAKER_SHARED_DIR");
  ASSERT_NE(shared, nullptr);
  const std::string dir = std::string(shared) + "/data/cornell/";
  if (!std::filesystem::exists(dir + "CornellBox-Original.gltf")) GTEST_SKIP() << "no shared data";
  Level L = loadLevel(dir + "CornellBox-Original.gltf");
  EXPECT_EQ(L.triangleCount(), 36u);
  // The unfixed conversion has emissiveFactor 17: out of glTF's range, rejected by name.
  expectBad(dir + "CornellBox-Original.raw-obj2gltf.gltf", "emissiveFactor");
}
