// Preconditioned conjugate gradients on a symmetric positive definite operator with velocity
// constraints (Baraff & Witkin 1998's modified PCG): the constrained components of the solution
// are held at their prescribed values and the iteration runs on the free subspace only.
//
// The stop test is invariant to rigid motion and speed, and stable for stiff bodies. It measures
// the error of the current iterate in the energy norm, ‖e‖_A = √(eᵀ A e) (the square root of twice
// the kinetic-plus-elastic energy of the velocity error, since A = M + hD + h²K), estimated as
// √(rᵀ z) with z the preconditioned residual, and compares it with its value at the warm start: the
// solve is judged on the increment it computes, not on b, which holds M v and grows with the body's
// speed (a test ‖r‖ ≤ tol ‖b‖ lets a fast body stop early and a resting one never). A residual norm
// would not do either: an error left in a stiff mode (A ≫ M) comes back next step as a residual
// h²ω² times larger, so a residual test with tol h²ω² > 1 amplifies it step after step (a resting
// 1e9 Pa ball visibly shook itself loose); in the energy norm the same error is the same size next
// step, and the tolerance shrinks it. An absolute floor in m/s (an RMS velocity error over the
// body's mass, ‖e‖_M ≤ ‖e‖_A) ends solves whose warm start was already exact.
#pragma once


#include "toonfem/math/function_ref.hpp"
#include "toonfem/math/types.hpp"
#include "toonfem/solve/constraints.hpp"

namespace toonfem {

class Executor;
using LinearOperator = FunctionRef<void(const VecX& in, VecX& out)>;  ///< out = A in (borrowed for the call)

struct PcgSettings {
  /// Stop when the mass-weighted residual ‖r‖_M⁻¹ is this fraction of the impulse the solve
  /// distributes, ‖b − M x₀‖_M⁻¹ (x₀ the warm start): both are invariant to the body's speed.
  Real tolerance = 1e-4;
  int max_iterations = 200;  ///< cap; the report says whether the tolerance was met
  /// ...or when it corresponds to an RMS velocity error below this, m/s.
  Real absolute_tolerance = 1e-9;
};

struct PcgReport {
  int iterations = 0;
  Real relative_residual = 0;   ///< final ‖r‖_M⁻¹ over the impulse ‖b − M x₀‖_M⁻¹
  Real velocity_residual = 0;   ///< final error as an RMS velocity, m/s (estimated, ≥ the true one)
  bool converged = false;
};

/// Solves S A x = S b with x = S y + z (z the prescribed components), starting from x.
/// impulse_start (optional): the warm start the impulse b − M x₀ is measured from, when x holds a
/// better guess than the caller's warm start (the yardstick is then the same whatever x holds).
/// inverse_mass: 1/mᵢ per node (N). Vector operations run in fixed chunks over ex (may be null), so
/// the result does not depend on the thread count.
PcgReport pcg_solve(const LinearOperator& A, const LinearOperator& preconditioner, const VecX& b, VecX& x,
                    const VelocityConstraints& constraints, const VecX& inverse_mass, const PcgSettings& settings,
                    Executor* ex = nullptr, const VecX* impulse_start = nullptr);

}  // namespace toonfem
