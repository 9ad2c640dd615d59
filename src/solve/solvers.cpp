// The four solvers, composed from the per-element rotation system, the per-body rotation system
// and the split system; the PCG solvers (element, hybrid) differ only in their preconditioner.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "math/storage.hpp"
#include "solve/element_rotation_system.hpp"
#include "solve/global_rotation_system.hpp"
#include "solve/split_system.hpp"
#include "solve/warm_start.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/parallel/executor.hpp"
#include "toonfem/solve/solver.hpp"

namespace toonfem {

std::string_view to_string(SolverKind kind) {
  switch (kind) {
    case SolverKind::element: return "element";
    case SolverKind::global: return "global";
    case SolverKind::hybrid: return "hybrid";
    case SolverKind::split: return "split";
  }
  return "?";
}

Result<SolverKind> parse_solver_kind(std::string_view name) {
  if (name == "element" || name == "ers") return SolverKind::element;
  if (name == "global" || name == "grs") return SolverKind::global;
  if (name == "hybrid") return SolverKind::hybrid;
  if (name == "split") return SolverKind::split;
  return Error{"unknown solver '" + std::string(name) + "' (expected element, global, hybrid or split)"};
}

std::string_view to_string(Preconditioner p) {
  switch (p) {
    case Preconditioner::automatic: return "automatic";
    case Preconditioner::block_jacobi: return "block_jacobi";
    case Preconditioner::laplacian: return "laplacian";
    case Preconditioner::rest_system: return "rest_system";
  }
  return "?";
}

Result<Preconditioner> parse_preconditioner(std::string_view name) {
  for (Preconditioner p : {Preconditioner::automatic, Preconditioner::block_jacobi, Preconditioner::laplacian,
                           Preconditioner::rest_system})
    if (name == to_string(p)) return p;
  return Error{"unknown preconditioner '" + std::string(name) + "' (expected automatic, block_jacobi, laplacian or rest_system)"};
}

Status validate(const SolverSettings& s) {
  if (!(s.pcg.tolerance > 0 && s.pcg.tolerance < 1)) return Error{"must be in (0, 1)", "", 0, "tolerance"};
  if (!(s.pcg.absolute_tolerance >= 0) || !std::isfinite(s.pcg.absolute_tolerance))
    return Error{"must be a non-negative speed in m/s", "", 0, "absolute_tolerance"};
  if (s.pcg.max_iterations < 1 || s.pcg.max_iterations > 100000) return Error{"must be between 1 and 100000", "", 0, "max_iterations"};
  if (s.split_iterations < 1 || s.split_iterations > 1000) return Error{"must be between 1 and 1000", "", 0, "split_iterations"};
  if (!(s.split_tolerance >= 0 && s.split_tolerance < 1)) return Error{"must be in [0, 1)", "", 0, "split_tolerance"};
  if (s.direct_fallback_max_unknowns < 0) return Error{"must be ≥ 0", "", 0, "direct_fallback_max_unknowns"};
  return Ok{};
}

namespace {

/// A body's mass frame (centre, inertia) at the step's positions, computed on the first solve of
/// the step that needs it (the free solves' momentum correction) and then reused.
class LazyMassFrame {
 public:
  void reset() { ready_ = false; }
  const detail::MassFrame& of(const VecX& mass, const VecX& x) {
    if (!ready_) frame_ = detail::mass_frame(mass, x);
    ready_ = true;
    return frame_;
  }

