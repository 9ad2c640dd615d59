// Preconditioned conjugate gradients on a symmetric positive definite operator, with a filter for
// fixed degrees of freedom (Baraff & Witkin 1998 style projection): fixed entries of the solution
// stay at zero, and the iteration runs on the free subspace only.
#pragma once

#include <functional>
#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem {

using LinearOperator = std::function<void(const VecX& in, VecX& out)>;

struct PcgSettings {
  Real tolerance = 1e-4;    ///< stop when ‖r‖ ≤ tolerance · ‖b‖ (relative residual)
  int max_iterations = 200; ///< cap; the report says whether the tolerance was met
};

struct PcgReport {
  int iterations = 0;
  Real relative_residual = 0;
  bool converged = false;
};

/// Solves A x = b starting from x (warm start). fixed_dofs, when non-empty, has one flag per DOF;
/// flagged entries of x are set to zero and ignored. Preconditioner applies M⁻¹.
PcgReport pcg_solve(const LinearOperator& A, const LinearOperator& preconditioner, const VecX& b, VecX& x,
                    const std::vector<char>& fixed_dofs, const PcgSettings& settings);

}  // namespace toonfem
