#include "toonfem/parallel/executor.hpp"

#include <atomic>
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

/// Workers wait for a generation counter to change (spinning first, then blocking on the atomic
/// itself), take indices from a shared counter, and the caller works too; the caller waits for the
/// pending count to reach zero the same way. A step of a small scene starts several loops of a
/// few tens of microseconds each: waking sleeping threads through a condition variable would cost
/// more than the work, so a thread spins for about kSpin pauses (tens of microseconds) first.
class ThreadPoolExecutor final : public Executor {
 public:
  explicit ThreadPoolExecutor(int threads) {
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this] { work_loop(); });
  }
  ~ThreadPoolExecutor() override {
    stop_.store(true, std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
    generation_.notify_all();
    for (auto& w : workers_) w.join();
  }
  void parallel_for(Index n, const std::function<void(Index)>& fn) override {
    if (n <= 1 || t_inside_loop) {
      for (Index i = 0; i < n; ++i) fn(i);
      return;
    }
    job_ = &fn;
    count_ = n;
    next_.store(0, std::memory_order_relaxed);
    pending_.store(static_cast<int>(workers_.size()), std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
    generation_.notify_all();
    t_inside_loop = true;
    run_indices();
    t_inside_loop = false;
    for (int spins = 0;; ++spins) {
      const int left = pending_.load(std::memory_order_acquire);
      if (left == 0) break;
      if (spins < kSpin) TOONFEM_PAUSE();
      else pending_.wait(left, std::memory_order_acquire);
    }
    job_ = nullptr;
  }
  int threads() const override { return static_cast<int>(workers_.size()) + 1; }

 private:
  static constexpr int kSpin = 20000;

  void run_indices() {
    for (Index i = next_.fetch_add(1, std::memory_order_relaxed); i < count_; i = next_.fetch_add(1, std::memory_order_relaxed))
      (*job_)(i);
  }
  void work_loop() {
    t_inside_loop = true;
    std::uint64_t seen = 0;
    for (;;) {
      for (int spins = 0;; ++spins) {
        const std::uint64_t g = generation_.load(std::memory_order_acquire);
        if (g != seen) {
          seen = g;
          break;
        }
        if (spins < kSpin) TOONFEM_PAUSE();
        else generation_.wait(g, std::memory_order_acquire);
      }
      if (stop_.load(std::memory_order_relaxed)) return;
      run_indices();
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) pending_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  const std::function<void(Index)>* job_ = nullptr;
  Index count_ = 0;
  std::atomic<Index> next_{0};
  std::atomic<int> pending_{0};
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<bool> stop_{false};
};

}  // namespace

std::unique_ptr<Executor> make_serial_executor() { return std::make_unique<SerialExecutor>(); }

std::unique_ptr<Executor> make_thread_pool_executor(int threads) {
  if (threads <= 1) return make_serial_executor();
  return std::make_unique<ThreadPoolExecutor>(threads);
}

}  // namespace toonfem