 private:
  detail::MassFrame frame_;
  bool ready_ = false;
};

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

RotationExtraction body_rotation(const SolverSettings& s) {
  return {s.rotation.max_iterations, std::max(s.rotation.tolerance, s.body_rotation_tolerance)};
}

/// Factorisations done since the last solve, for its report.
struct PendingFactors {
  int count = 0;
  double ms = 0;
  void add(bool built, double t) {
    if (built) {
      ++count;
      ms += t;
    }
  }
  void move_into(SolveReport& r) {
    r.factorizations += count;
    r.factor_ms += ms;
    count = 0;
    ms = 0;
  }
};

/// The constrained system of the direct fallback: with S the projection onto the free directions
/// (0 at pinned nodes, I − n nᵀ at contact nodes, I elsewhere) and z the prescribed part,
/// (S G S + I − S) y = S (b − G z), v = S y + z: symmetric positive definite, and its solution
/// solves G v = b on the free subspace, exactly as PCG's filtered iteration does.
bool direct_constrained_solve(const SparseMatrix& G_lower, const VecX& b, const VelocityConstraints& c, VecX& v,
                              const detail::FactorOptions& options, double& factor_ms) {
  const Index n = static_cast<Index>(b.size() / 3);
  std::vector<Mat3> S(n, Mat3::Identity());
  for (std::size_t i = 0; i < c.fixed_nodes.size(); ++i)
    if (c.fixed_nodes[i]) S[i].setZero();
  for (const NormalConstraint& k : c.normals)  // orthonormal rows at a node: I − Σ n nᵀ
    if (c.fixed_nodes.empty() || !c.fixed_nodes[k.node]) S[k.node] -= k.normal * k.normal.transpose();
  VecX z = VecX::Zero(b.size());
  c.impose(z);
  std::vector<Eigen::Triplet<Real, int>> t;
  t.reserve(9 * n);
  for (Index i = 0; i < n; ++i)
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col)
        if (S[i](r, col) != 0) t.emplace_back(3 * i + r, 3 * i + col, S[i](r, col));
  SparseMatrix P(b.size(), b.size());
  P.setFromTriplets(t.begin(), t.end());
  const SparseMatrix G = G_lower.selfadjointView<Eigen::Lower>();
  SparseMatrix A = P * G * P;
  t.clear();
  for (Index i = 0; i < n; ++i) {
    const Mat3 C = Mat3::Identity() - S[i];
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col)
        if (C(r, col) != 0) t.emplace_back(3 * i + r, 3 * i + col, C(r, col));
  }
  SparseMatrix I_S(b.size(), b.size());
  I_S.setFromTriplets(t.begin(), t.end());
  A += I_S;
  const SparseMatrix A_lower = A.triangularView<Eigen::Lower>();
  const auto start = Clock::now();
  auto f = detail::NodeCholesky::factor(A_lower, detail::NodeCholesky::Structure::block, options);
  factor_ms += ms_since(start);
  if (!f) return false;
  const VecX rhs = P * (b - G * z);
  VecX y;
  detail::NodeCholesky::Workspace w;
  (*f)->solve(rhs, y, w);
  v = P * y + z;
  return v.allFinite();
}

/// ERS forces and system, solved by PCG (element, hybrid): they differ in the preconditioner.
class PcgSolver final : public DeformableSolver {
 public:
  PcgSolver(SolverKind kind, std::shared_ptr<const RestModel> rest, const SolverSettings& s)
      : DeformableSolver(std::move(rest)), kind_(kind), settings_(s), ers_(*rest_) {
    preconditioner_ = s.preconditioner;
    if (preconditioner_ == Preconditioner::automatic) {
      const bool too_big = 3 * rest_->num_nodes() > s.direct_fallback_max_unknowns;
      preconditioner_ = kind == SolverKind::hybrid ? Preconditioner::rest_system
                        : too_big                  ? Preconditioner::block_jacobi
                                                   : Preconditioner::laplacian;
    }
    inverse_mass_ = rest_->mass.cwiseInverse();
  }
  SolverKind kind() const override { return kind_; }
  void set_executor(Executor* ex) override {
    ex_ = ex;
    ers_.set_executor(ex);
  }

  Status prepare(Real h, const std::vector<char>& fixed) override {
    const Material& m = rest_->material;
    if (h != h_ || fixed != pins_.fixed_nodes) predictor_.reset();  // (prepare runs every step)
    h_ = h;
    mass_scale_ = 1 + h * m.mass_damping;            // M + h α M
    stiffness_scale_ = h * m.stiffness_damping + h * h;  // h β K + h² K
    pins_.fixed_nodes = fixed;
    const detail::FactorOptions o{progress_what_, &progress_};
    const auto start = Clock::now();
    if (preconditioner_ == Preconditioner::rest_system) {
      if (!grs_) grs_ = std::make_unique<detail::GlobalRotationSystem>(*rest_);
      auto built = grs_->prepare(h, fixed, o);
      if (!built) return built.take_error();
      pending_.add(*built, ms_since(start));
    } else if (preconditioner_ == Preconditioner::laplacian) {
      if (!split_) split_ = std::make_unique<detail::SplitSystem>(*rest_);
      auto built = split_->prepare(h, fixed, o);
      if (!built) return built.take_error();
      pending_.add(*built, ms_since(start));
    }
    return Ok{};
  }
  void update_rotations(const VecX& x, const VecX&) override {
    ers_.update_rotations(x, settings_.rotation);
    stale_ = true;
  }
  void internal_forces(const VecX& x, VecX& f) override {
    ers_.internal_forces(x, f);
    x_ = x;
    frame_.reset();
    f_in_ = f;
  }

