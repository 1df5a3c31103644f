// parallelFor over std::thread with an atomic chunk counter (dynamic scheduling: hemicubes
// of different patches vary in cost by 100x). Determinism comes from per-index outputs, not
// from the schedule.
#include "common/parallel.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace baker {
namespace {

// Threads kept for the life of the process and lent to each parallelFor. Not for the cost of
// creating threads (tens of microseconds) but because pthread_create waits while another thread
// is inside dlopen() (glibc holds its TLS lock for the whole load): with the image module
// loading in the background (common/module.h), a loop that made fresh threads would wait for
// it. A body that calls parallelFor itself borrows other idle workers or adds one.
class WorkerPool {
 public:
  struct Worker {
    std::mutex mutex;
    std::condition_variable wake;
    std::function<void()> task;  // set while lent
    bool finished = false, quit = false;
    bool lent = false;  // under the pool's mutex
    std::thread thread;

    void loop() {
      std::unique_lock lock(mutex);
      for (;;) {
        wake.wait(lock, [&] { return quit || (task && !finished); });
        if (quit) return;
        lock.unlock();
        task();  // parallelFor's work() catches everything its body throws
        lock.lock();
        finished = true;
        wake.notify_all();
      }
    }
  };

  ~WorkerPool() {
    for (auto& w : workers_) {
      {
        std::lock_guard lock(w->mutex);
        w->quit = true;
      }
      w->wake.notify_all();
      w->thread.join();
    }
  }

  // Makes sure `n` workers exist (idle or not).
  void reserve(size_t n) {
    std::lock_guard lock(mutex_);
    while (workers_.size() < n) add();
  }

  // An idle worker now running `task`; give it back with finish().
  Worker* lend(std::function<void()> task) {
    std::lock_guard lock(mutex_);
    Worker* w = nullptr;
    for (size_t i = 0; i < workers_.size() && !w; ++i)
      if (!workers_[i]->lent) w = workers_[i].get();
    if (!w) w = add();
    w->lent = true;
    {
      std::lock_guard wl(w->mutex);
      w->task = std::move(task);
      w->finished = false;
    }
    w->wake.notify_all();
    return w;
  }

  // Waits for the worker's task to end, then marks it idle.
  void finish(Worker* w) {
    {
      std::unique_lock wl(w->mutex);
      w->wake.wait(wl, [&] { return w->finished; });
      w->task = nullptr;
    }
    std::lock_guard lock(mutex_);
    w->lent = false;
  }

 private:
  Worker* add() {  // under mutex_
    workers_.push_back(std::make_unique<Worker>());
    Worker* w = workers_.back().get();
    w->thread = std::thread([w] { w->loop(); });
    return w;
  }

  std::mutex mutex_;
  std::vector<std::unique_ptr<Worker>> workers_;
};

WorkerPool& workerPool() {
  static WorkerPool pool;
  return pool;
}

}  // namespace

void startWorkers(unsigned threads) { workerPool().reserve(resolveThreads(threads) - 1); }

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

  // The lent workers run `work`, which lives in this frame: they are given back when the block
  // below ends, also when the caller's progress callback throws (then the loop is stopped first;
  // after a normal end every chunk is taken, so stopping changes nothing).
  struct Lent {
    std::atomic<bool>& stop;
    std::vector<WorkerPool::Worker*> workers;
    ~Lent() {
      stop = true;
      for (WorkerPool::Worker* w : workers) workerPool().finish(w);
    }
  };
  {
    Lent lent{stop, {}};
    for (unsigned w = 1; w < threads; ++w)
      lent.workers.push_back(workerPool().lend([&work, w] { work(w); }));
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
  }
  if (error) std::rethrow_exception(error);
  if (progress) progress(count, count);
}

}  // namespace baker
