// The only code in baker that touches threads. Work is split into fixed chunks by index, so a
// result written per index never depends on the thread count; reductions that need a fixed
// order are done by the caller over the per-index results.
#pragma once
#include <cstddef>
#include <functional>
#include <string>

namespace baker {

// Called with (done, total) from the calling thread only; returning false cancels the loop
// (items not started are skipped; parallelFor then throws Cancelled).
using ProgressFn = std::function<bool(size_t done, size_t total)>;

struct Cancelled : std::exception {
  const char* what() const noexcept override { return "cancelled"; }
};

// Runs body(index, worker) for index in [0, count) on `threads` workers (0 = hardware
// concurrency). `worker` in [0, threads) names the per-thread scratch slot to use. The first
// exception thrown by any body is rethrown on the caller's thread after all workers stop.
void parallelFor(size_t count, unsigned threads, const std::function<void(size_t, unsigned)>& body,
                 const ProgressFn& progress = {}, size_t chunk = 0);

// The thread count parallelFor will use for a request of `threads`.
unsigned resolveThreads(unsigned threads);

// Creates now the worker threads a parallelFor on `threads` threads will borrow (they live
// until the process ends). For callers about to load a module in the background: threads
// cannot be created while a dlopen runs (parallel.cpp).
void startWorkers(unsigned threads);

// What a run needs from its caller and reports back, passed to every stage that uses it: the
// worker threads, progress of each named phase, and warnings (text naming settings as
// error.h's settingName does; the CLI prints them with the flags).
struct RunContext {
  unsigned threads = 0;  // 0 = all cores
  std::function<bool(const char* phase, size_t done, size_t total)> progress;
  std::function<void(const std::string& warning)> warn;

  // The progress callback of one phase (empty when nobody listens).
  ProgressFn phase(const char* name) const {
    if (!progress) return {};
    return [this, name](size_t done, size_t total) { return progress(name, done, total); };
  }
  void warning(const std::string& w) const {
    if (warn) warn(w);
  }
};

}  // namespace baker
