#include "solve/warm_start.hpp"

#include <utility>

namespace toonfem::detail {
namespace {

/// ‖a − b‖²_M over nodes.
Real mass_distance2(const VecX& mass, const VecX& a, const VecX& b) {
  Real sum = 0;
  for (Index i = 0; i < mass.size(); ++i) sum += mass[i] * (a.segment<3>(3 * i) - b.segment<3>(3 * i)).squaredNorm();
  return sum;
}

/// The polynomial extrapolation of order k from c(n), c(n−1), … (history[0] the newest): the
/// coefficients (−1)^(j+1) C(k, j), j = 1 … k (k = 2: 2c(n) − c(n−1); k = 3: 3c(n) − 3c(n−1) + c(n−2)).
void extrapolate(const std::vector<VecX>& history, int k, VecX& out) {
  out.setZero(history[0].size());
  Real binomial = 1;
  for (int j = 1; j <= k; ++j) {
    binomial = binomial * (k - j + 1) / j;
    out += (j % 2 == 1 ? binomial : -binomial) * history[j - 1];
  }
}

}  // namespace

void CorrectionPredictor::predict(const VecX& w, const VecX& mass, VecX& x) {
  history_.resize(kMaxOrder);
  if (started_ && start_.size() == w.size() && last_.size() == w.size()) {
    c_ = last_ - start_;  // the correction the last step's solves added to its warm start
    if (known_ >= 1) {    // which order would have predicted it best
      p_.setZero(c_.size());
      Real best = mass_distance2(mass, c_, p_);
      order_ = 0;
      for (int k = 1; k <= known_; ++k) {
        extrapolate(history_, k, p_);
        const Real e = mass_distance2(mass, c_, p_);
        if (e < best) best = e, order_ = k;
      }
    }
    for (int j = kMaxOrder - 1; j > 0; --j) std::swap(history_[j], history_[j - 1]);
    std::swap(history_[0], c_);
    known_ = known_ < kMaxOrder ? known_ + 1 : kMaxOrder;
  } else {
    known_ = 0, order_ = 0;
  }
  started_ = true;
  start_ = w;
  x = w;
  if (order_ >= 1 && order_ <= known_) {
    extrapolate(history_, order_, p_);
    x += p_;
  }
}

}  // namespace toonfem::detail
