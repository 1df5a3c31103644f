// The baker command line (SPEC.md "Commands"): parses options, runs a command, and turns every
// BakerError into "baker: error: <file>: <what>" on stderr with the SPEC's exit code.
#pragma once
#include <iosfwd>

namespace baker {

int runCli(int argc, char** argv);
// The same with the streams given, for tests.
int runCli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace baker
