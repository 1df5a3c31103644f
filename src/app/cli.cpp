// Command-line front end over CLI11. Each option is declared once with its type, default,
// range and help; --help text comes from those declarations.
#include "app/cli.h"

#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <set>
#include <sstream>

#include "app/bake.h"
#include "app/info.h"
#include "app/progress.h"
#include "app/reference_cmd.h"
#include "bspray/occluder.h"
#include "common/error.h"
#include "common/gl_api.h"
#include "common/parallel.h"
#include "hemicube/hemicube.h"
#include "lightmap/lightmap.h"
#include "pipeline/pipeline.h"

namespace baker {
namespace {

// Defaults are the library's own (its settings structs); the CLI restates none of them.
const PatchSettings kPatch;
const FormFactorSettings kFormFactors;
const SolverSettings kSolver;
const LightmapSettings kLightmap;
const OutputSettings kOutput;
const RefinementSettings kRefinement;

struct Options {
  std::string level;
  double patchSize = kPatch.patchSize;
  double maxReflectance = kPatch.maxReflectance;
  bool json = false;
  bool quiet = false;
  std::string method = toString(kFormFactors.method);
  int hemicubeRes = kFormFactors.resolution;
  int samples = 0;  // 0: the method's default (1 hemicube; 4 = 2 x 2 points for raycast)
  bool noRotate = !kFormFactors.rotate;
  double sampledRows = kFormFactors.sampledRowShare;
  uint32_t sampledRowRays = kFormFactors.sampledRowRays;
  uint64_t seed = kFormFactors.seed;
  unsigned threads = 0;
  std::string solver = toString(kSolver.method);
  double tolerance = kSolver.tolerance;
  uint64_t maxIterations = kSolver.maxIterations;
  bool noAmbient = !kSolver.ambient;
  bool balanceRows = kSolver.balanceRows;
  double overshoot = kSolver.overshoot;
  double linkTolerance = kSolver.linkTolerance;
  int refine = kRefinement.passes;
  double refineThreshold = kRefinement.threshold;
  std::string shadows = toString(ShadowMethod::Auto);
  std::string saveBsp, loadBsp;
  std::vector<std::string> wads;
  bool simulateAll = false;
  double maxMatrixMemoryGB = 0.0;
  std::string outDir;
  double texelSize = kLightmap.texelSize;
  int supersample = kLightmap.supersample;
  int padding = kLightmap.padding;
  int maxLightmapSize = kLightmap.maxSize;
  int atlasSize = kLightmap.atlasSize;
  int emitterPoints = kLightmap.emitterPoints;
  int gatherRays = kLightmap.gatherRays;
  double gatherSpacing = kLightmap.gatherSpacing;
  int gatherPasses = kLightmap.gatherPasses;
  double exposure = kOutput.exposure;
  bool perSurface = kOutput.perSurface;
  bool noLightmaps = false;
  std::vector<std::string> vary;
  std::string quality = "production";
  double patchesPerLevel = kPatch.patchesPerLevel, texelsPerLevel = kLightmap.texelsPerLevel;
  uint64_t referenceSamples = 0;  // 0: until 0.1% standard error per node
  std::string sweepReference = "finest";
  uint64_t texelSamples = 64;
};

// --quality presets (docs/measurements.md, "Presets", shows the sweeps they come from). A
// preset sets the defaults; an option given on the command line still wins. "production" is the
// library's defaults.
struct Preset {
  const char* name;
  double patchesPerLevel;
  int hemicubeRes;
  double tolerance, texelsPerLevel;
  int supersample, emitterPoints;
  double sampledRows;  // reference: 0, every row a hemicube (a checking preset takes no noise)
  int gatherRays;      // preview: 0, the indirect field alone (a third of a Cornell bake's time)
};
const Preset kPresets[] = {
    {"preview", 250, 64, 1e-2, 32768, 1, 4, kFormFactors.sampledRowShare, 0},
    {"production", kPatch.patchesPerLevel, kFormFactors.resolution, kSolver.tolerance,
     kLightmap.texelsPerLevel, kLightmap.supersample, kLightmap.emitterPoints,
     kFormFactors.sampledRowShare, kLightmap.gatherRays},
    {"reference", 8000, 256, 1e-5, 524288, 2, 16, 0.0, 1024}};

void applyQuality(Options& o, const CLI::App* cmd) {
  const Preset* p = nullptr;
  for (const Preset& q : kPresets)
    if (o.quality == q.name) p = &q;
  if (!p)
    throw UsageError("unknown --quality '" + o.quality +
                     "' (use preview, production or reference)");
  auto unset = [&](const char* opt) {
    try {
      return cmd->count(opt) == 0;
    } catch (const CLI::OptionNotFound&) {
      return false;  // the command has no such option
    }
  };
  o.patchesPerLevel = p->patchesPerLevel;
  o.texelsPerLevel = p->texelsPerLevel;
  if (unset("--hemicube-res")) o.hemicubeRes = p->hemicubeRes;
  if (unset("--tolerance")) o.tolerance = p->tolerance;
  if (unset("--supersample")) o.supersample = p->supersample;
  if (unset("--emitter-points")) o.emitterPoints = p->emitterPoints;
  if (unset("--sampled-rows")) o.sampledRows = p->sampledRows;
  if (unset("--gather-rays")) o.gatherRays = p->gatherRays;
}

// CLI11's PositiveNumber lets NaN through (every comparison with NaN is false).
const CLI::Validator kFinitePositive(
    [](std::string& v) -> std::string {
      double x = 0.0;
      try {
        x = std::stod(v);
      } catch (...) {
        return "not a number: " + v;
      }
      return std::isfinite(x) && x > 0.0 ? std::string() : "must be a finite number above 0: " + v;
    },
    "POSITIVE");

void addLevel(CLI::App* cmd, Options& o) {
  cmd->add_option("LEVEL", o.level, "Level file (.gltf, .glb, or a Quake .map)")->required();
  cmd->add_option(
      "--wad", o.wads,
      "Quake .map: a texture WAD2 to use instead of the map's \"wad\" key (repeatable)");
}
void addPatchOptions(CLI::App* cmd, Options& o) {
  cmd->add_option("--patch-size", o.patchSize,
                  "Largest patch edge in level units (default: sqrt(area / 1000), / 250 for "
                  "--quality preview, / 8000 for reference; reported)")
      ->check(kFinitePositive);
  cmd->add_option("--max-reflectance", o.maxReflectance,
                  "Reflectance above this is clamped, with a warning")
      ->check(CLI::Range(0.0, 0.999999))
      ->capture_default_str();
  cmd->add_flag("--quiet", o.quiet, "No progress output and no warnings on stderr");
  cmd->add_option("--quality", o.quality,
                  "Preset defaults: preview (fast), production, or reference (slow, for checking); "
                  "explicit options win")
      ->check(CLI::IsMember({"preview", "production", "reference"}))
      ->capture_default_str();
}

void addFormFactorOptions(CLI::App* cmd, Options& o, const char* methodFlag) {
  cmd->add_option(methodFlag, o.method,
                  "Form factors: hemicube (software), osmesa, or raycast (reference)")
      ->check(CLI::IsMember({"hemicube", "osmesa", "raycast"}))
      ->capture_default_str();
  cmd->add_option("--hemicube-res", o.hemicubeRes, "Hemicube pixels along a full face (even)")
      ->check(CLI::Range(2, 8192))
      ->capture_default_str();
  cmd->add_option(
         "--samples", o.samples,
         "Hemicubes per patch on a k x k sub-grid (1, 4, 9, ...); raycast: points per patch "
         "(default 1; raycast 4)")
      ->check(CLI::Range(1, 256));
  CLI::Option* noRotate = cmd->add_flag(
      "--no-rotate", o.noRotate,
      "Do not turn the hemicubes (by default each is turned by a random angle about its normal, "
      "against coherent aliasing of small sources)");
  cmd->add_flag("--rotate")
      ->description("Turn each hemicube by a random angle about its normal (the default)")
      ->excludes(noRotate);
  cmd->add_option("--seed", o.seed, "Seed for the rotations")->capture_default_str();
  cmd->add_option("--threads", o.threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, 1024));
}

FormFactorSettings formFactorSettings(const Options& o) {
  FormFactorSettings fs;
  fs.method = parseFormFactorMethod(o.method);
  if (o.hemicubeRes % 2 != 0)
    throw SettingError("hemicube_res", fmt::format("{} must be even", o.hemicubeRes));
  fs.resolution = o.hemicubeRes;
  fs.samples = o.samples > 0 ? o.samples : (fs.method == FormFactorMethod::Raycast ? 4 : 1);
  subSampleGrid(fs.samples);
  fs.rotate = !o.noRotate;
  fs.sampledRowShare = o.sampledRows;
  fs.sampledRowRays = o.sampledRowRays;
  fs.seed = o.seed;
  return fs;
}

void addSolverOptions(CLI::App* cmd, Options& o, bool chooseSolver) {
  if (chooseSolver)
    cmd->add_option("--solver", o.solver,
                    "progressive (shooting), gauss-seidel (full matrix) or hierarchical (links "
                    "between clusters, refined where their error matters)")
        ->check(CLI::IsMember({"progressive", "gauss-seidel", "hierarchical"}))
        ->capture_default_str();
  cmd->add_option("--tolerance", o.tolerance,
                  "Progressive: stop below this unshot/emitted flux; Gauss-Seidel: below this max "
                  "dB / max B")
      ->check(CLI::Range(1e-15, 1.0))
      ->capture_default_str();
  cmd->add_option("--max-iterations", o.maxIterations,
                  "Stop after this many shots or sweeps (0 = 100 x patches)")
      ->capture_default_str();
  cmd->add_flag("--no-ambient", o.noAmbient,
                "Progressive: do not add the ambient term to an unconverged result");
  cmd->add_flag("--balance-rows", o.balanceRows,
                "Progressive: once converged, balance every row for reciprocity and finish with "
                "Gauss-Seidel sweeps (the answer and exact furnace of Gauss-Seidel, at its cost)");
  cmd->add_option("--overshoot", o.overshoot,
                  "Progressive: shoot this times the unshot light (over-relaxation)")
      ->check(CLI::Range(1.0, 1.9))
      ->capture_default_str();
  cmd->add_option("--sampled-rows", o.sampledRows,
                  "Progressive, software hemicube: a shooter with less than this share of the "
                  "emitted flux gets its row from rays (as many as its light calls for) instead "
                  "of a hemicube (0: every row from a hemicube)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--sampled-row-rays", o.sampledRowRays,
                  "Rays of a sampled row at that share (fewer in proportion below it): more rays, "
                  "less noise")
      ->check(CLI::Range(1u, 1u << 24))
      ->capture_default_str();
  cmd->add_option("--link-tolerance", o.linkTolerance,
                  "Hierarchical: refine a link while its irradiance error may exceed this times "
                  "its receiver's own irradiance")
      ->check(CLI::Range(1e-9, 10.0))
      ->capture_default_str();
  cmd->add_option("--refine", o.refine,
                  "Error-driven refinement: after the solve, cut into 2 x 2 patches the grid "
                  "cells where the indirect light jumps between neighbouring patches and solve "
                  "again; 2: once more, to 4 x 4 (0: off; the plan still says where it would "
                  "split)")
      ->check(CLI::Range(0, 2))
      ->capture_default_str();
  cmd->add_option("--refine-threshold", o.refineThreshold,
                  "Split a grid cell where its surface's indirect irradiance jumps between "
                  "neighbouring patches by more than this share of the surface's mean")
      ->check(CLI::Range(1e-3, 100.0))
      ->capture_default_str();
  cmd->add_option("--shadows", o.shadows,
                  "Shadow rays of texels and punctual lights: bsp, embree, or auto (none where "
                  "nothing can shadow, bsp if the level is closed, else embree)")
      ->check(CLI::IsMember({"bsp", "embree", "auto"}))
      ->capture_default_str();
  cmd->add_flag("--simulate-all", o.simulateAll,
                "Run every stage even where the plan would skip it (for checking)");
  cmd->add_option("--save-bsp", o.saveBsp, "Write the solid BSP built for shadows to this file");
  cmd->add_option("--load-bsp", o.loadBsp,
                  "Use a BSP saved by --save-bsp for this level instead of building one");
  cmd->add_option("--max-matrix-memory", o.maxMatrixMemoryGB,
                  "Gauss-Seidel: largest matrix in GB (default half the RAM)")
      ->check(CLI::Range(1e-6, 1e6));
}

void addLightmapOptions(CLI::App* cmd, Options& o) {
  cmd->add_option("--texel-size", o.texelSize,
                  "Lightmap texel edge in level units (default: sqrt(area / 2^17); 2^15 preview, "
                  "2^19 reference; reported)")
      ->check(kFinitePositive);
  cmd->add_option("--supersample", o.supersample,
                  "N x N sample points per texel (antialiased shadow edges)")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  cmd->add_option("--padding", o.padding,
                  "Border texels around each surface's lightmap, filled by dilation")
      ->check(CLI::Range(0, 16))
      ->capture_default_str();
  cmd->add_option("--max-lightmap-size", o.maxLightmapSize,
                  "Longest side of one surface's lightmap in texels; larger surfaces get coarser "
                  "texels, with a warning")
      ->check(CLI::Range(1, 16384))
      ->capture_default_str();
  cmd->add_option(
         "--atlas-size", o.atlasSize,
         "Atlas page side in texels (default: the smallest power of two that fits, at most 4096)")
      ->check(CLI::Range(16, 16384));
  cmd->add_option("--emitter-points", o.emitterPoints,
                  "Visibility points per emitting surface for direct light per point: texels (soft "
                  "shadows) and the patches' first bounce")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd->add_option("--gather-rays", o.gatherRays,
                  "Final gather: rays per record of the texels' indirect light, to the nearest "
                  "square (0: none, the patches' interpolated field alone)")
      ->check(CLI::Range(0, kMaxGatherRays))
      ->capture_default_str();
  cmd->add_option("--gather-spacing", o.gatherSpacing,
                  "Final gather: a record reaches this times the mean distance of what its rays "
                  "met (smaller: more records)")
      ->check(CLI::Range(1e-3, 1.0))
      ->capture_default_str();
  cmd->add_option("--gather-passes", o.gatherPasses,
                  "Final gather: passes over the records' rays (each reads the texels the last "
                  "one corrected)")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  cmd->add_option("--exposure", o.exposure,
                  "Tone-mapping scale for the PNGs, the baked .glb and the preview (default: "
                  "automatic, reported)")
      ->check(kFinitePositive);
  cmd->add_flag("--per-surface", o.perSurface,
                "Also write one EXR and PNG per surface under OUTDIR/surfaces/");
  cmd->add_flag("--no-lightmaps", o.noLightmaps,
                "Solve the patches only: no texels and no image or .glb files");
}

// Everything a bake is computed with: `bake` and `sweep` take the same options.
void addBakeOptions(CLI::App* cmd, Options& o) {
  addLevel(cmd, o);
  addPatchOptions(cmd, o);
  addFormFactorOptions(cmd, o, "--formfactors");
  addSolverOptions(cmd, o, true);
  addLightmapOptions(cmd, o);
}

PatchSettings patchSettings(const Options& o) {
  PatchSettings ps;
  ps.patchSize = o.patchSize;
  ps.patchesPerLevel = o.patchesPerLevel;
  ps.maxReflectance = o.maxReflectance;
  return ps;
}

BakeSettings bakeSettings(const Options& o) {
  BakeSettings b;
  b.level = o.level;
  b.wads = o.wads;
  b.output.outDir = o.outDir;
  b.patch = patchSettings(o);
  b.formFactors = formFactorSettings(o);
  b.solver.method = parseSolverMethod(o.solver);
  b.solver.tolerance = o.tolerance;
  b.solver.maxIterations = o.maxIterations;
  b.solver.ambient = !o.noAmbient;
  b.solver.balanceRows = o.balanceRows;
  b.solver.overshoot = o.overshoot;
  b.solver.linkTolerance = o.linkTolerance;
  b.refinement.passes = o.refine;
  b.refinement.threshold = o.refineThreshold;
  b.shadows = parseShadowMethod(o.shadows);
  b.saveBsp = o.saveBsp;
  b.simulateAll = o.simulateAll;
  b.loadBsp = o.loadBsp;
  b.solver.maxMatrixBytes = o.maxMatrixMemoryGB * 1e9;
  b.lightmaps = !o.noLightmaps;
  b.lightmap.texelSize = o.texelSize;
  b.lightmap.texelsPerLevel = o.texelsPerLevel;
  b.lightmap.supersample = o.supersample;
  b.lightmap.padding = o.padding;
  b.lightmap.maxSize = o.maxLightmapSize;
  b.lightmap.atlasSize = o.atlasSize;
  b.lightmap.emitterPoints = o.emitterPoints;
  b.lightmap.gatherRays = o.gatherRays;
  b.lightmap.gatherSpacing = o.gatherSpacing;
  b.lightmap.gatherPasses = o.gatherPasses;
  b.output.exposure = o.exposure;
  b.output.perSurface = o.perSurface;
  b.quality = o.quality;
  return b;
}

// Library text names settings by their report keys in backticks (error.h settingName); the
// user sees the flag that sets each: `texel_size` -> --texel-size, where baker has that flag.
struct FlagNames {
  std::set<std::string> flags;  // every long option of every command, "--texel-size"
  std::string operator()(const std::string& text) const {
    std::string out;
    size_t at = 0;
    for (size_t open; (open = text.find('`', at)) != std::string::npos;) {
      const size_t close = text.find('`', open + 1);
      if (close == std::string::npos) break;
      std::string flag = "--" + text.substr(open + 1, close - open - 1);
      std::replace(flag.begin(), flag.end(), '_', '-');
      out += text.substr(at, open - at);
      out += flags.count(flag) ? flag : text.substr(open + 1, close - open - 1);
      at = close + 1;
    }
    return out + text.substr(at);
  }
};

// Everything a command's run needs from the terminal: progress bars, warnings with flags.
struct Terminal {
  std::ostream& err;
  const FlagNames& names;
  bool quiet;
  std::string level;
  PhaseBars bars{err, !quiet};
  RunContext context(unsigned threads) {
    RunContext ctx;
    ctx.threads = threads;
    ctx.progress = [this](const char* phase, size_t done, size_t total) {
      return bars.update(phase, done, total);
    };
    ctx.warn = [this](const std::string& w) {
      if (!quiet) err << "baker: warning: " << level << ": " << names(w) << "\n";
    };
    return ctx;
  }
};

int runInfo(const Options& o, Terminal& term, std::ostream& out) {
  Scene scene = prepareScene(o.level, patchSettings(o), o.wads);
  const RunContext ctx = term.context(o.threads);
  for (const std::string& w : scene.warnings) ctx.warning(w);
  printInfo(scene, o.json, out);
  return 0;
}

int runFormFactors(const Options& o, Terminal& term, std::ostream& out) {
  const FormFactorSettings fs = formFactorSettings(o);  // usage errors before any work
  Scene scene = prepareScene(o.level, patchSettings(o), o.wads);
  const RunContext ctx = term.context(o.threads);
  for (const std::string& w : scene.warnings) ctx.warning(w);
  FormFactorMatrix m = computeFormFactorMatrix(scene.patches, fs, scene.level.size(), ctx.threads,
                                               ctx.phase("form factors"));
  term.bars.finish();
  printFormFactors(scene, fs, m, o.json, out);
  return 0;
}

// A report as JSON, or its summary (settings named by their flags) and what was written.
void printReport(const Options& o, const nlohmann::json& report, bool isBake, std::ostream& out,
                 const FlagNames& names) {
  if (o.json) {
    out << report.dump(2) << "\n";
    return;
  }
  if (!isBake) {
    printCompareSummary(report, out);
    if (!o.outDir.empty())
      out << "wrote " << o.outDir << "/report.json and " << o.outDir << "/convergence.svg\n";
    return;
  }
  std::ostringstream summary;
  printBakeSummary(report, summary);
  out << names(summary.str());
  if (o.outDir.empty())
    out << "nothing written: give -o OUTDIR for the lightmaps, baked.glb, preview.png and "
           "report.json\n";
  else if (report.contains("lightmaps") && report["lightmaps"].contains("files"))
    out << "wrote " << o.outDir
        << "/: preview.png (look here first), baked.glb (open in any glTF viewer), "
        << report["lightmaps"]["pages"].get<int>()
        << " atlas page(s) lightmap_N.exr/.png, report.json"
        << (report["plan"].contains("leak") ? ", leak.pts and leak.gltf (where light gets out)"
                                            : "")
        << "\n";
  else
    out << "wrote " << o.outDir << "/report.json"
        << (report["plan"].contains("leak") ? ", leak.pts, leak.gltf" : "") << "\n";
}

int runBakeCmd(const Options& o, Terminal& term, std::ostream& out, bool isBake) {
  if (!isBake && o.refine > 0)
    throw UsageError(
        "--refine: compare solves one set of patches with every solver; refine with bake");
  const BakeSettings settings = bakeSettings(o);
  const RunContext ctx = term.context(o.threads);
  const nlohmann::json report = isBake ? runBake(settings, ctx) : runCompare(settings, ctx);
  term.bars.finish();
  printReport(o, report, isBake, out, term.names);
  return 0;
}

// The settings `baker sweep` can vary, by option name, and how each is copied.
struct SweepField {
  const char* name;
  void (*copy)(BakeSettings& to, const BakeSettings& from);
};
const SweepField kSweepFields[] = {
    {"hemicube-res",
     [](BakeSettings& t, const BakeSettings& f) {
       t.formFactors.resolution = f.formFactors.resolution;
     }},
    {"samples",
     [](BakeSettings& t, const BakeSettings& f) { t.formFactors.samples = f.formFactors.samples; }},
    {"patch-size",
     [](BakeSettings& t, const BakeSettings& f) { t.patch.patchSize = f.patch.patchSize; }},
    {"tolerance",
     [](BakeSettings& t, const BakeSettings& f) { t.solver.tolerance = f.solver.tolerance; }},
    {"texel-size",
     [](BakeSettings& t, const BakeSettings& f) { t.lightmap.texelSize = f.lightmap.texelSize; }},
    {"supersample", [](BakeSettings& t,
                       const BakeSettings& f) { t.lightmap.supersample = f.lightmap.supersample; }},
    {"emitter-points",
     [](BakeSettings& t, const BakeSettings& f) {
       t.lightmap.emitterPoints = f.lightmap.emitterPoints;
     }},
    {"gather-rays",
     [](BakeSettings& t, const BakeSettings& f) { t.lightmap.gatherRays = f.lightmap.gatherRays; }},
    {"gather-spacing",
     [](BakeSettings& t, const BakeSettings& f) {
       t.lightmap.gatherSpacing = f.lightmap.gatherSpacing;
     }},
    {"gather-passes",
     [](BakeSettings& t, const BakeSettings& f) {
       t.lightmap.gatherPasses = f.lightmap.gatherPasses;
     }},
    {"refine",
     [](BakeSettings& t, const BakeSettings& f) { t.refinement.passes = f.refinement.passes; }},
    {"refine-threshold",
     [](BakeSettings& t, const BakeSettings& f) {
       t.refinement.threshold = f.refinement.threshold;
     }},
    {"sampled-rows",
     [](BakeSettings& t, const BakeSettings& f) {
       t.formFactors.sampledRowShare = f.formFactors.sampledRowShare;
     }},
    {"sampled-row-rays",
     [](BakeSettings& t, const BakeSettings& f) {
       t.formFactors.sampledRowRays = f.formFactors.sampledRowRays;
     }},
};

// One sweep value, checked exactly as the same option on the command line: parsed by the bake
// command's own declarations (range validators) and turned into settings by bakeSettings (even
// hemicube resolutions, square sample counts), then copied into `s`.
void applySweepValue(BakeSettings& s, const std::string& name, double v) {
  Options o;
  CLI::App app;
  addBakeOptions(&app, o);
  std::vector<std::string> args = {"--" + name + "=" + fmt::format("{}", v), "LEVEL"};
  std::reverse(args.begin(), args.end());  // CLI11 parses a reversed vector
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    throw UsageError(fmt::format("--vary {}={:g}: {}", name, v, e.what()));
  }
  BakeSettings b;
  try {
    b = bakeSettings(o);
  } catch (const UsageError& e) {
    throw UsageError(fmt::format("--vary {}={:g}: {}", name, v, e.what()));
  }
  for (const SweepField& f : kSweepFields)
    if (name == f.name) return f.copy(s, b);
  throw UsageError("--vary: '" + name + "' cannot be varied");
}

