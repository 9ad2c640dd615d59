// The four deformable solvers of DESIGN §2 behind one interface, split into the step phases of
// §7 so the world can time each: rotations (3), internal forces (4), solve (5).
//
//   element (ERS): per-element rotations Re, K = Σ Re Ke Reᵀ applied element by element, PCG
//                  preconditioned by the split solver's constant factor (rotation-invariant, so it
//                  does not care how the body turns), or by block Jacobi (no factorisation at all).
//   global  (GRS): one rotation Rg per body (shape matching), G0 = M + hD0 + h²K0 factored once,
//                  v = Rg G0⁻¹ Rgᵀ b; contacts as constraints on the same factor; internal forces'
//                  spurious net torque removed. Fast.
//   hybrid       : ERS forces and system, PCG preconditioned by the G0 factorisation rotated node by
//                  node (the GRS preconditioner with one rotation per node instead of per body).
//   split        : per-element rotations at prefactored cost: local–global iterations on a constant
//                  scalar matrix (solve/split_system.hpp).
//
// Converged or reported: element and hybrid solve until the mass-weighted residual of the
// increment meets its tolerance (solve/pcg.hpp); a solve that does not within the iteration cap is
// redone by a sparse direct factorisation of the same system, and the report says so.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/solve/constraints.hpp"
#include "toonfem/solve/factor_progress.hpp"
#include "toonfem/solve/pcg.hpp"

namespace toonfem {

class Executor;

enum class SolverKind { element, global, hybrid, split };

std::string_view to_string(SolverKind kind);
/// Accepts "element"/"ers", "global"/"grs", "hybrid", "split".
Result<SolverKind> parse_solver_kind(std::string_view name);

/// The preconditioner of the PCG solvers (element, hybrid).
enum class Preconditioner {
  automatic,     ///< element: laplacian (block_jacobi past direct_fallback_max_unknowns); hybrid: rest_system
  block_jacobi,  ///< the 3×3 node blocks of G: no factorisation (any size, slow on stiff bodies)
  laplacian,     ///< the split solver's A ⊗ I₃, factored once and shared: invariant to rotations
  rest_system,   ///< G0 factored once, rotated per node: exact for rigidly moving bodies
};
std::string_view to_string(Preconditioner p);
Result<Preconditioner> parse_preconditioner(std::string_view name);

struct SolverSettings {
  SolverKind kind = SolverKind::global;
  PcgSettings pcg;                ///< element and hybrid: tolerance and iteration cap
  Preconditioner preconditioner = Preconditioner::automatic;
  /// element, hybrid: a solve that misses the tolerance within the cap is redone with a sparse
  /// direct factorisation of the same (constrained) system, for bodies up to this many unknowns (3N).
  bool direct_fallback = true;
  Index direct_fallback_max_unknowns = 600'000;
  /// element, hybrid: a step's first solve starts from the caller's warm start plus the correction
  /// the last steps predict (solve/warm_start.hpp); the tolerance is measured from the caller's
  /// warm start either way, so this changes the iterations, not the accuracy.
  bool predict_warm_start = true;
  /// split: the most passes a step makes (the first local–global, the others Newton-like
  /// corrections, solvers.cpp), and the residual at which it stops, relative to the impulse the
  /// step distributes (0: one local–global pass per solve, the peer's scheme).
  /// A fixed point is the exact implicit step and the exact static equilibrium (split_system.hpp);
  /// slender stiff bodies, whose bending the constant matrix resists too much, need more passes.
  int split_iterations = 20;
  Real split_tolerance = 1e-2;
  RotationExtraction rotation;    ///< Müller et al. 2016 iteration controls (element rotations)
  /// GRS body rotation Rg: updated only when it is off by more than this, radians. The deadband
  /// cuts a feedback loop in which a stiff body's round-off-level deformation moves its (lagged,
  /// explicitly treated) body rotation, which deforms it further: seen as a slow exponential
  /// blow-up of a resting GRS body at E = 1e9 Pa. 1e-6 rad is far below anything visible.
  Real body_rotation_tolerance = 1e-6;
};

Status validate(const SolverSettings& settings);

/// What one solve did, for the StepProfile and for callers that check convergence.
struct SolveReport {
  int iterations = 0;             ///< PCG iterations (split: local–global passes; GRS: 0)
  Real relative_residual = 0;     ///< PCG: final over initial mass-weighted residual of the increment
  bool converged = true;          ///< the tolerance was met (by PCG or by the direct fallback)
  bool direct = false;            ///< the direct fallback solved it (PCG missed its tolerance)
  int factorizations = 0;         ///< factorisations done for it (prepare and fallback)
  double factor_ms = 0;           ///< time spent factorising
  int solves = 0;                 ///< linear solves it sums (the contact solver's report of a body's step: its first solve and re-solves)
  /// SolveScope::constrained_nodes was asked for and given: v is right at the constrained nodes
  /// only (solvers on a factor, global and split, read it off the factor's inverse blocks between
  /// those nodes instead of solving; element and hybrid solve everything and leave this false).
  bool constrained_nodes_only = false;
};

class DeformableSolver {
 public:
  virtual ~DeformableSolver() = default;
  virtual SolverKind kind() const = 0;
  const RestModel& rest() const { return *rest_; }

