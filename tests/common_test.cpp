// The thread pool behind parallelFor and the run-time module loader (common/parallel.h,
// common/module.h): every index runs exactly once whatever the thread count, nesting and
// exceptions leave the pool usable, and a module that is missing is named in the error.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include "common/error.h"
#include "common/module.h"
#include "common/parallel.h"
#include "lightmap/image_io_module.h"

namespace baker {
namespace {

TEST(ParallelFor, EveryIndexOnceOnAnyThreadCount) {
  for (unsigned threads : {1u, 2u, 3u, 8u}) {
    std::vector<std::atomic<int>> hits(10007);
    std::vector<std::atomic<int>> workerSeen(threads);
    parallelFor(hits.size(), threads, [&](size_t i, unsigned w) {
      hits[i].fetch_add(1);
      ASSERT_LT(w, threads);
      workerSeen[w].store(1);
    });
    for (size_t i = 0; i < hits.size(); ++i) ASSERT_EQ(hits[i].load(), 1) << i;
  }
}

TEST(ParallelFor, NestedLoopsFinish) {
  // A body that runs a loop of its own borrows other workers (or adds one): no deadlock.
  std::atomic<long> sum{0};
  parallelFor(8, 2, [&](size_t i, unsigned) {
    parallelFor(100, 2, [&](size_t j, unsigned) { sum.fetch_add(long(i * 100 + j)); });
  });
  EXPECT_EQ(sum.load(), 800L * 799 / 2);
}

TEST(ParallelFor, ExceptionReachesCallerAndPoolStaysUsable) {
  EXPECT_THROW(parallelFor(1000, 2,
                           [](size_t i, unsigned) {
                             if (i == 500) throw std::runtime_error("index 500");
                           }),
               std::runtime_error);
  std::atomic<int> n{0};
  for (int round = 0; round < 50; ++round) parallelFor(64, 2, [&](size_t, unsigned) { ++n; });
  EXPECT_EQ(n.load(), 50 * 64);
}

TEST(ParallelFor, ProgressCanCancel) {
  // One thread: progress is reported between the caller's own chunks, so the loop must stop
  // at the first report past 1000. (With more threads a busy machine can let the workers finish
  // everything before the caller reports once: nothing is left to cancel then.)
  std::atomic<int> ran{0};
  EXPECT_THROW(parallelFor(
                   100000, 1, [&](size_t, unsigned) { ++ran; },
                   [](size_t done, size_t) { return done < 1000; }, 10),
               Cancelled);
  EXPECT_EQ(ran.load(), 1000);
}

TEST(ParallelFor, ProgressThatThrowsStopsTheWorkersFirst) {
  // The workers run a function on the caller's stack: when the caller's progress callback
  // throws, they must be stopped and given back before that frame ends. So no body may run
  // after parallelFor has thrown, and the pool must work after it.
  for (int round = 0; round < 5; ++round) {
    std::atomic<int> ran{0};
    EXPECT_THROW(parallelFor(
                     1000000, 2,
                     [&](size_t, unsigned) {
                       ++ran;
                       std::this_thread::sleep_for(std::chrono::microseconds(1));
                     },
                     [](size_t done, size_t) -> bool {
                       if (done >= 100) throw std::runtime_error("progress failed");
                       return true;
                     },
                     10),
                 std::runtime_error);
    const int after = ran.load();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    EXPECT_EQ(ran.load(), after) << "a worker still ran bodies after parallelFor threw";
  }
  std::atomic<int> n{0};
  parallelFor(1000, 2, [&](size_t, unsigned) { ++n; });
  EXPECT_EQ(n.load(), 1000);
}

TEST(RuntimeModule, MissingModuleIsNamed) {
  RuntimeModule m("libbaker_no_such_module.so");
  try {
    m.symbol("anything");
    FAIL() << "a missing module loaded";
  } catch (const ComputeError& e) {
    EXPECT_NE(std::string(e.file()).find("libbaker_no_such_module.so"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("not found"), std::string::npos) << e.what();
  }
}

TEST(RuntimeModule, ImageModuleLoadsInBackgroundAndNamesMissingSymbols) {
  RuntimeModule m(kBakerImageIoModule);
  m.preload();
  EXPECT_NE(m.symbol(kBakerWriteImageSymbol), nullptr);
  try {
    m.symbol("baker_no_such_function");
    FAIL() << "a missing symbol was found";
  } catch (const ComputeError& e) {
    EXPECT_NE(std::string(e.what()).find("baker_no_such_function"), std::string::npos);
  }
}

// Modules share one loader thread (module.cpp says why): asked for together they load in turn,
// each answers for itself, and one dropped before anyone asked it for a symbol waits for its own
// load in its destructor (without that, the loader would write into freed memory: ASan's run of
// this test catches it).
TEST(RuntimeModule, ModulesAskedForTogetherLoadInTurn) {
  {
    RuntimeModule dropped(kBakerImageIoModule);
    dropped.preload();
  }
  RuntimeModule missing("libbaker_no_such_module.so");
  RuntimeModule image(kBakerImageIoModule);
  missing.preload();
  image.preload();
  EXPECT_NE(image.symbol(kBakerWriteImageSymbol), nullptr);
  EXPECT_THROW(missing.symbol("anything"), ComputeError);
  EXPECT_NE(image.symbol(kBakerWriteImageSymbol), nullptr);  // loaded once, asked again
}

}  // namespace
}  // namespace baker
