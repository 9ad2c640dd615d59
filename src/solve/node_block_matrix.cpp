#include "solve/node_block_matrix.hpp"

#include <algorithm>

namespace toonfem::detail {

NodeBlockMatrix::NodeBlockMatrix(const SparseMatrix& A) : n_(static_cast<Index>(A.rows() / 3)) {
  // The pattern: every (node row, node column) pair with a stored entry, sorted by row then column.
  std::vector<std::pair<int, int>> pattern;
  pattern.reserve(static_cast<std::size_t>(A.nonZeros() / 9 + 1));
  for (int c = 0; c < A.outerSize(); ++c)
    for (SparseMatrix::InnerIterator it(A, c); it; ++it) pattern.push_back({static_cast<int>(it.row() / 3), static_cast<int>(it.col() / 3)});
  std::sort(pattern.begin(), pattern.end());
  pattern.erase(std::unique(pattern.begin(), pattern.end()), pattern.end());
  row_start_.assign(static_cast<std::size_t>(n_) + 1, 0);
  col_.resize(pattern.size());
  for (std::size_t k = 0; k < pattern.size(); ++k) {
    ++row_start_[static_cast<std::size_t>(pattern[k].first) + 1];
    col_[k] = pattern[k].second;
  }
  for (Index i = 0; i < n_; ++i) row_start_[i + 1] += row_start_[i];
  values_.assign(9 * pattern.size(), 0.0);
  for (int c = 0; c < A.outerSize(); ++c)
    for (SparseMatrix::InnerIterator it(A, c); it; ++it) {
      const int I = static_cast<int>(it.row() / 3), J = static_cast<int>(it.col() / 3);
      const auto begin = col_.begin() + row_start_[I], end = col_.begin() + row_start_[I + 1];
      const auto k = static_cast<std::size_t>(std::lower_bound(begin, end, J) - col_.begin());
      values_[9 * k + 3 * (it.col() % 3) + (it.row() % 3)] = it.value();
    }
}

void NodeBlockMatrix::multiply(const VecX& x, VecX& y) const {
  y.resize(3 * n_);
  const Real* v = values_.data();
  for (Index i = 0; i < n_; ++i) {
    Vec3 acc = Vec3::Zero();
    for (int k = row_start_[i]; k < row_start_[i + 1]; ++k) acc.noalias() += Eigen::Map<const Mat3>(v + 9 * k) * x.segment<3>(3 * col_[k]);
    y.segment<3>(3 * i) = acc;
  }
}

}  // namespace toonfem::detail
