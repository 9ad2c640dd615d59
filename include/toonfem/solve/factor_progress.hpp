// What a long sparse factorisation tells its caller while it runs (the command line prints it, so
// a 150k-tet body's first step does not sit silent for seconds).
#pragma once

#include <functional>
#include <string>

#include "toonfem/math/types.hpp"

namespace toonfem {

struct FactorProgress {
  std::string what;       ///< e.g. "body 'beam': rest system"
  Index unknowns = 0;     ///< rows of the factored matrix
  double flops = 0;       ///< estimated floating-point operations of the numeric factorisation
  double elapsed_s = 0;   ///< seconds since it started
  bool done = false;      ///< the last call for this factorisation
};

/// Called about once a second while a factorisation that takes longer than a second runs, and once
/// with done = true at its end (only for those that took that long); on the thread that asked for it.
using FactorProgressFn = std::function<void(const FactorProgress&)>;

}  // namespace toonfem
