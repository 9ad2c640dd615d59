// The split solver (ours, after Kugelstadt, Koschier & Bender 2018, "Fast Corotated FEM using
// Operator Splitting"): implicit Euler as the minimisation of
//
//   ½‖x − x̃‖²_M + h² Σₑ Vₑ [ μ ‖Fₑ − Rₑ Tₑ‖² + (3λ/2) ‖Fₑ − Pₑ‖² ],   x̃ = xₙ + h vₙ + h² M⁻¹ f_ext,
//
// by local–global iterations. The local step fits every element: Rₑ = polar(Fₑ Tₑ) (warm-started,
// in SIMD lanes), with Tₑ = I + ε_c,ₑ the control strain of DESIGN §3 (squash and stretch land
// here, as the target of the fit), and Pₑ = Fₑ − Rₑ Cₑ/3 the projection of Fₑ onto tr(Rₑᵀ F) = 3 + tr ε_c
// with Cₑ = tr(Rₑᵀ Fₑ) − 3 − tr ε_c. With Rₑ the polar rotation both terms together are exactly the
// co-rotated linear energy the other solvers use, V (μ ‖ε − ε_c‖² + λ/2 tr(ε − ε_c)²): the volume term
// (λ/2) Cₑ² equals (3λ/2)‖F − P‖². So both enter the global step with constant weights, and the global
// matrix
//
//   A = (1 + hα) M + (h² + hβ) w L,   L = Σₑ Vₑ gₐ·g_b (scalar, over nodes),  w = 2μ + 3λ,
//
// is the same for x, y and z and never changes: factored once per (rest model, h, damping, pinned
// set), shared by every body of the rest model, and each global step is three triangular-solve
// pairs done together. w majorises the co-rotated stiffness (2μ‖ε‖² + λ tr(ε)² ≤ (2μ + 3λ)‖∇u‖²), so
// each pass lowers the objective; a fixed point of the passes is an exact stationary point, so
// the static deflection is that of the converged element solver whatever the number of passes per
// step (Kugelstadt et al. instead do the volume term by constraint passes after the global step,
// whose fixed point is off by the splitting error: visibly too soft on stiff bodies).
//
// Rayleigh damping: α through A; the stiffness part β as the same two projections of the
// velocity gradient with the element's spin removed (Rₑ skew(RₑᵀḞ)), so rigid rotation is not damped.
//
// In velocity form (what the world solves): A v = rhs + h (f(x_k) − f(x_0)) with rhs = M vₙ +
// h (f_ext + f(x_0)), f(x) = Σₑ Vₑ [(Ŷₑ − w Fₙ,ₑ) + β Ŷ′ₑ] gₐ per corner (Ŷ = 2μ R T + 3λ P, Ŷ′ its rate
// form), x_k = xₙ + h v_k, starting from x_0 = xₙ + h vₙ (at rest this is xₙ, so a resting pinned body
// sits exactly at its static equilibrium).
#pragma once

#include <numeric>
#include <vector>

#include "fem/element_lanes.hpp"
#include "solve/capacitance.hpp"
#include "solve/shared_solver_data.hpp"
#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem {
class Executor;
}

namespace toonfem::detail {

class SplitSystem {
 public:
  explicit SplitSystem(const RestModel& rest);
  void set_executor(Executor* ex) { ex_ = ex; }

  Result<bool> prepare(Real h, const std::vector<char>& fixed_nodes, const FactorOptions& options);
  /// Starts a step at (x, v): remembers them and Fₙ, and the control strains to fit (null: none;
  /// one strain for all elements or one per element, rest frame, Voigt).
  void begin_step(const VecX& x, const VecX& v, const std::vector<Vec6>* control);
  /// f(x, v) of the header for the iterate x = xₙ + h v (the local step), into f (3N).
  void local_step(const VecX& v, VecX& f, const RotationExtraction& settings);
  /// How many inverted elements (det F < 0) the last local step fitted.
  Index fitted_inverted() const { return std::accumulate(inverted_.begin(), inverted_.end(), Index(0)); }
  /// v = A⁻¹ (rhs + Cᵀλ) under the constraints (capacitance on the factor); impulses per normal
  /// constraint. With SolveScope::constrained_nodes and contact rows, v only at the constrained
  /// nodes (then true).
  bool global_step(const VecX& rhs, const VelocityConstraints& c, VecX& v, std::vector<Real>* impulses,
                   SolveScope scope = SolveScope::all_nodes);
  /// out = A in.
  void apply(const VecX& in, VecX& out) const;

  Mat3 rotation(Index e) const;
  void reset_rotations(const Mat3& R);
  Real h() const { return h_; }
  bool factored() const { return factor_ != nullptr; }
  bool free_body() const { return free_; }
  const std::vector<QuatL>& rotations() const { return q_; }
  const std::vector<Mat3L>& rotation_lanes() const { return R_; }

 private:
  const RestModel& rest_;
  const ElementLanes& lanes_;
  Executor* ex_ = nullptr;
  SharedFactor factor_;
  FactorKey key_;
  std::vector<char> fixed_;
  bool free_ = true;
  Real h_ = 0, beta_ = 0, w_ = 0;
  std::vector<QuatL> q_;
  std::vector<Mat3L> R_;
  std::vector<Mat3L> Fn_;       ///< Fₙ per block at the step's start
  VecX xn_, xk_;
  const std::vector<Vec6>* control_ = nullptr;
  std::vector<Real> corners_;
  std::vector<Index> inverted_;  ///< per block: how many of its lanes the last local step found inverted
  mutable Eigen::Matrix<Real, Eigen::Dynamic, 3> LX_;  ///< apply()'s L Xᵀ, kept for its storage
  NodeCholesky::Workspace work_;
  CapacitanceSolver contacts_;
};

}  // namespace toonfem::detail
