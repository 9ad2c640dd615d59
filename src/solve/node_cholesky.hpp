// Sparse Cholesky factorisation A = P Lᵀ... of the symmetric positive definite systems of a tet
// mesh, and solves on node-major 3N vectors (node i at [3i, 3i + 3)).
//
// Two structures:
//   scalar  A = S ⊗ I₃ with S an n×n matrix over nodes (the split solver's matrix and the element
//           solver's preconditioner): S is factored once and every solve treats x, y and z
//           together, so a node's three values share one index load and one multiply-add.
//   block   a general 3N×3N matrix with 3×3 node blocks (the GRS rest system G0): the node graph is
//           ordered (fill-reducing), each node's three unknowns kept together, and the factor is
//           stored as 3×3 blocks.
//
// Backends: CHOLMOD (supernodal, METIS or AMD ordering; SuiteSparse) when the build has it,
// else Eigen's simplicial LLᵀ with AMD. Either way the factor is copied into our own row-wise
// layout, whose solves are fixed-order loops: bit-identical results whatever the thread count, and
// a shared factor can be used by several bodies at once (the caller owns the workspace).
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"
#include "toonfem/solve/factor_progress.hpp"

namespace toonfem::detail {

/// Borrowed for the call that factors (a solver's prepare runs every step: no copies).
struct FactorOptions {
  std::string_view what;                      ///< for progress messages
  const FactorProgressFn* progress = nullptr;  ///< may be null or empty
  std::string_view what_suffix;               ///< appended to what (built only when progress is shown)
};

class NodeCholesky {
 public:
  enum class Structure { scalar, block };

  /// Factors A (both triangles or the lower one stored; the lower is read). scalar: A is n×n;
  /// block: A is 3n×3n. Fails with a message if A is not positive definite.
  static Result<std::shared_ptr<const NodeCholesky>> factor(const SparseMatrix& A, Structure structure,
                                                            const FactorOptions& options = {});

  /// Scratch space of one solving thread (a shared factor's only mutable state is the cache of
  /// inverse columns below, filled once per column under std::call_once).
  struct Workspace {
    std::vector<Real> y;
    VecX unit, column;  // solve_unit and inverse_column: a unit right-hand side and its solution
  };

  /// x = A⁻¹ b for node-major 3N vectors (x and b may be the same vector).
  void solve(const VecX& b, VecX& x, Workspace& w) const;
  /// The same with the factor's entries rounded to single precision (sums still in double), for
  /// preconditioners: half the bytes a solve reads, and a relative change of the operator of about
  /// 1e-7, far below any PCG tolerance. Block structure; the rounded copy is made on first use.
  void solve_single(const VecX& b, VecX& x, Workspace& w) const;
  /// Scalar structure only: the n-vector S⁻¹ eᵢ (column i of S⁻¹), for capacitance matrices.
  void solve_unit(Index i, std::vector<Real>& out, Workspace& w) const;
  /// Block structure only: node k's column block of A⁻¹ (the 3n × 3 columns 3k … 3k + 2) into X,
  /// column-major with leading dimension 3n. One pass over the factor for the three right-hand
  /// sides at once, the forward one from k's place in the elimination order (the entries before
  /// it are zero): about the cost of one solve, not three.
  void solve_node_block(Index k, Real* X, Workspace& w) const;

  /// Node k's column block of A⁻¹ — block: the 3n × 3 columns 3k … 3k + 2, column-major (the
  /// solves of the three unit vectors); scalar: the n-vector S⁻¹ eₖ — computed on first use and kept
  /// with the factor, so that every body sharing it (a pile of balls of one rest model) reads the
  /// same columns instead of each caching its own (capacitance.hpp). Only for factors whose whole
  /// inverse would take at most kSharedInverseBytes (shares_inverse_columns()); thread-safe.
  const Real* inverse_column(Index k, Workspace& w) const;
  bool shares_inverse_columns() const { return inverse_ != nullptr; }
  static constexpr std::size_t kSharedInverseBytes = std::size_t(2) << 20;

  Structure structure() const { return structure_; }
  Index num_nodes() const { return n_; }
  long factor_entries() const { return static_cast<long>(col_.size()); }  ///< node entries (blocks) of L
  double flops() const { return flops_; }          ///< of the numeric factorisation (estimate)
  double seconds() const { return seconds_; }      ///< analysis + numeric factorisation, wall
  const std::string& backend() const { return backend_; }

 private:
  NodeCholesky() = default;
  /// Fills the row-wise node layout from a lower-triangular CSC factor over permuted unknowns.
  bool adopt_factor(Index dofs, const int* col_ptr, const int* row_idx, const Real* values);

  Structure structure_ = Structure::scalar;
  Index n_ = 0;
  std::vector<Index> perm_;        ///< perm_[k] = original node at position k
  std::vector<Index> place_;       ///< place_[i] = position of node i (perm_'s inverse)
  std::vector<int> row_ptr_, col_; ///< L by node rows; each row's last entry is its diagonal
  std::vector<Real> val_;          ///< scalar: one value per entry; block: 12 (three rows of 3, each padded to 4)
  std::vector<int> below_ptr_, below_row_;  ///< scalar: L's columns below the diagonal (Lᵀ by rows)
  std::vector<Real> below_val_;
  std::vector<Real> diag_inv_;     ///< scalar: 1/Lᵢᵢ; block: the inverse of the lower-triangular diagonal block (row-major 3×3)
  double flops_ = 0, seconds_ = 0;
  std::string backend_;
  /// The columns inverse_column() has computed (each once); null when the factor is too large.
  struct InverseColumns {
    std::unique_ptr<std::once_flag[]> once;
    std::vector<std::unique_ptr<Real[]>> column;
  };
  std::unique_ptr<InverseColumns> inverse_;
  mutable std::once_flag single_once_;
  mutable std::vector<float> single_;  ///< val_ rounded (solve_single)
  template <class T>
  void solve_impl(const VecX& b, VecX& x, Workspace& w, const T* values) const;
};

}  // namespace toonfem::detail
