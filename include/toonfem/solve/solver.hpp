// The three deformable solvers of DESIGN §2 behind one interface, split into the step phases of
// §7 so the world can time each: rotations (3), internal forces and stiffness (4), solve (5).
//
//   element (ERS): per-element rotations Re, K = Σ Re Ke Reᵀ reassembled every step into a fixed
//                  sparsity pattern, PCG (Jacobi) warm-started from v(n). Accurate.
//   global  (GRS): one rotation Rg per body (shape matching), G0 = M + hD0 + h²K0 factored once,
//                  v = Rg G0⁻¹ Rgᵀ b; internal forces' net torque removed. Fast.
//   hybrid       : ERS forces and system, PCG preconditioned by the GRS factorisation.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/solve/constraints.hpp"
#include "toonfem/solve/pcg.hpp"

namespace toonfem {

enum class SolverKind { element, global, hybrid };

std::string_view to_string(SolverKind kind);
/// Accepts "element"/"ers", "global"/"grs", "hybrid".
Result<SolverKind> parse_solver_kind(std::string_view name);

struct SolverSettings {
  SolverKind kind = SolverKind::global;
  PcgSettings pcg;                ///< ERS and hybrid: relative tolerance and iteration cap
  RotationExtraction rotation;    ///< Müller et al. 2016 iteration controls (element rotations)
  /// GRS body rotation Rg: updated only when it is off by more than this, radians. The deadband
  /// cuts a feedback loop in which a stiff body's round-off-level deformation moves its (lagged,
  /// explicitly treated) body rotation, which deforms it further: seen as a slow exponential
  /// blow-up of a resting GRS body at E = 1e9 Pa. 1e-6 rad is far below anything visible.
  Real body_rotation_tolerance = 1e-6;
  /// GRS only: relative PCG tolerance of its solves under contact constraints. The constrained
  /// velocities are met exactly whatever it is; it sets how precisely the rest of the body
  /// responds, which GRS approximates anyway. Looser is faster (1e-2: ~4 iterations, not ~12).
  Real global_contact_tolerance = 1e-2;
};

/// What one solve did, for the StepProfile and for callers that check convergence.
struct SolveReport {
  int iterations = 0;             ///< PCG iterations (0 for GRS's direct solve)
  Real relative_residual = 0;     ///< ‖G v − b‖ / ‖b‖ (PCG's estimate; GRS: exact solve)
  bool converged = true;
  int factorizations = 0;         ///< G0 factorisations done in prepare (GRS, hybrid)
};

class DeformableSolver {
 public:
  virtual ~DeformableSolver() = default;
  virtual SolverKind kind() const = 0;
  const RestModel& rest() const { return *rest_; }

  /// Sets the time step and fixed nodes (one flag per node). Refactors G0 only when h, the fixed
  /// set or the material changed. Must be called before the first step.
  virtual void prepare(Real h, const std::vector<char>& fixed_nodes) = 0;
  /// Phase 3: element rotations (ERS, hybrid) or the body rotation (GRS, hybrid) at positions x.
  virtual void update_rotations(const VecX& x) = 0;
  /// Phase 4: internal elastic forces f (3N) at x, and for ERS/hybrid the rotated stiffness into
  /// the system matrix G = (1 + hα)M + (hβ + h²)K.
  virtual void internal_forces(const VecX& x, VecX& f) = 0;
  /// Phase 5: solves G v = rhs under the velocity constraints (pinned nodes, which must match those
  /// given to prepare(), and contact normals); v holds a warm start on entry, v(n+1) on exit.
  virtual SolveReport solve(const VecX& rhs, VecX& v, const VelocityConstraints& constraints) = 0;
  /// Solve with only the pinned nodes of prepare().
  SolveReport solve(const VecX& rhs, VecX& v) { return solve(rhs, v, VelocityConstraints{pinned_, {}}); }

  /// Rotation used for element e in the last update_rotations (Rg for every element under GRS).
  virtual Mat3 element_rotation(Index e) const = 0;
  /// Elastic energy at x with the current rotations, J.
  virtual Real elastic_energy(const VecX& x) const = 0;
  /// Applies the current system matrix G (for tests and diagnostics): out = G in.
  virtual void apply_system(const VecX& in, VecX& out) const = 0;

  /// Sets every element's (and the body's) rotation warm start to R, e.g. after placing a body.
  virtual void reset_rotations(const Mat3& R) = 0;

 protected:
  explicit DeformableSolver(std::shared_ptr<const RestModel> rest) : rest_(std::move(rest)) {}
  std::shared_ptr<const RestModel> rest_;
  std::vector<char> pinned_;  ///< the fixed nodes given to prepare()
};

std::unique_ptr<DeformableSolver> make_solver(std::shared_ptr<const RestModel> rest,
                                              const SolverSettings& settings);

}  // namespace toonfem