  SolveReport solve_constrained(const VecX& rhs, VecX& v, const VelocityConstraints& c, std::vector<Real>* impulses,
                                SolveScope /*scope: every node, always*/) override {
    const bool first_of_step = stale_;
    if (stale_) {  // once per step's rotations, not once per (re-)solve
      if (preconditioner_ == Preconditioner::block_jacobi) ers_.inverse_diagonal_blocks(mass_scale_, stiffness_scale_, block_inverse_);
      if (preconditioner_ == Preconditioner::rest_system) {
        ers_.node_rotations(node_q_);
        node_R_.resize(node_q_.size());
        for (std::size_t i = 0; i < node_q_.size(); ++i) node_R_[i] = node_q_[i].toRotationMatrix();
      }
      stale_ = false;
    }
    const auto A = [&](const VecX& in, VecX& out) { ers_.apply_system(mass_scale_, stiffness_scale_, in, out); };
    const auto P = [&](const VecX& in, VecX& out) { precondition(in, out); };
    v_start_ = v;
    const VecX& v_start = v_start_;
    // The step's first solve starts from the caller's warm start plus the predicted correction,
    // and is judged from the caller's (solve/warm_start.hpp); re-solves start from the last solution.
    const bool predicted = first_of_step && settings_.predict_warm_start;
    if (predicted) predictor_.predict(v_start, rest_->mass, v);
    const PcgReport p = pcg_solve(A, P, rhs, v, c, inverse_mass_, settings_.pcg, ex_, predicted ? &v_start : nullptr);
    SolveReport r{p.iterations, p.relative_residual, p.converged, false, 0, 0};
    if (!p.converged && settings_.direct_fallback && 3 * rest_->num_nodes() <= settings_.direct_fallback_max_unknowns) {
      VecX direct = v_start;
      const detail::FactorOptions o{progress_what_, &progress_, " (direct solve)"};
      if (direct_constrained_solve(ers_.assemble(mass_scale_, stiffness_scale_), rhs, c, direct, o, r.factor_ms)) {
        v = direct;
        r.direct = true;
        r.converged = true;
        ++r.factorizations;
      }
    }
    if (c.empty()) {
      // A free body: only external forces change its momentum. Per-element forces are torque-free,
      // but an inexact solve is not (PCG leaves errors in the slow modes, rigid spin among them,
      // and a stiff body's stop test is dominated by its fast ones), and the linearised step is
      // so only to first order: restore both exactly (projections onto rigid motion: no deformation).
      detail::restore_linear_momentum(*rest_, h_, rhs, v);
      detail::keep_angular_momentum_of_external_forces(rest_->mass, rest_->material.mass_damping, h_, x_, frame_.of(rest_->mass, x_), f_in_, rhs, v);
    }
    if (impulses) {
      detail::assign_with_room(*impulses, c.normals.size(), Real(0));
      if (!c.normals.empty()) {
        A(v, Gv_);
        for (std::size_t k = 0; k < c.normals.size(); ++k) {  // G v = rhs + λ n on a constrained node
          const NormalConstraint& n = c.normals[k];
          (*impulses)[k] = n.normal.dot(Vec3(node(Gv_, n.node) - node(rhs, n.node)));
        }
      }
    }
    if (settings_.predict_warm_start) predictor_.record(v);
    pending_.move_into(r);
    return r;
  }
  Mat3 element_rotation(Index e) const override { return ers_.rotation(e); }
  Real elastic_energy(const VecX& x) const override { return ers_.energy(x, settings_.rotation); }
  void apply_system(const VecX& in, VecX& out) const override { ers_.apply_system(mass_scale_, stiffness_scale_, in, out); }
  void reset_rotations(const Mat3& R) override {
    ers_.reset_rotations(R);
    predictor_.reset();
    if (grs_) grs_->reset_rotation(R);
    node_q_.assign(rest_->num_nodes(), Quat(R));
  }

