#include "solve/warm_start.hpp"

#include <utility>

namespace toonfem::detail {
namespace {

/// ‖a − s b‖²_M over nodes (b may be empty: ‖a‖²_M).
Real mass_distance2(const VecX& mass, const VecX& a, const VecX* b, Real s = 1) {
  Real sum = 0;
  for (Index i = 0; i < mass.size(); ++i) {
    const Vec3 d = b ? Vec3(a.segment<3>(3 * i) - s * b->segment<3>(3 * i)) : Vec3(a.segment<3>(3 * i));
    sum += mass[i] * d.squaredNorm();
  }
  return sum;
}

}  // namespace

void CorrectionPredictor::predict(const VecX& w, const VecX& mass, VecX& x) {
  if (started_ && start_.size() == w.size() && last_.size() == w.size()) {
    c_ = last_ - start_;  // the correction the last step's solves added to its warm start
    if (known_ >= 1) {    // which order would have predicted it best
      Real best = mass_distance2(mass, c_, nullptr);
      order_ = 0;
      if (const Real e1 = mass_distance2(mass, c_, &c1_); e1 < best) best = e1, order_ = 1;
      if (known_ >= 2) {
        c2_ = 2 * c1_ - c2_;  // order 2's prediction (c2 is not needed after this)
        if (mass_distance2(mass, c_, &c2_) < best) order_ = 2;
      }
    }
    std::swap(c2_, c1_);
    std::swap(c1_, c_);
    known_ = known_ < 2 ? known_ + 1 : 2;
  } else {
    known_ = 0, order_ = 0;
  }
  started_ = true;
  start_ = w;
  x = w;
  if (order_ >= 1 && known_ >= 1) x += c1_;
  if (order_ == 2 && known_ >= 2) x += c1_ - c2_;
}

}  // namespace toonfem::detail
