// The one threading interface. Loops hand out independent indices (bodies); each index writes
// only its own results, so the outcome does not depend on the thread count. Serial by default.
#pragma once

#include <functional>
#include <memory>

#include "toonfem/math/types.hpp"

namespace toonfem {

class Executor {
 public:
  virtual ~Executor() = default;
  /// Calls fn(i) for i in [0, n), possibly concurrently; returns when all are done.
  virtual void parallel_for(Index n, const std::function<void(Index)>& fn) = 0;
  virtual int threads() const = 0;
};

/// Runs everything on the calling thread.
std::unique_ptr<Executor> make_serial_executor();
/// A fixed pool of std::threads (threads ≤ 1 gives the serial executor).
std::unique_ptr<Executor> make_thread_pool_executor(int threads);

}  // namespace toonfem
