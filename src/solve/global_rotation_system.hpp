// One rotation per body (GRS; its factor is also the hybrid's preconditioner). Rg is the polar
// rotation of the shape-matching matrix Apq = Σ mᵢ (xᵢ − c)(Xᵢ − c0)ᵀ. Because M is lumped and D
// is Rayleigh, Rg commutes with M, so G = Rg G0 Rgᵀ with G0 = (1 + hα)M + (hβ + h²)K0 factored once
// per (rest model, h, damping, pinned set) and shared by every body of that rest model; a solve is
// rotate, back-substitute, rotate. Contacts are constraints on that same factor (capacitance.hpp).
#pragma once

#include <vector>

#include "solve/capacitance.hpp"
#include "solve/shared_solver_data.hpp"
#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem::detail {

class GlobalRotationSystem {
 public:
  explicit GlobalRotationSystem(const RestModel& rest);

  /// Gets the factor of G0 for (h, fixed set) (building it if no body has). Returns whether it
  /// was built now; an error if G0 is not positive definite.
  Result<bool> prepare(Real h, const std::vector<char>& fixed_nodes, const FactorOptions& options);
  void update_rotation(const VecX& x, const RotationExtraction& settings);
  /// f = −Rg K0 (Rgᵀ x − X) (net force removed on free bodies: it is zero up to round-off).
  void internal_forces(const VecX& x, VecX& f) const;
  /// out = Rg G0⁻¹ Rgᵀ in (fixed nodes' entries zero).
  void solve(const VecX& in, VecX& out) const;
  /// out = Q G0⁻¹ Qᵀ in with one rotation per node (hybrid's preconditioner, and the split solver's
  /// correction passes'): with the factor rounded to single precision (NodeCholesky::solve_single).
  void solve_node_rotated(const std::vector<Mat3>& Q, const VecX& in, VecX& out) const;
  /// Solves G v = rhs + Cᵀλ under the contact constraints exactly on the factor (capacitance);
  /// with SolveScope::constrained_nodes and contact rows, only at the constrained nodes (then true).
  bool solve_constrained(const VecX& rhs, const VelocityConstraints& c, VecX& v, std::vector<Real>* impulses,
                         SolveScope scope = SolveScope::all_nodes);
  /// The compliance of contact rows under c, the last solve_constrained()'s constraints
  /// (CapacitanceSolver::compliance); false where it is not at hand.
  bool compliance(const VelocityConstraints& c, std::span<const ContactPoint> points, float* W) {
    return factor_ && contacts_.compliance(*factor_, R_, c, points, W, call_scratch().work);
  }
  /// The same with one rotation per node (Q G0 Qᵀ v = rhs + Cᵀλ).
  void solve_constrained(const std::vector<Mat3>& Q, const VecX& rhs, const VelocityConstraints& c, VecX& v,
                         std::vector<Real>* impulses) {
    node_contacts_.solve(*factor_, Q, rhs, c, v, impulses, call_scratch().work);
  }
  /// out = Rg G0 Rgᵀ in.
  void apply(const VecX& in, VecX& out) const;
  const Mat3& rotation() const { return R_; }
  void reset_rotation(const Mat3& R) { q_ = Quat(R); R_ = R; }
  /// ½ uᵀ K0 u, u = Rgᵀ x − X, with Rg extracted from x.
  Real energy(const VecX& x, const RotationExtraction& settings) const;
  bool factored() const { return factor_ != nullptr; }
  bool free_body() const { return free_; }
  const NodeCholesky* factor() const { return factor_.get(); }

 private:
  Quat shape_matching_rotation(const VecX& x, Quat warm, const RotationExtraction& settings) const;
  static void rotate(const Mat3& R, const VecX& in, VecX& out);
  // Scratch of one call (nothing in it outlives the call), per thread (detail::thread_scratch):
  // as members of each body's system these held 4.7 MB in a 1000-ball pile.
  struct CallScratch {
    NodeCholesky::Workspace work;
    VecX a, b;
  };
  CallScratch& call_scratch() const;

  const RestModel& rest_;
  const NodeBlockMatrix& K0_;  // the rest stiffness, shared by the rest model's bodies
  SharedFactor factor_;
  FactorKey key_;
  std::vector<char> fixed_;
  bool free_ = true;
  Real mass_scale_ = 1, stiffness_scale_ = 0;
  Quat q_ = Quat::Identity();
  Mat3 R_ = Mat3::Identity();
  CapacitanceSolver contacts_, node_contacts_;
};

/// Removes the net force from f with corrections proportional to mass: fᵢ −= mᵢ F / M.
void remove_net_force(const VecX& mass, VecX& f);
/// A body's mass centre and its inertia about it at positions x, for the momentum corrections:
/// a step's solves all take them at the step's positions, so a solver computes them once a step.
struct MassFrame {
  Vec3 center = Vec3::Zero();
  Mat3 inertia = Mat3::Zero();
};
MassFrame mass_frame(const VecX& mass, const VecX& x);
/// Adds the rigid spin Δω × (xᵢ − c) to v so that Σ mᵢ xᵢ × vᵢ equals target (frame: of x).
void restore_angular_momentum(const VecX& mass, const VecX& x, const MassFrame& frame, const Vec3& target, VecX& v);
/// The momentum correction of a free body after solving G v = rhs with internal forces f_in at x:
/// restores the angular momentum that rhs − h f_in carries, so that the internal forces and the
/// linearised step change none of it.
void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x, const MassFrame& frame,
                                              const VecX& f_in, const VecX& rhs, VecX& v);
void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x,
                                              const VecX& f_in, const VecX& rhs, VecX& v);
/// The same with the internal forces' torque Σ xᵢ × f_in,ᵢ given in place of the forces.
void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x, const MassFrame& frame,
                                              const Vec3& internal_torque, const VecX& rhs, VecX& v);
/// Σ xᵢ × fᵢ.
Vec3 torque_about_origin(const VecX& x, const VecX& f);
/// An inexact solution does not conserve linear momentum, while the exact one does: with 1ᵀK = 0
/// and Σ f_in = 0, summing G v = b over nodes gives (1 + hα) Σ mᵢ vᵢ = Σ bᵢ. For a free body the
/// uniform velocity shift that restores this is the M-orthogonal projection of the error onto
/// translations, and it changes no deformation.
void restore_linear_momentum(const RestModel& rest, Real h, const VecX& rhs, VecX& v);

}  // namespace toonfem::detail