 private:
  void precondition(const VecX& in, VecX& out) {
    switch (preconditioner_) {
      case Preconditioner::rest_system: grs_->solve_node_rotated(node_R_, in, out); return;  // Q G0⁻¹ Qᵀ
      case Preconditioner::laplacian: split_->global_step(in, pins_, out, nullptr); return;
      default: {
        out.resize(in.size());  // block Jacobi: one 3×3 block per node
        for (std::size_t i = 0; i < block_inverse_.size(); ++i)
          out.segment<3>(3 * i) = block_inverse_[i] * in.segment<3>(3 * i);
      }
    }
  }

  SolverKind kind_;
  SolverSettings settings_;
  Preconditioner preconditioner_;
  detail::ElementRotationSystem ers_;
  std::unique_ptr<detail::GlobalRotationSystem> grs_;  // rest_system preconditioner
  std::unique_ptr<detail::SplitSystem> split_;          // laplacian preconditioner (its factor)
  Real h_ = 0, mass_scale_ = 1, stiffness_scale_ = 0;
  VecX inverse_mass_, Gv_, x_, f_in_, v_start_;
  LazyMassFrame frame_;  // of x_
  std::vector<Mat3> block_inverse_, node_R_;
  std::vector<Quat> node_q_;
  bool stale_ = true;
  PendingFactors pending_;
  detail::CorrectionPredictor predictor_;
};

class GlobalRotationSolver final : public DeformableSolver {
 public:
  GlobalRotationSolver(std::shared_ptr<const RestModel> rest, const SolverSettings& s)
      : DeformableSolver(std::move(rest)), settings_(s), grs_(*rest_) {}
  SolverKind kind() const override { return SolverKind::global; }
  Status prepare(Real h, const std::vector<char>& fixed) override {
    pins_.fixed_nodes = fixed;
    h_ = h;
    const auto start = Clock::now();
    auto built = grs_.prepare(h, fixed, detail::FactorOptions{progress_what_, &progress_});
    if (!built) return built.take_error();
    pending_.add(*built, ms_since(start));
    return Ok{};
  }
  void update_rotations(const VecX& x, const VecX&) override { grs_.update_rotation(x, body_rotation(settings_)); }
  void internal_forces(const VecX& x, VecX& f) override {
    grs_.internal_forces(x, f);
    x_ = x;
    frame_.reset();
    internal_torque_ = detail::torque_about_origin(x, f);
  }
  SolveReport solve_constrained(const VecX& rhs, VecX& v, const VelocityConstraints& c, std::vector<Real>* impulses, SolveScope scope) override {
    SolveReport r;
    if (c.normals.empty()) {
      // A free body goes through the contact solver's cache too: a contact solve that follows in
      // the step with this right-hand side, or one changed at a few nodes, starts from this solve.
      if (grs_.free_body() && !c.any_fixed())
        grs_.solve_constrained(rhs, c, v, nullptr);
      else
        grs_.solve(rhs, v);
      // Removes the spurious torque of a single rotation.
      if (grs_.free_body())
        detail::keep_angular_momentum_of_external_forces(rest_->mass, rest_->material.mass_damping, h_, x_, frame_.of(rest_->mass, x_),
                                                         internal_torque_, rhs, v);
      if (impulses) impulses->clear();
    } else {
      // Contacts: exactly, on the factor (capacitance). Their impulses change the momentum
      // legitimately, so the spin correction of the free solve does not apply.
      r.constrained_nodes_only = grs_.solve_constrained(rhs, c, v, impulses, scope);
    }
    pending_.move_into(r);
    return r;
  }
  bool contact_compliance(const VelocityConstraints& c, std::span<const ContactPoint> points, float* W) override {
    // Prescribed velocities are rows of the solve that c does not list: not the last solve's rows.
    // A free body's solve without contact rows also restores its angular momentum afterwards
    // (keep_angular_momentum_of_external_forces); W leaves that correction out.
    return prescribed_.empty() && grs_.compliance(c, points, W);
  }
  Mat3 element_rotation(Index) const override { return grs_.rotation(); }
  Real elastic_energy(const VecX& x) const override { return grs_.energy(x, settings_.rotation); }
  void apply_system(const VecX& in, VecX& out) const override { grs_.apply(in, out); }
  void reset_rotations(const Mat3& R) override { grs_.reset_rotation(R); }

 private:
  SolverSettings settings_;
  detail::GlobalRotationSystem grs_;
  Real h_ = 0;
  // Of the current step, for the momentum correction: the positions and the internal forces'
  // torque about the origin (not the forces: 1.1 MB in a 1000-ball pile).
  VecX x_;
  Vec3 internal_torque_ = Vec3::Zero();
  LazyMassFrame frame_;  // of x_
  PendingFactors pending_;
};

