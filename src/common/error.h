// Errors that reach the user. Library code throws these; the CLI catches them once, prints
// "baker: error: <file>: <what>" and exits with the code SPEC.md assigns to the kind.
#pragma once
#include <stdexcept>
#include <string>

namespace baker {

enum class ExitCode : int { Ok = 0, Usage = 2, BadInput = 3, CannotCompute = 4 };

class BakerError : public std::runtime_error {
 public:
  BakerError(ExitCode code, std::string file, const std::string& what)
      : std::runtime_error(what), code_(code), file_(std::move(file)) {}
  ExitCode code() const { return code_; }
  const std::string& file() const { return file_; }
  // The line SPEC.md prescribes, without the trailing newline.
  std::string formatted() const;

 private:
  ExitCode code_;
  std::string file_;
};

// Bad input: a file that cannot be read, parsed, or used (exit 3).
struct InputError : BakerError {
  InputError(std::string file, const std::string& what)
      : BakerError(ExitCode::BadInput, std::move(file), what) {}
};
// A request that cannot be computed as asked, such as a matrix over the memory allowed (exit 4).
struct ComputeError : BakerError {
  ComputeError(std::string file, const std::string& what)
      : BakerError(ExitCode::CannotCompute, std::move(file), what) {}
};
// A usage mistake: options out of range or in conflict (exit 2).
struct UsageError : BakerError {
  explicit UsageError(const std::string& what) : BakerError(ExitCode::Usage, "", what) {}
};

// How library messages name a setting: its report.json `settings` key in backticks. The CLI
// writes the flag that sets it instead (`texel_size` -> --texel-size); other callers see the key.
inline std::string settingName(const char* key) { return std::string("`") + key + "`"; }

// A setting out of range or in conflict with another (exit 2), named by its settings key.
struct SettingError : UsageError {
  SettingError(const char* setting, const std::string& what)
      : UsageError(settingName(setting) + " " + what), setting_(setting) {}
  const std::string& setting() const { return setting_; }

 private:
  std::string setting_;
};

// A broken internal invariant: a bug in baker, never the user's input.
struct InvariantError : std::logic_error {
  using std::logic_error::logic_error;
};

}  // namespace baker
