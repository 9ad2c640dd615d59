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
  void parallel_for(Index n, IndexFn fn) override {
    for (Index i = 0; i < n; ++i) fn(i);
  }
  int threads() const override { return 1; }
};

/// A loop is published as one 64-bit word, (job number << 32 | next index). Each thread then owns a
/// contiguous block of the indices, the same block of a loop of the same length every time: a
/// body's data stays in one core's cache across the dozen loops of a step (with indices handed
/// out one by one as they came, two threads gained 1.1x on a 200-ball pile; with blocks, 1.3x).
/// A thread takes its block's indices from the front; one that has run out takes others' from
/// the back (work stealing), so uneven loops still balance. A block is a 64-bit word (loop tag,
/// begin, end) changed by compare-and-swap, so a claim only succeeds for the loop it was read
/// for; loops longer than a block word can hold claim the next index from the loop word itself.
/// The caller waits for the indices to be *done* (a count), not for every worker to have looked:
/// on a machine shared with other work a worker may not run for a whole time slice, and the
/// caller then does the loop alone (with a wait for all workers, two threads ran several times
/// slower than one). Workers spin about kSpin pauses (tens of microseconds: a step of a small
/// scene starts many loops of that length, and waking a sleeping thread through a condition
/// variable costs more than the work), then block on the loop word itself.
class ThreadPoolExecutor final : public Executor {
 public:
  explicit ThreadPoolExecutor(int threads) : blocks_(std::make_unique<Block[]>(threads)) {
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { work_loop(t); });
  }
  ~ThreadPoolExecutor() override {
    stop_.store(true, std::memory_order_relaxed);
    state_.fetch_add(kOneJob, std::memory_order_release);
    state_.notify_all();
    for (auto& w : workers_) w.join();
  }
  void parallel_for(Index n, IndexFn fn) override {
    if (n <= 1 || t_inside_loop) {
      for (Index i = 0; i < n; ++i) fn(i);
      return;
    }
    job_.store(&fn, std::memory_order_relaxed);
    count_.store(n, std::memory_order_relaxed);
    done_.store(0, std::memory_order_relaxed);
    const std::uint64_t job = (state_.load(std::memory_order_relaxed) >> 32) + 1;
    if (n <= kMaxBlocked) {
      const Index T = threads();
      for (Index t = 0; t < T; ++t) blocks_[t].word.store(pack(tag(job), n * t / T, n * (t + 1) / T), std::memory_order_relaxed);
    }
    state_.store(job << 32, std::memory_order_release);  // publishes job_, count_, done_ and the blocks
    state_.notify_all();
    t_inside_loop = true;
    run_indices(job, 0);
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
  // A block word: the loop's tag (its job number, modulo 2^24) and the block's [begin, end).
  static constexpr int kIndexBits = 20;
  static constexpr Index kMaxBlocked = (Index(1) << kIndexBits) - 1;
  static constexpr std::uint64_t kIndexMask = (std::uint64_t(1) << kIndexBits) - 1;
  static std::uint64_t pack(std::uint64_t job, Index begin, Index end) {
    return (job << (2 * kIndexBits)) | (static_cast<std::uint64_t>(begin) << kIndexBits) | static_cast<std::uint64_t>(end);
  }
  static std::uint64_t tag(std::uint64_t job) { return job & ((std::uint64_t(1) << (64 - 2 * kIndexBits)) - 1); }
  struct alignas(64) Block {
    std::atomic<std::uint64_t> word{0};
  };

  /// Takes an index of loop `job` from block t: its front (own block) or back (stealing); −1 if
  /// the block is empty or belongs to another loop.
  Index claim(Index t, std::uint64_t job, bool front) {
    std::atomic<std::uint64_t>& word = blocks_[t].word;
    std::uint64_t w = word.load(std::memory_order_acquire);
    for (;;) {
      if ((w >> (2 * kIndexBits)) != tag(job)) return -1;
      const Index begin = static_cast<Index>((w >> kIndexBits) & kIndexMask), end = static_cast<Index>(w & kIndexMask);
      if (begin >= end) return -1;
      const std::uint64_t next = front ? pack(tag(job), begin + 1, end) : pack(tag(job), begin, end - 1);
      if (word.compare_exchange_weak(w, next, std::memory_order_acq_rel, std::memory_order_acquire)) return front ? begin : end - 1;
    }
  }

  /// Runs indices of loop `job` as thread `me` until none is left (or another loop has started).
  void run_indices(std::uint64_t job, int me) {
    const std::uint64_t s = state_.load(std::memory_order_acquire);
    if ((s >> 32) != job) return;
    const auto* fn = job_.load(std::memory_order_relaxed);
    const Index n = count_.load(std::memory_order_relaxed);
    if (n > kMaxBlocked) return run_claimed_indices(job);
    // The indices run are counted once at the end (a shared counter bumped per index moves its
    // cache line between the cores at every index).
    Index ran = 0;
    for (Index i; (i = claim(me, job, true)) >= 0; ++ran) (*fn)(i);
    const Index T = threads();
    for (Index k = 1; k < T; ++k)
      for (Index i; (i = claim((me + k) % T, job, false)) >= 0; ++ran) (*fn)(i);
    if (ran > 0 && done_.fetch_add(ran, std::memory_order_acq_rel) + ran == n) done_.notify_one();
  }

  /// The same for a loop too long for block words: the next index is claimed from the loop word.
  void run_claimed_indices(std::uint64_t job) {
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
  void work_loop(int me) {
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
      run_indices(job, me);
    }
  }

  std::unique_ptr<Block[]> blocks_;  ///< per thread (0: the caller)
  std::vector<std::thread> workers_;
  std::atomic<const IndexFn*> job_{nullptr};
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
