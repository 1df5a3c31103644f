// A progress bar on stderr, drawn only when stderr is a terminal (SPEC.md) and not --quiet.
#pragma once
#include <chrono>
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

}  // namespace baker
