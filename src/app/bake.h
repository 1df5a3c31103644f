// `baker bake`, `baker compare` and `baker sweep` as commands: the pipeline (pipeline.h), then
// report.json and the text summary from its typed result.
#pragma once
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "pipeline/pipeline.h"

namespace baker {

// Runs the bake and, with outDir, writes report.json there (atomically) beside the lightmap
// files. Returns report.json's object.
nlohmann::json runBake(const BakeSettings& settings, const RunContext& ctx);

// Both solvers on the same patches and form factors (SPEC.md `compare`); writes the report and
// convergence.svg into outDir when one is given.
nlohmann::json runCompare(const BakeSettings& settings, const RunContext& ctx);

// `baker sweep`: one axis per --vary NAME=V1,V2,...; every combination is baked (no files),
// and each is compared with the finest combination (or with the path tracer: SweepReference)
// (largest hemicube-res, samples, supersample, emitter-points; smallest patch-size, tolerance,
// texel-size): node radiosity B (max and mean relative error over nodes and channels) and lightmap
// texels (H at fixed probe points on every surface, bilinear, RMS and max relative error), with the
// time of each phase. Writes sweep.json and sweep.svg (error against time) into outDir when one is
// given.
struct SweepAxis {
  std::string name;  // a settings key in CLI spelling: hemicube-res, patch-size, ...
  std::vector<double> values;
};
// Sets one axis value in `s`, checked as the CLI checks the option of that name (cli.h).
using SweepApply = void (*)(BakeSettings& s, const std::string& name, double value);
// Parses NAME=V1,V2,...; throws UsageError naming what is wrong (unknown name, bad number).
SweepAxis parseSweepAxis(const std::string& spec);
// What a sweep measures against: the finest combination (default), or the path tracer
// (reference/pathtrace.h; `samples` paths per node and per probe, 0: nodes to 0.1% standard
// error and 65536 per probe).
struct SweepReference {
  bool pathTrace = false;
  uint64_t samples = 0;
};
nlohmann::json runSweep(const BakeSettings& base, const std::vector<SweepAxis>& axes,
                        SweepApply apply, const RunContext& ctx, bool quiet, std::ostream& err,
                        const SweepReference& reference = {});
void printSweepSummary(const nlohmann::json& report, std::ostream& out);

// One-paragraph human summary of a bake or compare report.
void printBakeSummary(const nlohmann::json& report, std::ostream& out);
void printCompareSummary(const nlohmann::json& report, std::ostream& out);

}  // namespace baker
