// A progress bar on stderr, drawn only when stderr is a terminal (SPEC.md) and not --quiet.
#pragma once
#include <chrono>
#include <memory>
#include <ostream>
#include <string>

#include "common/parallel.h"

namespace baker {

class ProgressBar {
 public:
  ProgressBar(std::ostream& err, std::string label, bool enabled);
  ProgressFn callback();
  void finish();

 private:
  std::ostream& err_;
  std::string label_;
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

// One bar per named phase of a run (RunContext::progress): a new phase ends the previous bar.
class PhaseBars {
 public:
  PhaseBars(std::ostream& err, bool enabled) : err_(err), enabled_(enabled) {}
  bool update(const char* phase, size_t done, size_t total);
  void finish();

 private:
  std::ostream& err_;
  bool enabled_;
  std::string phase_;
  std::unique_ptr<ProgressBar> bar_;
  ProgressFn callback_;
};

}  // namespace baker
