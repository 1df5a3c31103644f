// Terminal progress bar: redrawn at most ten times a second, erased when the phase ends.
#include "app/progress.h"

#include <fmt/format.h>
#include <unistd.h>

namespace baker {

ProgressBar::ProgressBar(std::ostream& err, std::string label, bool enabled)
    : err_(err), label_(std::move(label)), enabled_(enabled && isatty(STDERR_FILENO)) {
  start_ = last_ = std::chrono::steady_clock::now();
}

ProgressFn ProgressBar::callback() {
  if (!enabled_) return {};
  return [this](size_t done, size_t total) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - last_ < std::chrono::milliseconds(100)) return true;
    last_ = now;
    const double frac = total ? double(done) / total : 1.0;
    const int width = 30, filled = int(frac * width);
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    err_ << fmt::format("\r{:<14} [{}{}] {:5.1f}%  {:.1f} s", label_, std::string(filled, '#'),
                        std::string(width - filled, ' '), 100.0 * frac, elapsed)
         << std::flush;
    drawn_ = true;
    return true;
  };
}

void ProgressBar::finish() {
  if (drawn_) err_ << "\r" << std::string(70, ' ') << "\r" << std::flush;
  drawn_ = false;
}

bool PhaseBars::update(const char* phase, size_t done, size_t total) {
  if (!bar_ || phase_ != phase) {
    finish();
    phase_ = phase;
    bar_ = std::make_unique<ProgressBar>(err_, phase_, enabled_);
    callback_ = bar_->callback();
  }
  return callback_ ? callback_(done, total) : true;
}

void PhaseBars::finish() {
  if (bar_) bar_->finish();
  bar_.reset();
  callback_ = {};
}

}  // namespace baker
