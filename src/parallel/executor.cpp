#include "toonfem/parallel/executor.hpp"

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define TOONFEM_PAUSE() _mm_pause()
#else
#define TOONFEM_PAUSE() std::this_thread::yield()
#endif

namespace toonfem {
namespace {

/// True on a thread that is running the body of a parallel loop: loops it starts run inline.
thread_local bool t_inside_loop = false;

class SerialExecutor final : public Executor {
 public:
  void parallel_for(Index n, const std::function<void(Index)>& fn) override {
    for (Index i = 0; i < n; ++i) fn(i);
  }
  int threads() const override { return 1; }
};

/// A loop is published as one 64-bit word, (job number << 32 | next index): threads claim indices
/// by compare-and-swap on it, so a claim can only succeed for the loop it was read for, and the
/// caller waits for the indices to be *done* (a count), not for every worker to have looked. On a
/// machine shared with other work a worker may not run for a whole time slice; the caller then
/// does the loop alone instead of waiting for it (with a wait for all workers, two threads ran
/// several times slower than one). Workers spin about kSpin pauses (tens of microseconds: a step
/// of a small scene starts many loops of that length, and waking a sleeping thread through a
/// condition variable costs more than the work), then block on the word itself.
class ThreadPoolExecutor final : public Executor {
 public:
  explicit ThreadPoolExecutor(int threads) {
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this] { work_loop(); });
  }
  ~ThreadPoolExecutor() override {
    stop_.store(true, std::memory_order_relaxed);
    state_.fetch_add(kOneJob, std::memory_order_release);
    state_.notify_all();
    for (auto& w : workers_) w.join();
  }
  void parallel_for(Index n, const std::function<void(Index)>& fn) override {
    if (n <= 1 || t_inside_loop) {
      for (Index i = 0; i < n; ++i) fn(i);
      return;
    }
    job_.store(&fn, std::memory_order_relaxed);
    count_.store(n, std::memory_order_relaxed);
    done_.store(0, std::memory_order_relaxed);
    const std::uint64_t job = (state_.load(std::memory_order_relaxed) >> 32) + 1;
    state_.store(job << 32, std::memory_order_release);  // publishes job_, count_ and done_
    state_.notify_all();
    t_inside_loop = true;
    run_indices(job);
    t_inside_loop = false;
    for (int spins = 0;; ++spins) {
      const Index finished = done_.load(std::memory_order_acquire);
      if (finished == n) break;
      if (spins < kSpin) TOONFEM_PAUSE();
      else done_.wait(finished, std::memory_order_acquire);
    }
  }
  int threads() const override { return static_cast<int>(workers_.size()) + 1; }

 private:
  static constexpr int kSpin = 20000;
  static constexpr std::uint64_t kOneJob = std::uint64_t(1) << 32;

  /// Claims and runs indices of loop `job` until none is left (or another loop has started).
  void run_indices(std::uint64_t job) {
    for (;;) {
      std::uint64_t s = state_.load(std::memory_order_acquire);
      if ((s >> 32) != job) return;
      const auto* fn = job_.load(std::memory_order_relaxed);
      const Index n = count_.load(std::memory_order_relaxed);
      const Index i = static_cast<Index>(s & 0xffffffffu);
      if (i >= n) return;
      // Succeeds only while the word still names this loop: then fn and n are this loop's.
      if (!state_.compare_exchange_weak(s, s + 1, std::memory_order_acq_rel, std::memory_order_acquire)) continue;
      (*fn)(i);
      if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == n) done_.notify_one();
    }
  }
  void work_loop() {
    t_inside_loop = true;
    std::uint64_t seen = 0;
    for (;;) {
      std::uint64_t job = 0;
      for (int spins = 0;; ++spins) {
        const std::uint64_t s = state_.load(std::memory_order_acquire);
        if ((s >> 32) != seen) {
          job = s >> 32;
          break;
        }
        if (spins < kSpin) TOONFEM_PAUSE();
        else state_.wait(s, std::memory_order_acquire);
      }
      seen = job;
      if (stop_.load(std::memory_order_relaxed)) return;
      run_indices(job);
    }
  }

  std::vector<std::thread> workers_;
  std::atomic<const std::function<void(Index)>*> job_{nullptr};
  std::atomic<Index> count_{0};
  std::atomic<Index> done_{0};
  std::atomic<std::uint64_t> state_{0};
  std::atomic<bool> stop_{false};
};

}  // namespace

std::unique_ptr<Executor> make_serial_executor() { return std::make_unique<SerialExecutor>(); }

std::unique_ptr<Executor> make_thread_pool_executor(int threads) {
  if (threads <= 1) return make_serial_executor();
  return std::make_unique<ThreadPoolExecutor>(threads);
}

}  // namespace toonfem
