#include "toonfem/world/executor.hpp"

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace toonfem {
namespace {

class SerialExecutor final : public Executor {
 public:
  void parallel_for(Index n, const std::function<void(Index)>& fn) override {
    for (Index i = 0; i < n; ++i) fn(i);
  }
  int threads() const override { return 1; }
};

/// Workers wait for a generation counter to change, take indices from an atomic counter, and the
/// caller works too; the last finisher wakes the caller.
class ThreadPoolExecutor final : public Executor {
 public:
  explicit ThreadPoolExecutor(int threads) {
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this] { work_loop(); });
  }
  ~ThreadPoolExecutor() override {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
      ++generation_;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }
  void parallel_for(Index n, const std::function<void(Index)>& fn) override {
    if (n <= 1) {
      for (Index i = 0; i < n; ++i) fn(i);
      return;
    }
    {
      std::lock_guard lock(mutex_);
      job_ = &fn;
      count_ = n;
      next_ = 0;
      pending_ = static_cast<int>(workers_.size());
      ++generation_;
    }
    wake_.notify_all();
    run_indices();
    std::unique_lock lock(mutex_);
    done_.wait(lock, [this] { return pending_ == 0; });
    job_ = nullptr;
  }
  int threads() const override { return static_cast<int>(workers_.size()) + 1; }

 private:
  void run_indices() {
    for (Index i = next_.fetch_add(1); i < count_; i = next_.fetch_add(1)) (*job_)(i);
  }
  void work_loop() {
    std::uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return generation_ != seen; });
        seen = generation_;
        if (stop_) return;
      }
      run_indices();
      std::lock_guard lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(Index)>* job_ = nullptr;
  Index count_ = 0;
  std::atomic<Index> next_{0};
  int pending_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
};

}  // namespace

std::unique_ptr<Executor> make_serial_executor() { return std::make_unique<SerialExecutor>(); }

std::unique_ptr<Executor> make_thread_pool_executor(int threads) {
  if (threads <= 1) return make_serial_executor();
  return std::make_unique<ThreadPoolExecutor>(threads);
}

}  // namespace toonfem
