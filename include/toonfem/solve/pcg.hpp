// Preconditioned conjugate gradients on a symmetric positive definite operator with velocity
// constraints (Baraff & Witkin 1998's modified PCG): the constrained components of the solution
// are held at their prescribed values and the iteration runs on the free subspace only.
#pragma once

#include <functional>

#include "toonfem/math/types.hpp"
#include "toonfem/solve/constraints.hpp"

namespace toonfem {

using LinearOperator = std::function<void(const VecX& in, VecX& out)>;

struct PcgSettings {
  Real tolerance = 1e-4;    ///< stop when ‖r‖ ≤ tolerance · ‖b‖ (relative residual, free subspace)
  int max_iterations = 200; ///< cap; the report says whether the tolerance was met
};

struct PcgReport {
  int iterations = 0;
  Real relative_residual = 0;
  bool converged = false;
};

/// Solves S A x = S b with x = S y + z (z the prescribed components), starting from x.
PcgReport pcg_solve(const LinearOperator& A, const LinearOperator& preconditioner, const VecX& b, VecX& x,
                    const VelocityConstraints& constraints, const PcgSettings& settings);

}  // namespace toonfem
