// Formatting of user-facing errors (SPEC.md "Commands").
#include "common/error.h"

namespace baker {

std::string BakerError::formatted() const {
  std::string line = "baker: error: ";
  if (!file_.empty()) line += file_ + ": ";
  line += what();
  return line;
}

}  // namespace baker