int runReferenceCmd(const Options& o, Terminal& term, std::ostream& out) {
  ReferenceRun run;
  run.level = o.level;
  run.wads = o.wads;
  run.settings.samplesPerNode = o.referenceSamples;
  run.settings.seed = o.seed;
  run.settings.maxReflectance = o.maxReflectance;
  run.outDir = o.outDir;
  run.texelSamples = o.texelSamples;
  const nlohmann::json report = runReference(run, term.context(o.threads));
  term.bars.finish();
  if (o.json)
    out << report.dump(2) << "\n";
  else
    printReferenceSummary(report, out);
  if (!o.outDir.empty() && !o.json)
    out << "wrote " << o.outDir << "/reference.json"
        << (report["reference"].contains("lightmap") ? ", reference_N.exr, reference_stderr_N.exr"
                                                     : "")
        << "\n";
  return 0;
}

int runSweepCmd(const Options& o, Terminal& term, std::ostream& out) {
  std::vector<SweepAxis> axes;
  for (const std::string& v : o.vary) axes.push_back(parseSweepAxis(v));
  const RunContext ctx = term.context(o.threads);
  SweepReference reference;
  reference.pathTrace = o.sweepReference == "pathtrace";
  reference.samples = o.referenceSamples;
  const nlohmann::json report =
      runSweep(bakeSettings(o), axes, applySweepValue, ctx, o.quiet, term.err, reference);
  if (o.json)
    out << report.dump(2) << "\n";
  else {
    printSweepSummary(report, out);
    if (!o.outDir.empty())
      out << "wrote " << o.outDir << "/sweep.json and " << o.outDir << "/sweep.svg\n";
  }
  return 0;
}

}  // namespace