  /// Loops over elements, nodes and vector entries run on ex (null: serial). Results do not depend
  /// on its thread count.
  virtual void set_executor(Executor* ex) { ex_ = ex; }
  /// Told about factorisations that take longer than a second (what: who is factoring).
  void set_factor_progress(FactorProgressFn fn, std::string what) {
    progress_ = std::move(fn);
    progress_what_ = std::move(what);
  }

  /// Sets the time step and fixed nodes (one flag per node). Factors (or fetches the factor the
  /// rest model's other bodies share) only when h, the fixed set or the material changed; the
  /// next solve's report counts it. Fails if the system cannot be factored.
  virtual Status prepare(Real h, const std::vector<char>& fixed_nodes) = 0;
  /// Phase 3: element rotations (ERS, hybrid) or the body rotation (GRS) at positions x; split:
  /// starts the step at (x, v).
  virtual void update_rotations(const VecX& x, const VecX& v) = 0;
  void update_rotations(const VecX& x) { update_rotations(x, VecX::Zero(x.size())); }
  /// Phase 4: internal elastic forces f (3N) at x (split: of its first local step, which also
  /// fits the control strain: the world then adds no control forces, see handles_control()).
  virtual void internal_forces(const VecX& x, VecX& f) = 0;
  /// Phase 5: solves G v = rhs under the velocity constraints (pinned nodes, which must match those
  /// given to prepare(), and contact normals) and the prescribed velocities; v holds a warm start
  /// on entry, v(n+1) on exit. impulses (optional): the normal impulse λ (N·s, > 0 pushes) of each
  /// contact constraint. scope: SolveScope::constrained_nodes lets the solver find v at the
  /// constrained nodes only (then the report's constrained_nodes_only is true and v's other
  /// entries are as they came in).
  SolveReport solve(const VecX& rhs, VecX& v, const VelocityConstraints& constraints, std::vector<Real>* impulses = nullptr,
                    SolveScope scope = SolveScope::all_nodes);
  /// Solve with only the pinned nodes of prepare().
  SolveReport solve(const VecX& rhs, VecX& v) { return solve(rhs, v, pins_); }

  /// Node velocities every solve prescribes from now on (user drags, control/drag.hpp: an
  /// implicit spring as a velocity constraint, stable for any stiffness and step), in the
  /// directions a node's contact rows leave free; empty: none.
  void set_prescribed_velocities(std::vector<PrescribedVelocity> prescribed) { prescribed_ = std::move(prescribed); }
  const std::vector<PrescribedVelocity>& prescribed_velocities() const { return prescribed_; }

  /// The control strain (deformation_control.hpp) the next internal_forces() fits, for solvers that
  /// handle control inside their solve (null or empty: none).
  virtual void set_control_strain(const std::vector<Vec6>* xi) { (void)xi; }
  /// Whether control enters through set_control_strain() instead of control forces (split).
  virtual bool handles_control() const { return false; }

  /// The contact-space compliance of the last solve at contact points (ContactPoint, three rows
  /// each): W (3P × 3P, symmetric, stored as PackedCompliance says) with W_kl the change of row
  /// k's velocity per unit impulse along row l, the constraints c (those of the last solve) held.
  /// It lets a contact solver find the impulses of many contacts without a solve per trial. false
  /// where the solver cannot give it cheaply and exactly (the default; then the contact solver
  /// iterates with solves).
  virtual bool contact_compliance(const VelocityConstraints& c, std::span<const ContactPoint> points, float* W) {
    (void)c, (void)points, (void)W;
    return false;
  }

  /// Rotation used for element e in the last update (Rg for every element under GRS).
  virtual Mat3 element_rotation(Index e) const = 0;
  /// Elastic energy at x with the rotations of x, J.
  virtual Real elastic_energy(const VecX& x) const = 0;
  /// Applies the current system matrix G (for tests and diagnostics): out = G in.
  virtual void apply_system(const VecX& in, VecX& out) const = 0;

  /// Sets every element's (and the body's) rotation warm start to R, e.g. after placing a body.
  virtual void reset_rotations(const Mat3& R) = 0;

 protected:
  explicit DeformableSolver(std::shared_ptr<const RestModel> rest) : rest_(std::move(rest)) {}
  /// solve() with the prescribed velocities among the constraints.
  virtual SolveReport solve_constrained(const VecX& rhs, VecX& v, const VelocityConstraints& constraints,
                                        std::vector<Real>* impulses, SolveScope scope) = 0;
  std::vector<PrescribedVelocity> prescribed_;
  std::shared_ptr<const RestModel> rest_;
  VelocityConstraints pins_;  ///< the fixed nodes given to prepare(), as constraints (kept: no copy per solve)
  Executor* ex_ = nullptr;
  FactorProgressFn progress_;
  std::string progress_what_;
};

std::unique_ptr<DeformableSolver> make_solver(std::shared_ptr<const RestModel> rest, const SolverSettings& settings);

}  // namespace toonfem
