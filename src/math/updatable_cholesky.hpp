// A dense Cholesky factor L Lᵀ = D of a symmetric positive definite matrix that gives up a row
// and column, or takes a new last one, in O(m²) instead of being factored again in O(m³/3): the
// contact rows of a body's capacitance solve, where the active-set passes of a step release a
// contact or flip one between sticking (three rows) and sliding (one) and keep all the others.
//
// Removing row and column q leaves, below and right of it, L₃₃ L₃₃ᵀ + l l ᵀ (l: column q below
// the diagonal), a rank-one update of L₃₃ (Golub & Van Loan, Matrix Computations, §6.5.4); a new
// last row is [xᵀ γ] with L x = d and γ² = δ − xᵀx.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem::detail {

class UpdatableCholesky {
 public:
  int size() const { return m_; }
  /// L, lower triangular, size() × size().
  auto lower() const {
    return Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>(L_.data(), m_, m_, Eigen::OuterStride<>(ld_))
        .triangularView<Eigen::Lower>();
  }
  void clear() { m_ = 0; }
  /// Factors the m × m matrix with entries entry(i, j) (read for j ≤ i) from scratch; false if it
  /// is not positive definite (then the factor is empty).
  template <class Entry>
  bool factor(int m, Entry&& entry) {
    reserve(m);
    for (int j = 0; j < m; ++j)
      for (int i = j; i < m; ++i) at(i, j) = entry(i, j);
    m_ = m;
    Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>> D(L_.data(), m, m, Eigen::OuterStride<>(ld_));
    if (Eigen::LLT<Eigen::Ref<Eigen::MatrixXd, 0, Eigen::OuterStride<>>>(D).info() != Eigen::Success) return m_ = 0, false;
    return true;
  }
  /// Adds a last row and column: d[j] = D(m, j) for the m rows there are, diagonal D(m, m). false,
  /// the factor unchanged, if D would not be positive definite.
  bool append(const Real* d, Real diagonal) {
    reserve(m_ + 1);
    Real* x = &at(m_, 0);  // the new row, stored with stride ld_: solved in a contiguous copy
    scratch_.assign(d, d + m_);
    Eigen::Map<Eigen::VectorXd> y(scratch_.data(), m_);
    lower().solveInPlace(y);
    const Real gamma2 = diagonal - y.squaredNorm();
    if (!(gamma2 > 1e-12 * std::abs(diagonal))) return false;
    for (int j = 0; j < m_; ++j) x[static_cast<std::size_t>(j) * ld_] = y[j];
    at(m_, m_) = std::sqrt(gamma2);
    ++m_;
    return true;
  }
  /// Removes row and column q.
  void remove(int q) {
    const int m = m_;
    scratch_.resize(m);
    Real* x = scratch_.data();
    for (int i = q + 1; i < m; ++i) x[i] = at(i, q);
    for (int j = q + 1; j < m; ++j) {  // L₃₃ L₃₃ᵀ + x xᵀ
      const Real ljj = at(j, j), r = std::hypot(ljj, x[j]), c = r / ljj, s = x[j] / ljj;
      at(j, j) = r;
      for (int i = j + 1; i < m; ++i) {
        Real& lij = at(i, j);
        lij = (lij + s * x[i]) / c;
        x[i] = c * x[i] - s * lij;
      }
    }
    // Row and column q out: what is below row q moves up one, what is right of column q left one.
    for (int j = 0; j < m - 1; ++j)
      for (int i = std::max(j, q); i < m - 1; ++i) at(i, j) = at(i + 1, j < q ? j : j + 1);
    m_ = m - 1;
  }
  /// Solves L Lᵀ x = r in place (x: size() entries).
  void solve(Real* x) const {
    Eigen::Map<Eigen::VectorXd> y(x, m_);
    const auto L = lower();
    L.solveInPlace(y);
    L.transpose().solveInPlace(y);
  }

 private:
  Real& at(int i, int j) { return L_[static_cast<std::size_t>(j) * ld_ + i]; }
  /// Room for m rows, the factor kept: half as many again (at least 24) when it must grow, so a
  /// body whose contact count grows a little allocates nothing.
  void reserve(int m) {
    if (m <= ld_) return;
    const int ld = std::max(m + m / 2, 24);
    std::vector<Real> L(static_cast<std::size_t>(ld) * ld, 0.0);
    for (int j = 0; j < m_; ++j)
      for (int i = j; i < m_; ++i) L[static_cast<std::size_t>(j) * ld + i] = at(i, j);
    L_.swap(L);
    ld_ = ld;
    scratch_.reserve(ld);
  }

  std::vector<Real> L_;  ///< column-major, leading dimension ld_; the lower triangle of the first m_ × m_
  std::vector<Real> scratch_;
  int m_ = 0, ld_ = 0;
};

}  // namespace toonfem::detail