int runCli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  CLI::App app{"baker: radiosity preprocessor and lightmap baker for glTF levels", "baker"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "baker 0.1.0");
  Options o;

  CLI::App* info = app.add_subcommand("info", "What the level holds, and the plan");
  addLevel(info, o);
  addPatchOptions(info, o);
  info->add_flag("--json", o.json, "Print one JSON object instead of text");

  CLI::App* ff = app.add_subcommand("formfactors", "The node-to-node form-factor matrix");
  addLevel(ff, o);
  addPatchOptions(ff, o);
  addFormFactorOptions(ff, o, "--method,--formfactors");
  ff->add_flag("--json", o.json, "Print one JSON object instead of a table");

  CLI::App* bake = app.add_subcommand(
      "bake",
      "The whole job: solve, bake lightmaps, write images, baked.glb, preview.png, report.json");
  addBakeOptions(bake, o);
  bake->add_option("-o,--output", o.outDir, "Output directory (created if missing)");
  bake->add_flag("--json", o.json, "Print report.json to stdout too");

  CLI::App* compare = app.add_subcommand(
      "compare", "Progressive refinement and Gauss-Seidel on the same form factors");
  addLevel(compare, o);
  addPatchOptions(compare, o);
  addFormFactorOptions(compare, o, "--formfactors");
  addSolverOptions(compare, o, false);
  compare->add_option("-o,--output", o.outDir,
                      "Output directory for report.json and convergence.svg");
  compare->add_flag("--json", o.json, "Print the report as JSON");

  CLI::App* sweep = app.add_subcommand(
      "sweep", "What accuracy costs in time: bake for each setting, error against the finest");
  addBakeOptions(sweep, o);
  sweep
      ->add_option("--vary", o.vary,
                   "NAME=V1,V2,... with NAME one of hemicube-res, patch-size, tolerance, "
                   "texel-size, supersample, samples, "
                   "emitter-points, refine, refine-threshold, sampled-rows, sampled-row-rays, "
                   "gather-rays, gather-spacing, gather-passes; several make a grid")
      ->required();
  sweep
      ->add_option("--reference", o.sweepReference,
                   "What errors are measured against: finest (the finest combination) or "
                   "pathtrace (ground truth by the path tracer, as `baker reference`)")
      ->check(CLI::IsMember({"finest", "pathtrace"}))
      ->capture_default_str();
  sweep->add_option("--reference-samples", o.referenceSamples,
                    "With --reference pathtrace: paths per node and per probe (default 0: nodes "
                    "to 0.1% standard error, 65536 per probe)");
  sweep->add_option("-o,--output", o.outDir, "Output directory for sweep.json and sweep.svg");
  sweep->add_flag("--json", o.json, "Print the sweep report as JSON");

  CLI::App* reference = app.add_subcommand(
      "reference", "Ground truth by path tracing: per node H and B with standard errors");
  addLevel(reference, o);
  reference
      ->add_option("--samples", o.referenceSamples,
                   "Paths per node, each from its own uniform point on the node (default 0: "
                   "until every node's B has a relative standard error of 0.1%, at most 2^24)")
      ->check(CLI::Range(uint64_t(0), uint64_t(1) << 40));
  reference->add_option("--seed", o.seed, "Seed of the random numbers")->capture_default_str();
  reference->add_option("--threads", o.threads, "Worker threads (0 = all cores)")
      ->check(CLI::Range(0, 1024));
  reference
      ->add_option("--max-reflectance", o.maxReflectance,
                   "Reflectance above this is clamped, as the bake clamps it")
      ->check(CLI::Range(0.0, 0.999999))
      ->capture_default_str();
  reference->add_flag("--quiet", o.quiet, "No progress output and no warnings on stderr");
  reference->add_option("-o,--output", o.outDir,
                        "Output directory for reference.json and the reference lightmaps "
                        "(reference_N.exr, reference_stderr_N.exr, a default bake's atlas)");
  reference
      ->add_option("--texel-samples", o.texelSamples,
                   "With -o: paths per lightmap texel (0: no reference lightmaps)")
      ->capture_default_str();
  reference->add_flag("--json", o.json, "Print the report as JSON");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    out << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp& e) {
    out << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion& e) {
    out << e.what() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    // Help for a subcommand arrives as CallForHelp thrown from it; everything else is usage.
    err << "baker: error: " << e.what() << "\n"
        << "Run 'baker --help' or 'baker <command> --help' for usage.\n";
    return int(ExitCode::Usage);
  }

  FlagNames names;
  for (CLI::App* cmd : {info, ff, bake, compare, sweep, reference})
    for (const CLI::Option* opt : cmd->get_options())
      for (const std::string& n : opt->get_lnames()) names.flags.insert("--" + n);
  Terminal term{err, names, o.quiet, o.level};
  try {
    if (!o.outDir.empty() && (bake->parsed() || reference->parsed())) {
      // First what would wait for the module's load: Embree's dlopen and thread creation.
      startEmbreeRuntime();
      startWorkers(o.threads);
      preloadImageWriter();
      preloadGl();  // the preview
    }
    for (CLI::App* cmd : {info, ff, bake, compare, sweep})
      if (cmd->parsed()) applyQuality(o, cmd);
    if (info->parsed()) return runInfo(o, term, out);
    if (ff->parsed()) return runFormFactors(o, term, out);
    if (bake->parsed()) return runBakeCmd(o, term, out, true);
    if (compare->parsed()) return runBakeCmd(o, term, out, false);
    if (sweep->parsed()) return runSweepCmd(o, term, out);
    if (reference->parsed()) return runReferenceCmd(o, term, out);
  } catch (const BakerError& e) {
    term.bars.finish();
    err << names(e.formatted()) << "\n";
    return int(e.code());
  } catch (const std::bad_alloc&) {
    err << "baker: error: " << o.level << ": out of memory\n";
    return int(ExitCode::CannotCompute);
  } catch (const std::exception& e) {
    err << "baker: internal error: " << e.what() << " (please report this with the level file)\n";
    return 1;
  }
  return 0;
}

int runCli(int argc, char** argv) { return runCli(argc, argv, std::cout, std::cerr); }

}  // namespace baker
