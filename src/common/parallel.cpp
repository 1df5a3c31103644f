// parallelFor over std::thread with an atomic chunk counter (dynamic scheduling: hemicubes
// of different patches vary in cost by 100x). Determinism comes from per-index outputs, not
// from the schedule.
#include "common/parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace baker {

unsigned resolveThreads(unsigned threads) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  return threads;
}

void parallelFor(size_t count, unsigned threads, const std::function<void(size_t, unsigned)>& body,
                 const ProgressFn& progress, size_t chunk) {
  if (count == 0) return;
  threads = std::min<size_t>(resolveThreads(threads), count);
  if (chunk == 0) chunk = std::max<size_t>(1, count / (threads * 16));
  std::atomic<size_t> next{0};
  std::atomic<size_t> done{0};
  std::atomic<bool> stop{false};
  std::exception_ptr error;
  std::mutex errorMutex;

  auto work = [&](unsigned worker) {
    for (;;) {
      if (stop.load(std::memory_order_relaxed)) return;
      size_t begin = next.fetch_add(chunk);
      if (begin >= count) return;
      size_t end = std::min(count, begin + chunk);
      try {
        for (size_t i = begin; i < end; ++i) body(i, worker);
      } catch (...) {
        std::lock_guard<std::mutex> lock(errorMutex);
        if (!error) error = std::current_exception();
        stop = true;
        return;
      }
      done.fetch_add(end - begin);
    }
  };

  std::vector<std::thread> pool;
  for (unsigned w = 1; w < threads; ++w) pool.emplace_back(work, w);
  if (!progress) {
    work(0);
  } else {
    // The caller's thread reports progress between its own chunks.
    for (;;) {
      if (stop.load()) break;
      size_t begin = next.fetch_add(chunk);
      if (begin >= count) break;
      size_t end = std::min(count, begin + chunk);
      try {
        for (size_t i = begin; i < end; ++i) body(i, 0);
      } catch (...) {
        std::lock_guard<std::mutex> lock(errorMutex);
        if (!error) error = std::current_exception();
        stop = true;
        break;
      }
      size_t d = done.fetch_add(end - begin) + (end - begin);
      if (!progress(d, count)) {
        stop = true;
        std::lock_guard<std::mutex> lock(errorMutex);
        if (!error) error = std::make_exception_ptr(Cancelled());
      }
    }
  }
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  if (progress) progress(count, count);
}

}  // namespace baker
