// `baker reference`: ground truth by path tracing (reference/pathtrace.h) as a command: its
// report (SPEC.md `nodes` with standard errors) and text summary.
#pragma once
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "common/parallel.h"
#include "reference/pathtrace.h"

namespace baker {

struct ReferenceRun {
  std::string level;
  std::vector<std::string> wads;
  ReferenceSettings settings;
  std::string outDir;  // reference.json goes here when given, with the reference images
  // With outDir: paths per lightmap texel of a default bake's atlas (reference_N.exr of H and
  // reference_stderr_N.exr of its standard error), and that bake's texels compared.
  uint64_t texelSamples = 64;
};

nlohmann::json runReference(const ReferenceRun& run, const RunContext& ctx);
void printReferenceSummary(const nlohmann::json& report, std::ostream& out);

}  // namespace baker
