// One rotation per body (GRS; also the hybrid's preconditioner). Rg is the polar rotation of the
// shape-matching matrix Apq = Σ mᵢ (xᵢ − c)(Xᵢ − c0)ᵀ. Because M is lumped and D is Rayleigh, Rg
// commutes with M, so G = Rg G0 Rgᵀ with G0 = (1 + hα)M + (hβ + h²)K0 factored once per (h, fixed
// set); a solve is rotate, back-substitute, rotate.
#pragma once

#include <Eigen/SparseCholesky>
#include <vector>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem::detail {

class GlobalRotationSystem {
 public:
  explicit GlobalRotationSystem(const RestModel& rest);

  /// Refactors G0 if h or the fixed set differs from the last call. Returns true if it factored.
  bool prepare(Real h, const std::vector<char>& fixed_nodes);
  void update_rotation(const VecX& x, const RotationExtraction& settings);
  /// f = −Rg K0 (Rgᵀ x − X) (net force removed: it is zero up to round-off).
  void internal_forces(const VecX& x, VecX& f) const;
  /// out = Rg G0⁻¹ Rgᵀ in (fixed nodes' entries zero).
  void solve(const VecX& in, VecX& out) const;
  /// solve(), then the momentum correction of a free body: a single rotation leaves the internal
  /// forces with a net torque when the body bends; removing it from the forces before the solve
  /// treats a stiff term explicitly and explodes for stiff bodies, so the angular momentum the
  /// internal forces added is removed from the solved velocities instead (a rigid spin correction).
  void solve_conserving_momentum(const VecX& x, const VecX& f_in, const VecX& rhs, VecX& v) const;
  /// out = Rg G0 Rgᵀ in.
  void apply(const VecX& in, VecX& out) const;
  const Mat3& rotation() const { return R_; }
  void reset_rotation(const Mat3& R) { q_ = Quat(R); R_ = R; }
  /// ½ uᵀ K0 u, u = Rgᵀ x − X, with Rg extracted from x.
  Real energy(const VecX& x, const RotationExtraction& settings) const;
  bool factored() const { return factored_; }

 private:
  Quat shape_matching_rotation(const VecX& x, Quat warm, const RotationExtraction& settings) const;
  static void rotate(const Mat3& R, const VecX& in, VecX& out);

  const RestModel& rest_;
  SparseMatrix K0_;
  SparseMatrix G0_;
  Eigen::SimplicialLLT<SparseMatrix, Eigen::Lower, Eigen::AMDOrdering<int>> llt_;
  std::vector<char> fixed_nodes_;
  Real h_ = -1;
  bool factored_ = false;
  Quat q_ = Quat::Identity();
  Mat3 R_ = Mat3::Identity();
};

/// Removes the net force from f with corrections proportional to mass: fᵢ −= mᵢ F / M.
void remove_net_force(const VecX& mass, VecX& f);
/// Adds the rigid spin Δω × (xᵢ − c) to v so that Σ mᵢ xᵢ × vᵢ equals target.
void restore_angular_momentum(const VecX& mass, const VecX& x, const Vec3& target, VecX& v);
/// The momentum correction of a free body after solving G v = rhs with internal forces f_in at x:
/// restores the angular momentum that rhs − h f_in carries, so that the internal forces and the
/// linearised step change none of it.
void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x,
                                              const VecX& f_in, const VecX& rhs, VecX& v);

}  // namespace toonfem::detail
