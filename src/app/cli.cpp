// Command-line front end over CLI11. Each option is declared once with its type, default,
// range and help; --help text comes from those declarations.
#include "app/cli.h"

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>

#include <fmt/format.h>

#include "app/scene.h"
#include "common/error.h"

namespace baker {
namespace {

struct Options {
  std::string level;
  double patchSize = 0.0;
  double maxReflectance = 0.99;
  bool json = false;
  bool quiet = false;
};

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
  cmd->add_option("LEVEL", o.level, "Level file (.gltf or .glb)")->required();
}
void addPatchOptions(CLI::App* cmd, Options& o) {
  cmd->add_option("--patch-size", o.patchSize,
                  "Largest patch edge in level units (default: sqrt(area / 4000), reported)")
      ->check(kFinitePositive);
  cmd->add_option("--max-reflectance", o.maxReflectance,
                  "Reflectance above this is clamped, with a warning")
      ->check(CLI::Range(0.0, 0.999999))
      ->capture_default_str();
  cmd->add_flag("--quiet", o.quiet, "No progress output and no warnings on stderr");
}

void printWarnings(const Scene& scene, const Options& o, std::ostream& err) {
  if (o.quiet) return;
  for (const std::string& w : scene.warnings)
    err << "baker: warning: " << scene.level.path << ": " << w << "\n";
}

int runInfo(const Options& o, std::ostream& out, std::ostream& err) {
  PatchSettings ps;
  ps.patchSize = o.patchSize;
  ps.maxReflectance = o.maxReflectance;
  Scene scene = prepareScene(o.level, ps);
  printWarnings(scene, o, err);
  printInfo(scene, o.json, out);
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

  try {
    if (info->parsed()) return runInfo(o, out, err);
  } catch (const BakerError& e) {
    err << e.formatted() << "\n";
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