/// The rigid motion closest to v in the mass-weighted sense (the body's linear and angular
/// momentum: centre-of-mass velocity v_c and spin ω about the centre c), as the velocity u that
/// carries x along it for a step of h exactly: x + h u = c + h v_c + exp(h [ω]×)(x − c) (a linear
/// ω × r would stretch a spinning body radially by √(1 + (ω h)²) in its prediction).
void rigid_part(const RestModel& rest, const VecX& x, const VecX& v, Real h, VecX& u) {
  const RigidMotion m = rigid_motion(rest.mass, x, v);
  const Mat3 Q = m.turn(h);
  u.resize(v.size());
  for (Index i = 0; i < rest.num_nodes(); ++i) {
    const Vec3 r = node(x, i) - m.center;
    node(u, i) = m.velocity + (Q * r - r) / h;
  }
}

class SplitSolver final : public DeformableSolver {
 public:
  SplitSolver(std::shared_ptr<const RestModel> rest, const SolverSettings& s)
      : DeformableSolver(std::move(rest)), settings_(s), split_(*rest_) {}
  SolverKind kind() const override { return SolverKind::split; }
  void set_executor(Executor* ex) override {
    ex_ = ex;
    split_.set_executor(ex);
  }
  Status prepare(Real h, const std::vector<char>& fixed) override {
    pins_.fixed_nodes = fixed;
    pinned_any_ = std::find(fixed.begin(), fixed.end(), 1) != fixed.end();
    h_ = h;
    const auto start = Clock::now();
    auto built = split_.prepare(h, fixed, detail::FactorOptions{progress_what_, &progress_});
    if (!built) return built.take_error();
    pending_.add(*built, ms_since(start));
    return Ok{};
  }
  void update_rotations(const VecX& x, const VecX& v) override {
    split_.begin_step(x, v, control_);
    x_ = x;
    frame_.reset();
    // The first local step is taken at x₀ = xₙ + h u with u the rigid part of vₙ: rigid motion is
    // predicted exactly (A, which resists local rotation, would otherwise damp a spin), while the
    // deformation velocity is left to the global step, as implicit Euler treats it — a node kicked
    // by a contact is then smoothed by the solve instead of being fitted as a deformed element.
    // At rest x₀ = xₙ: a resting body sits exactly at its static equilibrium.
    // A pinned body's rigid part is its swing about the pins (zero on the pinned nodes themselves).
    rigid_part(*rest_, x, v, h_, v_);
    if (pinned_any_)
      for (std::size_t i = 0; i < pins_.fixed_nodes.size(); ++i)
        if (pins_.fixed_nodes[i]) node(v_, static_cast<Index>(i)).setZero();
  }
  void internal_forces(const VecX&, VecX& f) override {
    split_.local_step(v_, f0_, settings_.rotation);  // at x₀ = xₙ + h u, u the rigid part of vₙ
    f = f0_;
    f_last_ = f0_;
    first_solve_ = true;
    recovering_ = split_.fitted_inverted();
  }
  SolveReport solve_constrained(const VecX& rhs, VecX& v, const VelocityConstraints& c, std::vector<Real>* impulses, SolveScope scope) override {
    // The step solves R(v) = rhs + h (f(v) − f₀) − A v = 0 (split_system.hpp), f(v) the local step's
    // forces at x = xₙ + h v and f₀ those of the predictor. The first solve of a step starts with
    // the local–global pass v = A⁻¹ rhs, exact for every mode A captures. A resists bending too
    // much (a slender beam's), so while the residual is above split_tolerance of the impulse the
    // step distributes, passes correct v by Newton-like steps with the rest stiffness rotated node
    // by node, Q G0 Qᵀ δ = R(v) under the contacts (the hybrid solver's preconditioner, built on
    // first need), refitting the elements each time, up to split_iterations passes in all. The
    // contact phase's re-solves (new constraints, contact impulses) do the same from the last fit,
    // so every solve of the step is of the same equations.
    SolveReport r;
    const bool first = first_solve_;
    first_solve_ = false;
    const int max_passes = settings_.split_iterations;
    const Real tolerance = settings_.split_tolerance;
    // Correction passes need the contacts as constraints of the nonlinear solve; the contact
    // phase's active set releases and adds them from the impulses of one linear solve, and fed
    // corrected (residual) impulses it lets stiff balls on the ground shake (E ≥ 1e7 Pa). A body
    // touching an obstacle makes one local–global pass per solve (more in its first solve while
    // they undo inverted elements: recovery_passes); free and pinned bodies, and bodies that only
    // touch other bodies, iterate.
    const bool iterate = max_passes > 1 && tolerance > 0 && c.normals.empty();
    if (!iterate) {  // local–global passes only, re-solves keeping the last fit
      const bool recover = first && recovering_ > 0 && scope == SolveScope::all_nodes && max_passes > 1 && tolerance > 0;
      if (recover) scale_ = impulse_scale(rhs, c, v);
      rhs_k_ = rhs + h_ * (f_last_ - f0_);
      r.constrained_nodes_only = split_.global_step(rhs_k_, c, v, impulses, scope);
      r.iterations = recover ? recovery_passes(rhs, c, v, impulses) : 1;
      finish(rhs, c, v);
      pending_.move_into(r);
      return r;
    }
    if (first) scale_ = impulse_scale(rhs, c, v);
    // The local–global pass from the last fit (f_last = f₀ on the first solve): v = A⁻¹ (rhs + h (f_last − f₀)).
    rhs_k_ = rhs + h_ * (f_last_ - f0_);
    split_.global_step(rhs_k_, c, v, impulses);
    const Real target = residual_target();
    int passes = 1;
    bool converged = false, corrected = false;
    Real best = std::numeric_limits<Real>::infinity(), final_residual = 0;
    for (;;) {
      split_.local_step(v, f_last_, settings_.rotation);
      // R(v) = rhs + h (f(v) − f₀) − A v; after a local–global pass A v is the pass's right-hand
      // side on the free nodes (the only ones the test reads), so no product is needed.
      if (corrected) split_.apply(v, residual_full_);
      else residual_full_ = rhs_k_;
      residual_full_ = rhs + h_ * (f_last_ - f0_) - residual_full_;
      if (impulses && corrected) {
        detail::assign_with_room(*impulses, c.normals.size(), Real(0));
        for (std::size_t k = 0; k < c.normals.size(); ++k)
          (*impulses)[k] = -c.normals[k].normal.dot(Vec3(node(residual_full_, c.normals[k].node)));
      }
      residual_ = residual_full_;
      c.project(residual_);
      const Real res = mass_norm_inv(residual_);
      final_residual = res;
      if (res <= target) {
        converged = true;
        break;
      }
      // A correction that made it worse (a violent step the rest stiffness does not describe):
      // back to the best iterate. One that helped little: stop there (the decisions keep a margin,
      // so round-off — a body moving at 50 m/s instead of resting — does not tip them).
      // (A first pass has no iterate before it: a non-finite residual, from a NaN force, stops there.)
      if (!(res < best)) {
        if (corrected) {
          v = best_v_, f_last_ = best_f_;
          if (impulses) *impulses = best_impulses_;
          final_residual = best;
        }
        break;
      }
      if (res > 0.5 * best) break;
      best = res;
      if (passes >= max_passes) break;
      if (auto st = prepare_correction(); !st) break;
      best_v_ = v, best_f_ = f_last_;
      if (impulses) best_impulses_ = *impulses;
      detail::node_rotations(*rest_, split_.rotation_lanes(), node_q_, node_scratch_, ex_);
      node_R_.resize(node_q_.size());
      for (std::size_t i = 0; i < node_q_.size(); ++i) node_R_[i] = node_q_[i].toRotationMatrix();
      // δ ≈ G⁻¹ R(v), G = (1 + hα) M + (h² + hβ) Σ Re Ke Reᵀ the step's linearisation with this fit's
      // rotations: a few PCG iterations preconditioned by the rest factor rotated node by node.
      const Real ms = 1 + h_ * rest_->material.mass_damping, ks = h_ * h_ + h_ * rest_->material.stiffness_damping;
      const auto G = [&](const VecX& in, VecX& out) {
        detail::apply_corotated_system(*rest_, split_.rotation_lanes(), ms, ks, in, out, node_scratch_, ex_);
      };
      const auto P = [&](const VecX& in, VecX& out) { correction_->solve_node_rotated(node_R_, in, out); };
      g_.setZero(v.size());
      pcg_solve(G, P, residual_full_, g_, pins_, inverse_mass_, correction_pcg_, ex_);
      v += g_;
      corrected = true;
      ++passes;
    }
    finish(rhs, c, v);
    r.iterations = passes;
    r.converged = converged;
    // On the scale split_tolerance is of (the impulse the step distributes, or the absolute floor
    // where that is larger): converged is relative_residual ≤ split_tolerance.
    r.relative_residual = target > 0 ? tolerance * final_residual / target : 0;
    pending_.move_into(r);
    return r;
  }
  void set_control_strain(const std::vector<Vec6>* xi) override { control_ = xi; }
  bool handles_control() const override { return true; }
  Mat3 element_rotation(Index e) const override { return split_.rotation(e); }
  Real elastic_energy(const VecX& x) const override {
    return detail::corotated_energy(*rest_, split_.rotations(), x, settings_.rotation, ex_);
  }
  void apply_system(const VecX& in, VecX& out) const override { split_.apply(in, out); }
  void reset_rotations(const Mat3& R) override { split_.reset_rotations(R); }

