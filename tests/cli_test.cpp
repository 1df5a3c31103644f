// CLI tests: exit codes and error format from SPEC.md, and the info report's keys, run through
// the same entry point as the binary.
#include "app/cli.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <sstream>

#include "bspray/occluder.h"
#include "gltf_builder.h"
#include "light/light.h"
#include "plan/plan.h"

using namespace baker::test;

namespace {

struct CliRun {
  int code;
  std::string out, err;
};

CliRun run(std::vector<std::string> args) {
  args.insert(args.begin(), "baker");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  std::ostringstream out, err;
  int code = baker::runCli(int(argv.size()), argv.data(), out, err);
  return {code, out.str(), err.str()};
}

std::string cornell() {
  return std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/cornell/cornell_box.gltf";
}

}  // namespace

TEST(Cli, InfoJsonHasTheSpecKeys) {
  CliRun r = run({"info", cornell(), "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  for (const char* k : {"triangles", "surfaces", "patches", "emitters", "lights", "area"})
    EXPECT_TRUE(j["scene"].contains(k)) << k;
  EXPECT_EQ(j["scene"]["triangles"], 38);
  EXPECT_EQ(j["scene"]["emitters"], 1);
  EXPECT_TRUE(j["plan"]["effects"].is_array());
  EXPECT_TRUE(j["plan"]["skipped"].is_array());
  // The measured box is open at the front (z = 0): no solid BSP, and plan.leak says where the
  // light gets out: from the lamp (y = 0.5486, its plane) to the box around the level in front.
  EXPECT_EQ(j["plan"]["shadows"]["method"], "embree");
  EXPECT_NE(j["plan"]["shadows"]["reason"].get<std::string>().find("leaks"), std::string::npos);
  ASSERT_TRUE(j["plan"].contains("leak"));
  EXPECT_NEAR(j["plan"]["leak"]["from"][1].get<double>(), 0.5486, 1e-3);
  EXPECT_LT(j["plan"]["leak"]["to"][2].get<double>(), 0.0);
  EXPECT_GE(j["plan"]["leak"]["path"].size(), 2u);
  // Node areas from the measured box: floor 552.8/549.6 x 559.2 mm trapezoid = 0.308231 m^2.
  bool found = false;
  for (auto& n : j["nodes"])
    if (n["name"] == "floor") {
      found = true;
      EXPECT_NEAR(n["area"].get<double>(), 0.5 * (0.5528 + 0.5496) * 0.5592, 1e-6);
    }
  EXPECT_TRUE(found);
}

TEST(Cli, NothingEmitsIsSaidPlainly) {
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {1, 1, 1}, -1));
  b.write(dir + "/dark.gltf");
  CliRun r = run({"info", dir + "/dark.gltf"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("nothing emits light"), std::string::npos) << r.out;
}

TEST(Cli, ExitCodesAndErrorFormat) {
  CliRun usage = run({"info"});
  EXPECT_EQ(usage.code, 2);
  EXPECT_EQ(usage.err.rfind("baker: error: ", 0), 0u) << usage.err;
  EXPECT_EQ(run({"info", cornell(), "--no-such-option"}).code, 2);
  EXPECT_EQ(run({"info", cornell(), "--patch-size", "-1"}).code, 2);
  EXPECT_EQ(run({"info", cornell(), "--patch-size", "nan"}).code, 2);
  EXPECT_EQ(run({"frobnicate"}).code, 2);

  const std::string dir = tempDir();
  writeFile(dir + "/bad.gltf", std::string("not json"));
  CliRun bad = run({"info", dir + "/bad.gltf"});
  EXPECT_EQ(bad.code, 3);
  EXPECT_EQ(bad.err.rfind("baker: error: " + dir + "/bad.gltf: ", 0), 0u) << bad.err;

  CliRun absurd = run({"info", cornell(), "--patch-size", "1e-8"});
  EXPECT_EQ(absurd.code, 4) << absurd.err;
  // Library messages name settings; the CLI names the flag that sets each.
  EXPECT_NE(absurd.err.find("use a larger --patch-size"), std::string::npos) << absurd.err;
  CliRun samples = run({"bake", cornell(), "--samples", "3", "--quiet"});
  EXPECT_EQ(samples.code, 2);
  EXPECT_EQ(samples.err.rfind("baker: error: --samples 3 must be a square", 0), 0u) << samples.err;

  EXPECT_EQ(run({"bake", cornell(), "--refine", "3", "--quiet"}).code, 2);
  EXPECT_EQ(run({"bake", cornell(), "--refine-threshold", "0", "--quiet"}).code, 2);
  CliRun compareRefine = run({"compare", cornell(), "--refine", "1", "--quiet"});
  EXPECT_EQ(compareRefine.code, 2);
  EXPECT_NE(compareRefine.err.find("refine with bake"), std::string::npos) << compareRefine.err;

  CliRun help = run({"info", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("--patch-size"), std::string::npos);
}

TEST(Cli, BakeWritesAReportWithTheSpecKeys) {
  const std::string dir = tempDir();
  CliRun r = run({"bake", cornell(), "-o", dir, "--patch-size", "0.08", "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<uint8_t> bytes = readFile(dir + "/report.json");
  auto j = nlohmann::json::parse(std::string(bytes.begin(), bytes.end()));
  for (const char* k : {"scene", "settings", "plan", "timings_s", "solver", "energy", "nodes"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"load", "surfaces", "patches", "formfactors", "solve", "write", "total"})
    EXPECT_TRUE(j["timings_s"].contains(k)) << k;
  for (const char* k : {"method", "iterations", "converged", "unshot_fraction", "history"})
    EXPECT_TRUE(j["solver"].contains(k)) << k;
  for (const char* k : {"emitted", "absorbed", "escaped"})
    EXPECT_EQ(j["energy"][k].size(), 3u) << k;
  EXPECT_TRUE(j["solver"]["converged"].get<bool>());
  // The open box lets light out of its front: something escapes, nothing is created.
  EXPECT_GT(j["energy"]["escaped"][0].get<double>(), 0.0);
  EXPECT_LT(j["energy"]["absorbed"][0].get<double>(), j["energy"]["emitted"][0].get<double>());
  for (auto& n : j["nodes"])
    EXPECT_TRUE(n.contains("irradiance") && n.contains("radiosity")) << n["name"];
  // Refinement is off by default; the plan still says what it would split, naming the flag.
  EXPECT_EQ(j["plan"]["refinement"]["passes"], 0);
  EXPECT_EQ(j["plan"]["refinement"]["patches"], j["scene"]["patches"]);
  EXPECT_GT(j["plan"]["refinement"]["above_threshold"].get<uint64_t>(), 0u);
  CliRun text = run({"bake", cornell(), "--patch-size", "0.08", "--no-lightmaps", "--quiet"});
  EXPECT_NE(text.out.find("skipped refinement: off (--refine 0)"), std::string::npos) << text.out;
  // The lightmap files the report lists are there, with nothing else and no temporary file.
  ASSERT_TRUE(j.contains("lightmaps"));
  std::set<std::string> listed{"report.json"};
  for (auto& f : j["lightmaps"]["files"]) listed.insert(f.get<std::string>());
  // The open box leaks: the leak files are written and listed too.
  ASSERT_TRUE(j["plan"]["leak"].contains("files"));
  for (auto& f : j["plan"]["leak"]["files"]) listed.insert(f.get<std::string>());
  EXPECT_TRUE(listed.count("leak.pts") && listed.count("leak.gltf"));
  for (const char* f :
       {"baked.glb", "preview.png", "lightmap_0.exr", "lightmap_0.png", "baked_0.png"})
    EXPECT_TRUE(listed.count(f)) << f;
  std::set<std::string> found;
  for (auto& e : std::filesystem::directory_iterator(dir))
    found.insert(e.path().filename().string());
  EXPECT_EQ(found, listed);
  EXPECT_GT(j["lightmaps"]["covered_texels"].get<double>(), 1000.0);
  EXPECT_GT(j["lightmaps"]["exposure"].get<double>(), 0.0);
  EXPECT_TRUE(j["timings_s"].contains("lightmaps"));
  // SPEC.md memory_peak_mb: at least what the bake provably held at once, its texel arrays (H and
  // B as 3 floats, coverage 1 float: 28 bytes a texel), and below the machine's memory.
  const double texelMb = j["lightmaps"]["texels"].get<double>() * 28.0 / 1e6;
  EXPECT_GT(j["memory_peak_mb"].get<double>(), texelMb);
  EXPECT_LT(j["memory_peak_mb"].get<double>(), 24.0 * 1024 * 1.074);
}

TEST(Cli, CompareAgreesAndGaussSeidelRefusesAHugeMatrix) {
  const std::string dir = tempDir();
  CliRun r = run({"compare", cornell(), "-o", dir, "--patch-size", "0.08", "--tolerance", "1e-9",
                  "--json", "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["compare"]["max_rel_diff"].get<double>(), 1e-4);
  EXPECT_TRUE(std::filesystem::exists(dir + "/convergence.svg"));
  // The hierarchical solver beside them, its own links on the same patches. At the default
  // patches node B within 2% of Gauss-Seidel's (the bar of solver_test's shadowed-room
  // comparison). Not at the 380 patches above: there the hemicube rows' one centre sample puts
  // the floor 5.4% above the path tracer and the hierarchical solver 0.8% below (docs).
  CliRun d = run({"compare", cornell(), "--json", "--quiet"});
  ASSERT_EQ(d.code, 0) << d.err;
  auto dj = nlohmann::json::parse(d.out);
  const auto& hr = dj["compare"]["hierarchical"];
  EXPECT_TRUE(hr["converged"].get<bool>());
  EXPECT_GT(hr["links"].get<uint64_t>(), 0u);
  const auto& gsNodes = dj["compare"]["gauss_seidel"]["nodes"];
  ASSERT_EQ(hr["nodes"].size(), gsNodes.size());
  for (size_t n = 0; n < gsNodes.size(); ++n)
    for (int c = 0; c < 3; ++c) {
      const double g = gsNodes[n]["radiosity"][c].get<double>();
      EXPECT_NEAR(hr["nodes"][n]["radiosity"][c].get<double>(), g, 0.02 * g) << n;
    }
  // The links have the matrix's memory limit, and the message names what to change.
  CliRun links = run({"bake", cornell(), "--solver", "hierarchical", "--max-matrix-memory", "1e-6",
                      "--no-lightmaps", "--quiet"});
  EXPECT_EQ(links.code, 4) << links.err;
  EXPECT_NE(links.err.find("--link-tolerance"), std::string::npos) << links.err;
  // Exit 4 before allocating: the matrix bound is over a 1 kB limit.
  CliRun big = run(
      {"bake", cornell(), "--solver", "gauss-seidel", "--max-matrix-memory", "1e-6", "--quiet"});
  EXPECT_EQ(big.code, 4) << big.err;
  EXPECT_NE(big.err.find("--max-matrix-memory"), std::string::npos) << big.err;
  EXPECT_EQ(run({"bake", cornell(), "--solver", "jacobi"}).code, 2);
  EXPECT_EQ(run({"bake", cornell(), "--samples", "3"}).code, 2);
  EXPECT_EQ(run({"bake", cornell(), "--hemicube-res", "33"}).code, 2);
  EXPECT_EQ(run({"bake", cornell(), "--rotate", "--no-rotate"}).code, 2);
}

TEST(Cli, ShadowsFromTheBspMatchEmbreeAndOpenLevelsFallBack) {
  // A sealed room with a floating box and a point light: both shadow methods light the same
  // patches (patch centroids are never within epsilon of an edge here), so node irradiance
  // agrees to 1e-9 relative. auto picks the BSP for the closed level, Embree for the open box.
  const std::string dir = tempDir();
  GltfBuilder b;
  int wall = b.addMaterial({"wall", {0.6, 0.6, 0.6}});
  b.addMesh(roomBox("room", {0, 0, 0}, {3, 2, 2}, wall));
  MeshSpec box = roomBox("box", {1.0f, 0.6f, 0.3f}, {1.8f, 1.2f, 0.9f}, wall);
  for (size_t t = 0; t < box.indices.size(); t += 3)
    std::swap(box.indices[t + 1], box.indices[t + 2]);
  b.addMesh(box);
  b.addPointLight("bulb", {1.4, 0.9, 1.7}, 4.0);
  b.write(dir + "/sealed.gltf");
  auto bake = [&](const std::string& shadows) {
    CliRun r = run({"bake", dir + "/sealed.gltf", "--shadows", shadows, "--patch-size", "0.25",
                    "--json", "--quiet"});
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(r.out);
  };
  const auto viaBsp = bake("bsp"), viaEmbree = bake("embree"), viaAuto = bake("auto");
  // A saved tree is reused, and refused for other geometry.
  ASSERT_EQ(run({"bake", dir + "/sealed.gltf", "--shadows", "bsp", "--save-bsp", dir + "/t.bsp",
                 "--quiet"})
                .code,
            0);
  CliRun reused = run({"bake", dir + "/sealed.gltf", "--shadows", "bsp", "--load-bsp",
                       dir + "/t.bsp", "--patch-size", "0.25", "--json", "--quiet"});
  ASSERT_EQ(reused.code, 0) << reused.err;
  EXPECT_EQ(nlohmann::json::parse(reused.out)["nodes"], viaBsp["nodes"]);
  EXPECT_EQ(viaAuto["plan"]["shadows"]["method"], "bsp");
  EXPECT_EQ(viaEmbree["plan"]["shadows"]["method"], "embree");
  EXPECT_TRUE(viaBsp["timings_s"].contains("bsp"));
  for (size_t n = 0; n < viaBsp["nodes"].size(); ++n)
    for (int c = 0; c < 3; ++c) {
      const double x = viaBsp["nodes"][n]["irradiance"][c],
                   y = viaEmbree["nodes"][n]["irradiance"][c];
      EXPECT_NEAR(x, y, 1e-9 * y) << viaBsp["nodes"][n]["name"];
    }
  // The open Cornell box with a light: auto falls back and says why; bsp is refused (exit 4).
  const std::string src =
      std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/cornell/cornell_box.gltf";
  const std::vector<uint8_t> srcBytes = readFile(src);
  auto j = nlohmann::json::parse(std::string(srcBytes.begin(), srcBytes.end()));
  j["extensions"]["KHR_lights_punctual"]["lights"] = {{{"type", "point"}, {"intensity", 1.0}}};
  j["nodes"].push_back({{"name", "bulb"},
                        {"translation", {0.28, 0.4, 0.28}},
                        {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}});
  j["scenes"][0]["nodes"].push_back(int(j["nodes"].size()) - 1);
  writeFile(dir + "/lit_cornell.gltf", j.dump());
  CliRun open =
      run({"bake", dir + "/lit_cornell.gltf", "--patch-size", "0.1", "--json", "--quiet"});
  ASSERT_EQ(open.code, 0) << open.err;
  const auto plan = nlohmann::json::parse(open.out)["plan"]["shadows"];
  EXPECT_EQ(plan["method"], "embree");
  EXPECT_NE(plan["reason"].get<std::string>().find("leaks"), std::string::npos);
  // Asked for the BSP with a saved tree, the plan's seal check reads it (with or without lights,
  // lightmaps or --simulate-all), and refuses it: it was built for another level.
  EXPECT_EQ(
      run({"bake",
           cornell().replace(cornell().find("cornell_box.gltf"), 16, "cornell_box_closed.gltf"),
           "--shadows", "bsp", "--load-bsp", dir + "/t.bsp", "--no-lightmaps", "--simulate-all",
           "--quiet"})
          .code,
      3);
  EXPECT_EQ(
      run({"bake",
           cornell().replace(cornell().find("cornell_box.gltf"), 16, "cornell_box_closed.gltf"),
           "--shadows", "bsp", "--load-bsp", dir + "/t.bsp", "--no-lightmaps", "--quiet"})
          .code,
      3);
  EXPECT_EQ(
      run({"bake",
           cornell().replace(cornell().find("cornell_box.gltf"), 16, "cornell_box_closed.gltf"),
           "--shadows", "bsp", "--load-bsp", dir + "/t.bsp", "--quiet"})
          .code,
      3);
  CliRun refused = run({"bake", dir + "/lit_cornell.gltf", "--shadows", "bsp", "--quiet"});
  EXPECT_EQ(refused.code, 4);
  EXPECT_NE(refused.err.find("leaks: 'light "), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("getting out at"), std::string::npos) << refused.err;
}

// Issue 13: the shipped level of touching boxes (open edges everywhere) is sealed, so auto picks
// the solid BSP. Its punctual light's direct term H0 per patch, traced through the BSP and
// through Embree, is equal to 1e-9 (the same rays, answered alike). Node H of the two bakes is
// not compared: the hemicubes of patches in contact stand on their exposed part, and "exposed"
// is the BSP's exact solidAt on one side and Embree's five-ray guess on the other, which takes
// the ceiling above this level's stacked divider boxes for open air (the boxes have no inner
// faces, so a ray from inside them reaches the floor's front).
TEST(Cli, AutoPicksTheBspOnASealedLevelOfTouchingBoxes) {
  const std::string level =
      std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/blocks/blocks.gltf";
  CliRun r = run({"bake", level, "--no-lightmaps", "--json", "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto viaAuto = nlohmann::json::parse(r.out);
  EXPECT_EQ(viaAuto["plan"]["shadows"]["method"], "bsp") << viaAuto["plan"]["shadows"];
  EXPECT_TRUE(viaAuto["plan"]["seal"]["sealed"].get<bool>());
  EXPECT_FALSE(viaAuto["plan"].contains("leak"));
  baker::Scene s = baker::prepareScene(level, baker::PatchSettings{});
  baker::PlanOptions o;
  baker::BakePlan plan = baker::makePlan(s, o);
  const std::unique_ptr<baker::Occluder> bsp = baker::makeOccluder(&plan, &s, o);
  ASSERT_STREQ(bsp->name(), "bsp");
  const baker::EmbreeOccluder embree(s.patches, s.level.size());
  const auto viaBsp = baker::patchDirectIrradiance(s.level, s.patches, *bsp, 1, 1, 0),
             viaEmbree = baker::patchDirectIrradiance(s.level, s.patches, embree, 1, 1, 0);
  ASSERT_EQ(viaBsp.size(), s.patches.size());
  for (size_t p = 0; p < viaBsp.size(); ++p)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(viaBsp[p][c], viaEmbree[p][c], 1e-9 * std::max(viaEmbree[p][c], 1e-12)) << p;
}

// Issue 14: a Quake .map through the CLI: id's start map bakes with the map's counts in the
// report, BSP shadows (sealed after the outside fill), and a --wad that does not exist is exit 3.
TEST(Cli, QuakeMapBakesAndReportsItsCounts) {
  const std::string map = std::string(std::getenv("BAKER_SHARED_DIR")) + "/data/quake-id/start.map";
  const std::string dir = tempDir();
  CliRun r = run({"bake", map, "--texel-size", "32", "-o", dir, "--json", "--quiet"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["scene"]["map"]["entities"], 385);
  EXPECT_EQ(j["scene"]["map"]["light_entities"], 267);
  EXPECT_EQ(j["scene"]["lights"], 267);
  EXPECT_EQ(j["plan"]["shadows"]["method"], "bsp");
  EXPECT_TRUE(std::filesystem::exists(dir + "/baked.glb"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/preview.png"));
  EXPECT_EQ(run({"info", map, "--wad", dir + "/none.wad"}).code, 3);
}

TEST(Cli, NothingEmitsSkipsTheSolveAndGivesTheSameZeros) {
  // Issue 7's first rule: a dark room bakes to all zeros without form factors or a solve; the
  // full computation (--simulate-all) gives the same zeros exactly (B = 0 is the unique
  // solution), and the skip spends no time on form factors.
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 2, 2}, -1));
  b.write(dir + "/dark.gltf");
  for (const char* solver : {"progressive", "gauss-seidel"}) {
    SCOPED_TRACE(solver);
    CliRun fast = run({"bake", dir + "/dark.gltf", "--solver", solver, "--patch-size", "0.2",
                       "--json", "--quiet"});
    CliRun full = run({"bake", dir + "/dark.gltf", "--solver", solver, "--patch-size", "0.2",
                       "--json", "--quiet", "--simulate-all"});
    ASSERT_EQ(fast.code, 0) << fast.err;
    ASSERT_EQ(full.code, 0) << full.err;
    const auto a = nlohmann::json::parse(fast.out), c = nlohmann::json::parse(full.out);
    EXPECT_EQ(a["nodes"], c["nodes"]);
    for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(a["nodes"][0]["radiosity"][ch].get<double>(), 0.0);
    EXPECT_EQ(a["timings_s"]["formfactors"].get<double>(), 0.0);
    bool said = false;
    for (const auto& k : a["plan"]["skipped"])
      said |= k["reason"].get<std::string>().find("nothing emits") != std::string::npos;
    EXPECT_TRUE(said);
  }
}

TEST(Cli, ZeroReflectanceComputesOnlyTheEmitterRows) {
  // Issue 7: with every reflectance zero, B = E and H is one bounce from the emitters, so only
  // the emitting patches' rows are computed, whichever solver is asked for. Against the full
  // Gauss-Seidel bake (--simulate-all): the skip uses the raw hemicube rows of the emitters, the
  // full bake their reciprocity-balanced version, so node H agree to the hemicube's reciprocity
  // error (1.05% measured on this box at patch size 0.1), bounded here by 3%.
  const std::string dir = tempDir();
  const std::vector<uint8_t> src = readFile(cornell());
  auto j = nlohmann::json::parse(std::string(src.begin(), src.end()));
  for (auto& m : j["materials"]) m["pbrMetallicRoughness"]["baseColorFactor"] = {0, 0, 0, 1};
  writeFile(dir + "/black.gltf", j.dump());
  CliRun fast = run({"bake", dir + "/black.gltf", "--solver", "gauss-seidel", "--patch-size", "0.1",
                     "--no-lightmaps", "--json", "--quiet"});
  CliRun full = run({"bake", dir + "/black.gltf", "--solver", "gauss-seidel", "--patch-size", "0.1",
                     "--no-lightmaps", "--json", "--quiet", "--simulate-all"});
  ASSERT_EQ(fast.code, 0) << fast.err;
  ASSERT_EQ(full.code, 0) << full.err;
  const auto a = nlohmann::json::parse(fast.out), c = nlohmann::json::parse(full.out);
  bool said = false;
  for (const auto& k : a["plan"]["skipped"]) said |= k["name"] == "interreflection";
  EXPECT_TRUE(said);
  for (const auto& k : c["plan"]["skipped"]) EXPECT_NE(k["name"], "interreflection");
  EXPECT_LT(a["solver"]["iterations"].get<int>(),
            a["scene"]["patches"].get<int>() / 10);  // emitter rows only
  for (size_t n = 0; n < a["nodes"].size(); ++n) {
    if (!a["nodes"][n].contains("irradiance")) continue;
    SCOPED_TRACE(a["nodes"][n]["name"].get<std::string>());
    for (int ch = 0; ch < 3; ++ch) {
      const double x = a["nodes"][n]["irradiance"][ch].get<double>(),
                   y = c["nodes"][n]["irradiance"][ch].get<double>();
      EXPECT_NEAR(x, y, 0.03 * y + 1e-12);
      // B = E (node averages of the same values summed by two routines: rounding only).
      const double e = a["nodes"][n]["emission"][ch].get<double>();
      EXPECT_NEAR(a["nodes"][n]["radiosity"][ch].get<double>(), e, 1e-12 * e);
    }
  }
}

TEST(Cli, ConvexRoomTracesNoShadowRays) {
  // Issue 7: a convex room (a box seen from inside) with a point light: no surface can shadow
  // another, so the bake traces no shadow ray and says so; --simulate-all traces them and gets
  // the same node values exactly (every ray it traces is unblocked).
  const std::string dir = tempDir();
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 1.5f, 1}, b.addMaterial({"grey", glm::dvec3(0.6)})));
  b.addPointLight("bulb", {0.7, 0.4, 0.6}, 3.0);
  b.write(dir + "/convex.gltf");
  CliRun fast = run({"bake", dir + "/convex.gltf", "--patch-size", "0.25", "--texel-size", "0.05",
                     "--json", "--quiet"});
  CliRun full = run({"bake", dir + "/convex.gltf", "--patch-size", "0.25", "--texel-size", "0.05",
                     "--json", "--quiet", "--simulate-all"});
  ASSERT_EQ(fast.code, 0) << fast.err;
  ASSERT_EQ(full.code, 0) << full.err;
  const auto a = nlohmann::json::parse(fast.out), c = nlohmann::json::parse(full.out);
  EXPECT_EQ(a["plan"]["shadows"]["method"], "none");
  EXPECT_EQ(a["lightmaps"]["shadow_rays"].get<uint64_t>(), 0u);
  EXPECT_GT(c["lightmaps"]["shadow_rays"].get<uint64_t>(), 1000u);
  EXPECT_EQ(a["nodes"], c["nodes"]);
}

TEST(Cli, SealedDarkRoomsAreLeftOutAndGiveTheSameAnswer) {
  // Issue 7: two sealed rooms (3 x 3 x 2 m, 1 m of solid between them), an emitting cube and a
  // point light in the west one. The east room faces a region of empty space with no light
  // source (solid BSP portals), so its patches get no form factors, no solve and no shadow rays.
  // Against the full computation (--simulate-all), both solvers: the east room is exactly 0 in
  // both (no hemicube or ray from the west can see it), and the west room agrees to 1e-9
  // relative: its hemicube rows are the same pixels (the east room is never in front), solved in
  // the same order; what differs is the bookkeeping over the dropped all-zero rows (rounding).
  const std::string dir = tempDir();
  GltfBuilder b;
  const int grey = b.addMaterial({"grey", glm::dvec3(0.6)}),
            lamp = b.addMaterial({"lamp", glm::dvec3(0.5), glm::dvec3(1.0), 4.0});
  std::vector<glm::ivec3> west, east;
  for (int x = 0; x < 3; ++x)
    for (int y = 0; y < 3; ++y)
      for (int z = 0; z < 2; ++z) {
        west.push_back({x, y, z});
        east.push_back({x + 4, y, z});
      }
  b.addMesh(voxelRooms("west", west, 1.0f, grey));
  b.addMesh(voxelRooms("east", east, 1.0f, grey));
  MeshSpec cube = voxelRooms("lamp", {{0, 0, 0}}, 0.2f, lamp);
  for (size_t t = 0; t < cube.indices.size(); t += 3)
    std::swap(cube.indices[t + 1], cube.indices[t + 2]);  // outward
  cube.translation = {1.4, 1.4, 1.5};
  b.addMesh(cube);
  b.addPointLight("bulb", {2.2, 0.7, 1.2}, 2.0);
  b.write(dir + "/rooms.gltf");
  for (const char* solver : {"progressive", "gauss-seidel"}) {
    SCOPED_TRACE(solver);
    const std::vector<std::string> common = {
        "bake", dir + "/rooms.gltf", "--solver", solver,   "--patch-size", "0.25", "--texel-size",
        "0.05", "--tolerance",       "1e-6",     "--json", "--quiet"};
    std::vector<std::string> full = common;
    full.push_back("--simulate-all");
    CliRun a = run(common), c = run(full);
    ASSERT_EQ(a.code, 0) << a.err;
    ASSERT_EQ(c.code, 0) << c.err;
    const auto ja = nlohmann::json::parse(a.out), jc = nlohmann::json::parse(c.out);
    EXPECT_EQ(ja["plan"]["reachability"]["method"], "portals");
    EXPECT_EQ(ja["plan"]["reachability"]["regions"], 2);
    EXPECT_EQ(ja["plan"]["reachability"]["lit_regions"], 1);
    EXPECT_NEAR(ja["plan"]["reachability"]["unreachable_area"].get<double>(), 42.0,
                1e-9);  // the east room's walls
    bool said = false;
    for (const auto& k : ja["plan"]["skipped"]) said |= k["name"] == "unreachable surfaces";
    EXPECT_TRUE(said);
    for (const auto& k : jc["plan"]["skipped"]) EXPECT_NE(k["name"], "unreachable surfaces");
    ASSERT_EQ(ja["nodes"].size(), jc["nodes"].size());
    for (size_t n = 0; n < ja["nodes"].size(); ++n) {
      const auto &x = ja["nodes"][n], &y = jc["nodes"][n];
      if (!x.contains("irradiance")) continue;
      SCOPED_TRACE(x["name"].get<std::string>());
      for (const char* key : {"irradiance", "radiosity"})
        for (int ch = 0; ch < 3; ++ch) {
          const double u = x[key][ch].get<double>(), v = y[key][ch].get<double>();
          if (x["name"] == "east") {
            EXPECT_EQ(u, 0.0);
            EXPECT_EQ(v, 0.0);
          } else {
            EXPECT_GT(v, 0.0);
            EXPECT_NEAR(u, v, 1e-9 * v);
          }
        }
    }
    // info states the same decision before any work.
    CliRun info = run({"info", dir + "/rooms.gltf", "--patch-size", "0.25", "--json"});
    ASSERT_EQ(info.code, 0) << info.err;
    EXPECT_EQ(nlohmann::json::parse(info.out)["plan"]["reachability"]["unreachable_patches"],
              ja["plan"]["reachability"]["unreachable_patches"]);
    // The saving: the east room's texels trace no shadow ray. They are half the texels but fewer
    // than half the rays (every coarse ray there is blocked, so no penumbra refinement):
    // measured 1.27 M against 1.53 M, bound 0.9.
    EXPECT_LT(ja["lightmaps"]["shadow_rays"].get<double>(),
              0.9 * jc["lightmaps"]["shadow_rays"].get<double>());
  }
}

TEST(Cli, SweepMeasuresErrorAgainstTheFinestSettingAndRefusesBadAxes) {
  // Two hemicube resolutions on the Cornell box: the 64 run's node error must be exactly what two
  // separate bakes give when compared by hand (max over nodes and channels of |B - B_ref| / B_ref),
  // the reference's own error is 0, and the files are written.
  const std::string dir = tempDir();
  const std::vector<std::string> common = {"--patch-size", "0.1", "--texel-size", "0.02",
                                           "--quiet"};
  std::vector<std::string> args = {"sweep", cornell(), "--vary", "hemicube-res=64,128",
                                   "-o",    dir,       "--json"};
  args.insert(args.end(), common.begin(), common.end());
  CliRun sw = run(args);
  ASSERT_EQ(sw.code, 0) << sw.err;
  const auto j = nlohmann::json::parse(sw.out);
  const auto& runs = j["sweep"]["runs"];
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_TRUE(runs[1]["reference"].get<bool>());
  EXPECT_EQ(runs[1]["node_error_max"].get<double>(), 0.0);
  EXPECT_EQ(runs[1]["texel_error_rms"].get<double>(), 0.0);
  EXPECT_GT(runs[0]["node_error_max"].get<double>(), 0.0);
  EXPECT_GT(runs[0]["texel_error_median"].get<double>(), 0.0);
  for (const char* phase : {"formfactors", "solve", "lightmaps", "total"})
    EXPECT_TRUE(runs[0]["timings_s"].contains(phase)) << phase;
  EXPECT_TRUE(std::filesystem::exists(dir + "/sweep.json"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/sweep.svg"));
  auto bake = [&](const char* res) {
    std::vector<std::string> a = {"bake", cornell(), "--hemicube-res", res, "--json"};
    a.insert(a.end(), common.begin(), common.end());
    CliRun r = run(a);
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(r.out);
  };
  const auto lo = bake("64"), hi = bake("128");
  double worst = 0.0;
  for (size_t n = 0; n < lo["nodes"].size(); ++n)
    for (int c = 0; c < 3; ++c) {
      const double a = lo["nodes"][n]["radiosity"][c].get<double>(),
                   b = hi["nodes"][n]["radiosity"][c].get<double>();
      worst = std::max(worst, std::abs(a - b) / b);
    }
  EXPECT_NEAR(runs[0]["node_error_max"].get<double>(), worst, 1e-12 * worst);
  for (const char* bad :
       {"hemicube=64", "hemicube-res=63", "patch-size=0.1,x", "tolerance", "supersample=9"})
    EXPECT_EQ(run({"sweep", cornell(), "--vary", bad, "--quiet"}).code, 2) << bad;
  EXPECT_EQ(run({"sweep", cornell(), "--quiet"}).code, 2);  // --vary is required
}

TEST(Cli, QualityPresetsSetDefaultsAndExplicitOptionsWin) {
  auto patches = [&](const char* q) {
    CliRun r = run({"info", cornell(), "--quality", q, "--json", "--quiet"});
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(r.out)["scene"]["patches"].get<int>();
  };
  EXPECT_LT(patches("preview"), patches("production"));
  EXPECT_LT(patches("production"), patches("reference"));
  CliRun b =
      run({"bake", cornell(), "--quality", "preview", "--hemicube-res", "96", "--json", "--quiet"});
  ASSERT_EQ(b.code, 0) << b.err;
  const auto j = nlohmann::json::parse(b.out);
  EXPECT_EQ(j["settings"]["quality"], "preview");
  EXPECT_EQ(j["settings"]["hemicube_res"], 96);               // explicit wins
  EXPECT_EQ(j["settings"]["tolerance"].get<double>(), 1e-2);  // the preset's
  EXPECT_EQ(run({"bake", cornell(), "--quality", "best", "--quiet"}).code, 2);
  // The checking preset takes every row from a hemicube (no Monte Carlo rows), unless told.
  auto sampled = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {"bake",           cornell(), "--quality",      "reference",
                                     "--patch-size",   "0.1",     "--hemicube-res", "32",
                                     "--no-lightmaps", "--json",  "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    CliRun r = run(args);
    EXPECT_EQ(r.code, 0) << r.err;
    return nlohmann::json::parse(r.out)["settings"]["sampled_rows"].get<double>();
  };
  EXPECT_EQ(sampled({}), 0.0);
  EXPECT_EQ(sampled({"--sampled-rows", "0.001"}), 1e-3);
}

// `baker reference`: the SPEC's node keys with standard errors, reference.json written, the
// same answer for the same seed, and bad options refused as usage errors.
TEST(Cli, ReferenceReportsNodesWithStandardErrors) {
  const std::string dir = tempDir();
  CliRun r = run({"reference", cornell(), "--samples", "2000", "--seed", "3", "-o", dir, "--json",
                  "--quiet", "--texel-samples", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["nodes"].size(), 8u);
  for (const auto& n : j["nodes"]) {
    for (const char* key : {"irradiance", "radiosity", "irradiance_stderr", "radiosity_stderr"})
      ASSERT_EQ(n[key].size(), 3u) << key;
    EXPECT_EQ(n["samples"], 2000);
  }
  EXPECT_EQ(j["reference"]["seed"], 3);
  EXPECT_TRUE(std::filesystem::exists(dir + "/reference.json"));
  // The reference lightmaps: one H and one standard-error page per atlas page of a default bake.
  const auto& lm = j["reference"]["lightmap"];
  EXPECT_GT(lm["texels"].get<uint64_t>(), 100000u);
  EXPECT_EQ(lm["paths_per_texel"], 2);
  EXPECT_TRUE(std::filesystem::exists(dir + "/reference_0.exr"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/reference_stderr_0.exr"));
  CliRun again = run({"reference", cornell(), "--samples", "2000", "--seed", "3", "--json",
                      "--quiet", "--threads", "1"});
  const auto k = nlohmann::json::parse(again.out);
  EXPECT_EQ(k["nodes"][0]["radiosity"], j["nodes"][0]["radiosity"]);
  EXPECT_EQ(run({"reference", cornell(), "--samples", "-3"}).code, 2);
  EXPECT_EQ(run({"reference", cornell() + ".missing"}).code, 3);
}

TEST(Cli, SolversAgreeAtDefaultsWithAndWithoutLightmaps) {
  // Issue 12: progressive refinement (raw rows, shooting) and Gauss-Seidel (balanced matrix,
  // gathering) solve one system, so at default settings their node B must agree within 0.2%
  // (measured 0.12%: progressive stops at 1e-4 of the emitted flux unshot, about 0.02% of B
  // here, and the rows' residual non-reciprocity that the balancing removes does the rest).
  // And --no-lightmaps solves the same patches as a full bake: once it skipped the contact
  // test (no shadow ray needed an occluder), and the short block came out 0.9% darker. They are
  // no longer bit-identical: with lightmaps the patches take their direct light from the texels'
  // points (lightmap.h, TexelDirect), without from their own 2 x 2 / 4 x 4 Gauss points, which
  // put the floor 0.14% below a 16 x 16 grid per patch (the texels' agree with it to 0.02%);
  // measured up to 0.11% apart (the floor), so 0.25%, under a third of the old failure.
  CliRun full = run({"bake", cornell(), "--json", "--quiet"});
  CliRun plain = run({"bake", cornell(), "--no-lightmaps", "--json", "--quiet"});
  CliRun gs =
      run({"bake", cornell(), "--no-lightmaps", "--solver", "gauss-seidel", "--json", "--quiet"});
  // --balance-rows: progressive's rows balanced as Gauss-Seidel's are, then its sweeps: the same
  // answer to within the two stopping rules (each stops when a sweep changed B by 1e-4 of the
  // largest reflected B, and the tail after that is a few times it; measured 7e-5): 5e-4.
  CliRun balanced =
      run({"bake", cornell(), "--no-lightmaps", "--balance-rows", "--json", "--quiet"});
  for (const CliRun* r : {&full, &plain, &gs, &balanced}) ASSERT_EQ(r->code, 0) << r->err;
  const auto jf = nlohmann::json::parse(full.out), jp = nlohmann::json::parse(plain.out),
             jg = nlohmann::json::parse(gs.out), jb = nlohmann::json::parse(balanced.out);
  EXPECT_TRUE(jb["solver"]["reciprocity"]["balanced"].get<bool>());
  EXPECT_FALSE(jp["solver"].contains("reciprocity"));
  ASSERT_EQ(jf["nodes"].size(), jp["nodes"].size());
  ASSERT_EQ(jg["nodes"].size(), jp["nodes"].size());
  for (size_t n = 0; n < jp["nodes"].size(); ++n) {
    SCOPED_TRACE(jp["nodes"][n]["name"].get<std::string>());
    for (int c = 0; c < 3; ++c) {
      const double p = jp["nodes"][n]["radiosity"][c].get<double>();
      EXPECT_NEAR(jf["nodes"][n]["radiosity"][c].get<double>(), p, 0.0025 * p);
      if (jp["nodes"][n]["emission"][c].get<double>() > 0.0) continue;
      const double g = jg["nodes"][n]["radiosity"][c].get<double>();
      EXPECT_NEAR(g, p, 0.002 * p);
      EXPECT_NEAR(jb["nodes"][n]["radiosity"][c].get<double>(), g, 5e-4 * g);
    }
  }
}

// `sweep --reference pathtrace`: node errors against the path tracer, exactly what `baker
// reference` (same paths: seed 1, the same count) and a bake give when compared by hand over the
// non-emitting nodes; the report says which reference it used.
TEST(Cli, SweepAgainstThePathTracer) {
  const std::vector<std::string> common = {"--patch-size", "0.1",     "--texel-size",
                                           "0.02",         "--quiet", "--json"};
  std::vector<std::string> args = {"sweep",
                                   cornell(),
                                   "--vary",
                                   "hemicube-res=64",
                                   "--reference",
                                   "pathtrace",
                                   "--reference-samples",
                                   "3000"};
  args.insert(args.end(), common.begin(), common.end());
  CliRun sw = run(args);
  ASSERT_EQ(sw.code, 0) << sw.err;
  const auto j = nlohmann::json::parse(sw.out);
  EXPECT_EQ(j["sweep"]["reference_method"], "pathtrace");
  const auto& r0 = j["sweep"]["runs"][0];
  EXPECT_FALSE(r0["reference"].get<bool>());
  EXPECT_TRUE(r0.contains("texel_error_p95"));
  CliRun ref =
      run({"reference", cornell(), "--samples", "3000", "--seed", "1", "--json", "--quiet"});
  ASSERT_EQ(ref.code, 0) << ref.err;
  std::vector<std::string> b = {"bake", cornell(), "--hemicube-res", "64"};
  b.insert(b.end(), common.begin(), common.end());
  CliRun bk = run(b);
  ASSERT_EQ(bk.code, 0) << bk.err;
  const auto rj = nlohmann::json::parse(ref.out), bj = nlohmann::json::parse(bk.out);
  double worst = 0.0;
  for (const auto& rn : rj["nodes"]) {
    if (rn["emission"][0].get<double>() > 0.0) continue;
    for (const auto& bn : bj["nodes"])
      if (bn["name"] == rn["name"])
        for (int c = 0; c < 3; ++c) {
          const double t = rn["radiosity"][c].get<double>();
          worst = std::max(worst, std::abs(bn["radiosity"][c].get<double>() - t) / t);
        }
  }
  EXPECT_NEAR(r0["node_error_max"].get<double>(), worst, 1e-12 * worst);
  EXPECT_EQ(
      run({"sweep", cornell(), "--vary", "hemicube-res=64", "--reference", "exact", "--quiet"})
          .code,
      2);
}
