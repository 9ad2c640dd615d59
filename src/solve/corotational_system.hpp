// Per-element co-rotation (ERS and hybrid): element rotations Re warm-started from the previous
// step, internal forces (3), and the rotated stiffness (7) assembled every step into a sparsity
// pattern computed once, with a precomputed map from each element's 144 entries to the values
// array, so assembly is a scatter-add with no searching or allocation.
#pragma once

#include <vector>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem::detail {

/// Symmetric 3N×3N matrix with the node-adjacency pattern of a tet mesh and an element scatter map.
class ElementPattern {
 public:
  explicit ElementPattern(const RestModel& rest);
  SparseMatrix matrix;                  ///< values zero after construction
  std::vector<std::array<int, 144>> slot;  ///< per tet: value index of entry (3a+r, 3b+c), row-major 12×12
  std::vector<int> diagonal;            ///< value index of (i, i) for each DOF
  std::vector<std::array<int, 9>> node_block;  ///< value indices of each node's 3×3 diagonal block
  void scatter(Index e, const Mat12& Ke, Real scale);  ///< matrix += scale · Ke at tet e
};

class CorotationalSystem {
 public:
  explicit CorotationalSystem(const RestModel& rest);

  void update_rotations(const VecX& x, const RotationExtraction& settings);
  /// f = Σ −Re Ke (Reᵀ x_e − X_e); G = (1 + hα)M + (hβ + h²) Σ Re Ke Reᵀ.
  void assemble(const VecX& x, Real h, VecX& f);
  void apply(const VecX& in, VecX& out) const { out.noalias() = pattern_.matrix * in; }
  const SparseMatrix& system() const { return pattern_.matrix; }
  /// Inverses of G's 3×3 diagonal blocks, for the block-Jacobi preconditioner.
  void inverse_diagonal_blocks(std::vector<Mat3>& out) const;
  Mat3 rotation(Index e) const { return rotations_[e].toRotationMatrix(); }
  void reset_rotations(const Mat3& R) { std::fill(rotations_.begin(), rotations_.end(), Quat(R)); }
  /// Elastic energy Σ ½ uᵀ Ke u at x, with each element's rotation extracted from x.
  Real energy(const VecX& x, const RotationExtraction& settings) const;

 private:
  const RestModel& rest_;
  std::vector<Quat> rotations_;
  ElementPattern pattern_;
};

}  // namespace toonfem::detail
