// A 3N × 3N matrix stored as its 3 × 3 node blocks, by block rows, for products with node-major
// vectors: one 3 × 3 product per block, where a compressed sparse product loads an index per entry.
#pragma once

#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem::detail {

class NodeBlockMatrix {
 public:
  NodeBlockMatrix() = default;
  /// The blocks of A (3N × 3N) that hold a stored entry, whole (entries A does not store are 0).
  explicit NodeBlockMatrix(const SparseMatrix& A);

  Index num_nodes() const { return n_; }
  Index num_blocks() const { return static_cast<Index>(col_.size()); }
  /// y = A x (y is resized; it must not be x). Each node's row sums its blocks in column order.
  void multiply(const VecX& x, VecX& y) const;

 private:
  Index n_ = 0;
  std::vector<int> row_start_;  ///< per block row, where its blocks begin (n + 1)
  std::vector<int> col_;        ///< per block, its block column (node), ascending within a row
  std::vector<Real> values_;    ///< per block, 9 entries, column-major
};

}  // namespace toonfem::detail
