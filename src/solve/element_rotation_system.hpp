// Per-element co-rotation (ERS, hybrid): element rotations Re warm-started from the previous step,
// internal forces (3), and products with the rotated stiffness (7) K = Σ Re Ke Reᵀ — matrix-free,
// element by element in SIMD lanes (K_e p = Re Ke Reᵀ p_e computed as the stress of the
// un-rotated displacement gradient), so nothing is assembled per step. The assembled matrix is
// built only for the direct fallback of a solve that did not converge.
#pragma once

#include <vector>

#include "fem/element_lanes.hpp"
#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem {
class Executor;
}

namespace toonfem::detail {

/// Σ V (μ ‖ε‖² + λ/2 tr(ε)²) at x with every element's rotation extracted from x, warm-started
/// from `warm` (per block; not changed): the co-rotated linear energy of every per-element solver.
Real corotated_energy(const RestModel& rest, const std::vector<QuatL>& warm, const VecX& x, const RotationExtraction& settings,
                      Executor* ex);

/// One rotation per node: the polar rotation of the volume-weighted sum of its elements' rotations
/// R (per block), warm-started from q (N, updated); scratch is reused between calls.
void node_rotations(const RestModel& rest, const std::vector<Mat3L>& R, std::vector<Quat>& q, std::vector<Real>& scratch,
                    Executor* ex);

/// out = (mass_scale M + stiffness_scale Σ Re Ke Reᵀ) in, matrix-free, with the rotations R (per block).
void apply_corotated_system(const RestModel& rest, const std::vector<Mat3L>& R, Real mass_scale, Real stiffness_scale,
                            const VecX& in, VecX& out, std::vector<Real>& corners, Executor* ex);

class ElementRotationSystem {
 public:
  explicit ElementRotationSystem(const RestModel& rest);

  void set_executor(Executor* ex) { ex_ = ex; }
  /// Re of every element at x (warm-started; Müller et al. 2016).
  void update_rotations(const VecX& x, const RotationExtraction& settings);
  /// (3) f = Σ −Re Ke (Reᵀ x_e − X_e), with the rotations of the last update.
  void internal_forces(const VecX& x, VecX& f);
  /// out = K in (K = Σ Re Ke Reᵀ).
  void apply_stiffness(const VecX& in, VecX& out) const;
  /// out = (mass_scale M + stiffness_scale K) in.
  void apply_system(Real mass_scale, Real stiffness_scale, const VecX& in, VecX& out) const;
  /// Inverses of the 3×3 node blocks of mass_scale M + stiffness_scale K (block Jacobi).
  void inverse_diagonal_blocks(Real mass_scale, Real stiffness_scale, std::vector<Mat3>& out) const;
  /// One rotation per node: the polar rotation of the volume-weighted sum of its elements' Re
  /// (warm-started from the last call).
  void node_rotations(std::vector<Quat>& inout) const { detail::node_rotations(rest_, R_, inout, corners_, ex_); }
  /// mass_scale M + stiffness_scale K assembled (3N × 3N, lower triangle and diagonal).
  SparseMatrix assemble(Real mass_scale, Real stiffness_scale) const;

  Mat3 rotation(Index e) const;
  void reset_rotations(const Mat3& R);
  /// Elastic energy Σ V (μ ‖ε‖² + λ/2 tr(ε)²) at x, each element's rotation extracted from x.
  Real energy(const VecX& x, const RotationExtraction& settings) const { return corotated_energy(rest_, q_, x, settings, ex_); }

 private:
  const RestModel& rest_;
  const ElementLanes& lanes_;
  Executor* ex_ = nullptr;
  std::vector<QuatL> q_;        ///< per block
  std::vector<Mat3L> R_;        ///< per block, from q_
  mutable std::vector<Real> corners_;  ///< per-corner scratch (store_corner layout), 3 to 9 values per corner
};

}  // namespace toonfem::detail