 private:
  /// A body in contact whose first fit has inverted elements goes on with local–global passes in
  /// its first solve, under the same contacts, while each pass leaves fewer elements inverted and
  /// the residual R(v) = h (f(v) − f_fit) (A v is the pass's right-hand side on the free nodes) is
  /// above the tolerance and falling; v is the first pass's on entry. A pass that leaves as many or
  /// more inverted is undone: the contact rows are equalities here, and where they hold an inverted
  /// tet's nodes on the ground, passes only crush its neighbours (a ball dropped with h = 1 s went
  /// from 8 inverted tets to 27). One pass per solve, as the other bodies in contact make, is slow
  /// to undo a violent impact: the same drop of the bunny, on a trajectory that a change to
  /// friction's stop test gave it, kept tets inverted for 15 steps. Returns the passes made.
  int recovery_passes(const VecX& rhs, const VelocityConstraints& c, VecX& v, std::vector<Real>* impulses) {
    const Real target = residual_target();
    int passes = 1;
    Real best = std::numeric_limits<Real>::infinity();
    Index fewest = recovering_;
    for (;;) {
      best_f_ = f_last_;  // the fit v was solved with
      split_.local_step(v, f_last_, settings_.rotation);
      const Index inverted = split_.fitted_inverted();
      if (inverted >= fewest) {  // no better than the iterate before: back to it and its fit
        f_last_ = best_f_;
        if (passes > 1) {
          v = best_v_;
          if (impulses) *impulses = best_impulses_;
          --passes;
        }
        return passes;
      }
      fewest = inverted;
      residual_ = h_ * (f_last_ - best_f_);
      c.project(residual_);
      const Real res = mass_norm_inv(residual_);
      if (inverted == 0 || res <= target || !(res < best) || passes >= settings_.split_iterations) return passes;
      best = res;
      best_v_ = v;
      if (impulses) best_impulses_ = *impulses;
      rhs_k_ = rhs + h_ * (f_last_ - f0_);
      split_.global_step(rhs_k_, c, v, impulses);
      ++passes;
    }
  }
  /// The scale split_tolerance is of, as PCG's: ‖rhs − M v_w‖_M⁻¹ with v_w the world's warm start
  /// vₙ + h M⁻¹ f_ext (v on a step's first solve): the impulse the solve distributes (at rest, the
  /// weight's support), invariant to the body's speed.
  Real impulse_scale(const VecX& rhs, const VelocityConstraints& c, const VecX& v) {
    scratch_ = rhs;
    for (Index i = 0; i < rest_->num_nodes(); ++i) node(scratch_, i) -= rest_->mass[i] * node(v, i);
    c.project(scratch_);
    return mass_norm_inv(scratch_);
  }
  /// The residual a step's solves aim for: split_tolerance of the impulse scale, or the absolute
  /// floor where that is larger.
  Real residual_target() const {
    return std::max(settings_.split_tolerance * scale_, settings_.pcg.absolute_tolerance * std::sqrt(rest_->total_mass));
  }
  /// ‖w‖_M⁻¹ = √(Σ wᵢ²/mᵢ).
  Real mass_norm_inv(const VecX& w) const {
    Real s = 0;
    for (Index i = 0; i < rest_->num_nodes(); ++i) s += node(w, i).squaredNorm() / rest_->mass[i];
    return std::sqrt(s);
  }
  /// The correction passes' factor: G0 = (1 + hα) M + (h² + hβ) K0 of the rest model (shared with
  /// GRS and hybrid bodies), built when a step first needs it.
  Status prepare_correction() {
    if (!correction_) correction_ = std::make_unique<detail::GlobalRotationSystem>(*rest_);
    const auto start = Clock::now();
    auto built = correction_->prepare(h_, pins_.fixed_nodes, detail::FactorOptions{progress_what_, &progress_, " (correction passes)"});
    if (!built) return built.take_error();
    pending_.add(*built, ms_since(start));
    return Ok{};
  }
  /// Only external forces change a free body's momentum: A v = rhs conserves the linear part
  /// exactly, the correction passes only to first order; both parts are restored (linear first:
  /// the angular momentum about the origin mixes in position × linear momentum).
  void finish(const VecX& rhs, const VelocityConstraints& c, VecX& v) const {
    if (!c.empty() || !split_.free_body()) return;
    detail::restore_linear_momentum(*rest_, h_, rhs, v);
    detail::keep_angular_momentum_of_external_forces(rest_->mass, rest_->material.mass_damping, h_, x_, frame_.of(rest_->mass, x_), f0_,
                                                     rhs, v);
  }

