// The thread pool: every index of a loop runs exactly once, whatever the loop's length, the
// thread count and how uneven the work is (blocks with stealing, and the long-loop path); loops
// started inside a loop run inline; many short loops in a row (the block words' loop tags) never
// run an index of one loop in another.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>
#include <vector>

#include "toonfem/parallel/executor.hpp"

namespace toonfem {
namespace {

/// Busy work of about `units` square roots, so that indices take unequal times.
double spin(int units) {
  double x = 1;
  for (int k = 0; k < units; ++k) x = std::sqrt(x + 1.0);
  return x;
}

TEST(ThreadPool, EveryIndexRunsExactlyOnceForAnyLengthThreadCountAndUnevenWork) {
  for (int threads : {2, 3, 8}) {
    auto ex = make_thread_pool_executor(threads);
    ASSERT_EQ(ex->threads(), threads);
    for (Index n : {0, 1, 2, 3, 7, 64, 1000, 4099}) {
      for (int uneven = 0; uneven < 2; ++uneven) {
        std::vector<std::atomic<int>> runs(n);
        std::atomic<double> sink{0};
        // Uneven: the first eighth of the indices take 50x longer, so the thread owning that
        // block falls behind and the others must steal from it.
        ex->parallel_for(n, [&](Index i) {
          if (uneven) sink.store(spin(i < n / 8 ? 2000 : 40), std::memory_order_relaxed);
          runs[i].fetch_add(1, std::memory_order_relaxed);
        });
        for (Index i = 0; i < n; ++i) ASSERT_EQ(runs[i].load(), 1) << threads << " threads, n " << n << ", index " << i;
      }
    }
  }
}

TEST(ThreadPool, ALoopTooLongForBlocksRunsEveryIndexOnce) {
  auto ex = make_thread_pool_executor(2);
  const Index n = (Index(1) << 20) + 5;  // past what a block word holds
  std::vector<unsigned char> runs(n, 0);
  ex->parallel_for(n, [&](Index i) { ++runs[i]; });
  for (Index i = 0; i < n; ++i) ASSERT_EQ(runs[i], 1) << i;
}

TEST(ThreadPool, ManyShortLoopsInARowEachRunTheirOwnIndices) {
  auto ex = make_thread_pool_executor(3);
  long expected = 0;
  for (int loop = 0; loop < 20000; ++loop) {
    const Index n = 1 + loop % 5;
    std::vector<std::atomic<int>> runs(n);
    ex->parallel_for(n, [&, loop](Index i) {
      runs[i].fetch_add(loop + 1, std::memory_order_relaxed);  // a stale thread would add another loop's value
    });
    for (Index i = 0; i < n; ++i) ASSERT_EQ(runs[i].load(), loop + 1) << "loop " << loop << " index " << i;
    expected += n;
  }
  EXPECT_GT(expected, 0);
}

TEST(ThreadPool, LoopsStartedInsideALoopRunInlineOnTheCallingThread) {
  auto ex = make_thread_pool_executor(2);
  std::vector<std::atomic<int>> runs(16 * 16);
  ex->parallel_for(16, [&](Index i) {
    const auto outer = std::this_thread::get_id();
    ex->parallel_for(16, [&](Index j) {
      EXPECT_EQ(std::this_thread::get_id(), outer);
      runs[16 * i + j].fetch_add(1, std::memory_order_relaxed);
    });
  });
  for (auto& r : runs) EXPECT_EQ(r.load(), 1);
}

}  // namespace
}  // namespace toonfem
