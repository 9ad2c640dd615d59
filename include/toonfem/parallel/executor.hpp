// The one threading interface. Two kinds of loop:
//
//   parallel_for(n, fn)           fn(i) for independent indices (bodies, islands), dynamically
//                                 scheduled; each index writes only its own results.
//   for_chunks(ex, n, grain, fn)  fn(begin, end, chunk) over a FIXED partition of [0, n) into
//                                 chunks of `grain` (elements, nodes, vector entries). The
//                                 partition depends only on n and grain, never on the thread
//                                 count, so per-chunk partial results reduced in chunk order are
//                                 bit-identical for 1, 2 or 8 threads (Jolt's determinism rule).
//
// Loops nest: a loop started from inside another one's body runs inline on the calling thread,
// so a solver can use the executor for the elements of one body whether or not the world is
// already stepping bodies in parallel. Serial by default.
#pragma once

#include <memory>

#include "toonfem/math/function_ref.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

/// What parallel_for calls: borrowed, never allocating (std::function would, per loop).
using IndexFn = FunctionRef<void(Index)>;

class Executor {
 public:
  virtual ~Executor() = default;
  /// Calls fn(i) for i in [0, n), possibly concurrently; returns when all are done.
  virtual void parallel_for(Index n, IndexFn fn) = 0;
  virtual int threads() const = 0;
};

/// Runs everything on the calling thread.
std::unique_ptr<Executor> make_serial_executor();
/// A fixed pool of threads that spin briefly before sleeping, so the short loops of one step
/// (tens of microseconds) are not dominated by wake-ups; threads ≤ 1 gives the serial executor.
std::unique_ptr<Executor> make_thread_pool_executor(int threads);

/// Number of chunks for_chunks() makes of [0, n) with the given grain (≥ 1).
inline Index chunk_count(Index n, Index grain) { return n <= 0 ? 0 : (n + grain - 1) / grain; }

/// fn(begin, end, chunk) for the fixed chunks of [0, n); ex may be null (serial). A loop with a
/// single chunk, or an executor with one thread, runs inline without any synchronisation.
template <class F>
void for_chunks(Executor* ex, Index n, Index grain, F&& fn) {
  const Index chunks = chunk_count(n, grain);
  if (chunks == 0) return;
  if (!ex || ex->threads() <= 1 || chunks == 1) {
    for (Index c = 0; c < chunks; ++c) fn(c * grain, std::min<Index>(n, (c + 1) * grain), c);
    return;
  }
  ex->parallel_for(chunks, [&](Index c) { fn(c * grain, std::min<Index>(n, (c + 1) * grain), c); });
}

}  // namespace toonfem
