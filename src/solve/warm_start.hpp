// A better start for the PCG solvers' first solve of a step: the world's warm start w = vₙ + h M⁻¹
// f_ext plus a prediction of the correction c = v(n+1) − w the solve will add to it, extrapolated
// from the corrections of the last steps.
//
// c is what the body's elastic (and contact) forces do over a step: for a swinging or vibrating
// body it changes smoothly from step to step, so c(n+1) ≈ c(n) (order 1), 2c(n) − c(n−1) (order
// 2) or 3c(n) − 3c(n−1) + c(n−2) (order 3: the quadratic through the last three). Higher orders
// amplify the solves' own errors (tolerance-sized) more than they follow the motion: on the
// armadillo order 4 took element from 27.8 to 31.1 iterations per step. Extrapolating the
// correction rather than the velocity keeps what the world's warm start already gets exactly:
// a body in free fall (c = 0), and a velocity the user set between steps (it is in w).
//
// Which order is used is decided by the last step: the order whose prediction of the correction
// just seen was the nearest, in the mass norm, is used for the next, and order 0 (w itself) is
// among them, so an impact or any motion that does not extrapolate falls back to the world's
// warm start after one step. The choice costs four vector norms per step and no product.
//
// The solve is judged by the same yardstick whatever it starts from (pcg_solve's impulse_start):
// the prediction changes the iterations a solve needs, not its tolerance. Measured on the peer's
// armadillo (1e-4): hybrid 9.5 → 3.7 iterations per step, element 72 → 28 (orders up to 2: 4.9, 38).
#pragma once

#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem::detail {

class CorrectionPredictor {
 public:
  /// Forgets the history (the time step, the pins or the body's placement changed).
  void reset() { known_ = 0, started_ = false, order_ = 0; }
  /// At a step's first solve: x = w + the predicted correction (x = w while the history is short).
  /// mass: per node (N); w and x: 3N, x may not be w.
  void predict(const VecX& w, const VecX& mass, VecX& x);
  /// After each solve of the step: its solution (the last one is the step's).
  void record(const VecX& v) { last_ = v; }
  int order() const { return order_; }  ///< the order the last predict() used (0 … kMaxOrder)
  static constexpr int kMaxOrder = 3;

 private:
  VecX start_, last_;          // the last step's warm start and solution
  std::vector<VecX> history_;  // the corrections of the last steps, the newest first
  VecX c_, p_;                 // the correction just ended; a prediction
  int known_ = 0;              // how many of history_ hold corrections
  bool started_ = false;       // start_ and last_ are of the last step
  int order_ = 0;
};

}  // namespace toonfem::detail