  SolverSettings settings_;
  detail::SplitSystem split_;
  mutable LazyMassFrame frame_;  // of x_ (finish() is const: a cache of the step's positions)
  std::unique_ptr<detail::GlobalRotationSystem> correction_;
  std::vector<Quat> node_q_;
  std::vector<Mat3> node_R_;
  std::vector<Real> node_scratch_;
  const std::vector<Vec6>* control_ = nullptr;
  Real h_ = 0;
  VecX x_, v_, f0_, f_last_, rhs_k_, residual_, residual_full_, scratch_, g_, best_v_, best_f_;
  VecX inverse_mass_ = rest_->mass.cwiseInverse();
  // A correction need not be exact: the passes iterate. Two iterations take as few passes as four
  // (armadillo: 2.4 passes per step either way; one takes 2.9), at half the cost.
  PcgSettings correction_pcg_{0.25, 2, 0.0};
  Real scale_ = 0;
  VelocityConstraints c_zero_;
  std::vector<Real> best_impulses_;
  bool first_solve_ = true;
  Index recovering_ = 0;  ///< how many inverted elements the step's first local step fitted
  bool pinned_any_ = false;
  PendingFactors pending_;
};

}  // namespace

SolveReport DeformableSolver::solve(const VecX& rhs, VecX& v, const VelocityConstraints& c, std::vector<Real>* impulses,
                                   SolveScope scope) {
  if (prescribed_.empty()) return solve_constrained(rhs, v, c, impulses, scope);
  // Prescribed node velocities (drags) as rows of the constraint set, in the directions the
  // node's own rows (contacts) leave free: rows at a node stay orthonormal.
  VelocityConstraints all = c;
  const std::size_t rows = c.normals.size();
  const Index n = rest_->num_nodes();
  for (const PrescribedVelocity& p : prescribed_) {
    if (p.node < 0 || p.node >= n || (!c.fixed_nodes.empty() && c.fixed_nodes[p.node])) continue;
    std::vector<Vec3> basis;
    for (const NormalConstraint& k : c.normals)
      if (k.node == p.node) basis.push_back(k.normal);
    for (int a = 0; a < 3 && basis.size() < 3; ++a) {
      Vec3 e = Vec3::Unit(a);
      for (const Vec3& b : basis) e -= b.dot(e) * b;
      if (e.norm() < 0.3) continue;  // nearly along a row already there: the next axis is better conditioned
      e.normalize();
      basis.push_back(e);
      all.normals.push_back({p.node, e, e.dot(p.velocity)});
    }
  }
  SolveReport r = solve_constrained(rhs, v, all, impulses, scope);
  if (impulses && impulses->size() > rows) impulses->resize(rows);
  return r;
}

std::unique_ptr<DeformableSolver> make_solver(std::shared_ptr<const RestModel> rest, const SolverSettings& s) {
  switch (s.kind) {
    case SolverKind::element:
    case SolverKind::hybrid: return std::make_unique<PcgSolver>(s.kind, std::move(rest), s);
    case SolverKind::global: return std::make_unique<GlobalRotationSolver>(std::move(rest), s);
    case SolverKind::split: return std::make_unique<SplitSolver>(std::move(rest), s);
  }
  return nullptr;
}

}  // namespace toonfem
