// The three solvers, composed from the per-element and the per-body rotation systems.
#include <algorithm>

#include "solve/corotational_system.hpp"
#include "solve/global_rotation_system.hpp"
#include "toonfem/solve/solver.hpp"

namespace toonfem {

std::string_view to_string(SolverKind kind) {
  switch (kind) {
    case SolverKind::element: return "element";
    case SolverKind::global: return "global";
    case SolverKind::hybrid: return "hybrid";
  }
  return "?";
}

Result<SolverKind> parse_solver_kind(std::string_view name) {
  if (name == "element" || name == "ers") return SolverKind::element;
  if (name == "global" || name == "grs") return SolverKind::global;
  if (name == "hybrid") return SolverKind::hybrid;
  return Error{"unknown solver '" + std::string(name) + "' (expected element, global or hybrid)"};
}

namespace {

/// An inexact PCG solution does not conserve linear momentum, while the exact one does: with
/// 1ᵀK = 0 (K annihilates translations) and Σ f_in = 0, summing G v = b over nodes gives
/// (1 + hα) Σ mᵢ vᵢ = Σ bᵢ. For a free body the uniform velocity shift that restores this is the
/// M-orthogonal projection of the error onto translations, and it changes no deformation.
void restore_linear_momentum(const RestModel& rest, Real h, const VecX& rhs, VecX& v) {
  Vec3 target = Vec3::Zero(), actual = Vec3::Zero();
  for (Index i = 0; i < rest.num_nodes(); ++i) {
    target += node(rhs, i);
    actual += rest.mass[i] * node(v, i);
  }
  target /= (1 + h * rest.material.mass_damping);
  const Vec3 dv = (target - actual) / rest.total_mass;
  for (Index i = 0; i < rest.num_nodes(); ++i) node(v, i) += dv;
}

RotationExtraction body_rotation(const SolverSettings& s) {
  return {s.rotation.max_iterations, std::max(s.rotation.tolerance, s.body_rotation_tolerance)};
}

class ElementRotationSolver : public DeformableSolver {
 public:
  ElementRotationSolver(std::shared_ptr<const RestModel> rest, const SolverSettings& s)
      : DeformableSolver(std::move(rest)), settings_(s), ers_(*rest_) {}
  SolverKind kind() const override { return SolverKind::element; }
  void prepare(Real h, const std::vector<char>& fixed_nodes) override {
    h_ = h;
    pinned_ = fixed_nodes;
  }
  void update_rotations(const VecX& x) override { ers_.update_rotations(x, settings_.rotation); }
  void internal_forces(const VecX& x, VecX& f) override {
    ers_.assemble(x, h_, f);
    blocks_stale_ = true;
  }
  using DeformableSolver::solve;
  SolveReport solve(const VecX& rhs, VecX& v, const VelocityConstraints& c) override {
    if (blocks_stale_) {  // once per assembled system, not once per (re-)solve
      ers_.inverse_diagonal_blocks(block_inverse_);
      blocks_stale_ = false;
    }
    const auto A = [&](const VecX& in, VecX& out) { ers_.apply(in, out); };
    const auto jacobi = [&](const VecX& in, VecX& out) {  // block Jacobi: one 3×3 block per node
      out.resize(in.size());
      for (std::size_t i = 0; i < block_inverse_.size(); ++i) out.segment<3>(3 * i) = block_inverse_[i] * in.segment<3>(3 * i);
    };
    const PcgReport r = pcg_solve(A, jacobi, rhs, v, c, settings_.pcg);
    if (c.empty()) restore_linear_momentum(*rest_, h_, rhs, v);
    return {r.iterations, r.relative_residual, r.converged, 0};
  }
  Mat3 element_rotation(Index e) const override { return ers_.rotation(e); }
  Real elastic_energy(const VecX& x) const override { return ers_.energy(x, settings_.rotation); }
  void apply_system(const VecX& in, VecX& out) const override { ers_.apply(in, out); }
  void reset_rotations(const Mat3& R) override { ers_.reset_rotations(R); }

 protected:
  SolverSettings settings_;
  detail::CorotationalSystem ers_;
  Real h_ = 0;
  std::vector<Mat3> block_inverse_;
  bool blocks_stale_ = true;
};

class GlobalRotationSolver : public DeformableSolver {
 public:
  GlobalRotationSolver(std::shared_ptr<const RestModel> rest, const SolverSettings& s)
      : DeformableSolver(std::move(rest)), settings_(s), grs_(*rest_) {}
  SolverKind kind() const override { return SolverKind::global; }
  void prepare(Real h, const std::vector<char>& fixed_nodes) override {
    pinned_ = fixed_nodes;
    factorizations_ += grs_.prepare(h, fixed_nodes) ? 1 : 0;
  }
  void update_rotations(const VecX& x) override { grs_.update_rotation(x, body_rotation(settings_)); }
  void internal_forces(const VecX& x, VecX& f) override {
    grs_.internal_forces(x, f);
    x_ = x;
    f_in_ = f;
  }
  using DeformableSolver::solve;
  SolveReport solve(const VecX& rhs, VecX& v, const VelocityConstraints& c) override {
    SolveReport r{0, 0, grs_.factored(), factorizations_};
    factorizations_ = 0;
    if (c.normals.empty()) {
      grs_.solve_conserving_momentum(x_, f_in_, rhs, v);
      return r;
    }
    // Contacts: solve G v = rhs under the contact constraints by PCG, preconditioned by the
    // factorisation itself (it differs from G⁻¹ only on the few constrained nodes, so a few
    // iterations suffice). The contact impulses change the momentum legitimately, so the spin
    // correction of the free solve does not apply here.
    const auto A = [&](const VecX& in, VecX& out) { grs_.apply(in, out); };
    const auto preconditioner = [&](const VecX& in, VecX& out) { grs_.solve(in, out); };
    PcgSettings contact_pcg = settings_.pcg;
    contact_pcg.tolerance = std::max(contact_pcg.tolerance, settings_.global_contact_tolerance);
    const PcgReport p = pcg_solve(A, preconditioner, rhs, v, c, contact_pcg);
    r.iterations = p.iterations;
    r.relative_residual = p.relative_residual;
    r.converged = r.converged && p.converged;
    return r;
  }
  Mat3 element_rotation(Index) const override { return grs_.rotation(); }
  Real elastic_energy(const VecX& x) const override { return grs_.energy(x, settings_.rotation); }
  void apply_system(const VecX& in, VecX& out) const override { grs_.apply(in, out); }
  void reset_rotations(const Mat3& R) override { grs_.reset_rotation(R); }

 private:
  SolverSettings settings_;
  detail::GlobalRotationSystem grs_;
  int factorizations_ = 0;
  VecX x_, f_in_;  // of the current step, for the momentum correction
};

class HybridSolver : public ElementRotationSolver {
 public:
  HybridSolver(std::shared_ptr<const RestModel> rest, const SolverSettings& s)
      : ElementRotationSolver(std::move(rest), s), grs_(*rest_) {}
  SolverKind kind() const override { return SolverKind::hybrid; }
  void prepare(Real h, const std::vector<char>& fixed_nodes) override {
    ElementRotationSolver::prepare(h, fixed_nodes);
    factorizations_ += grs_.prepare(h, fixed_nodes) ? 1 : 0;
  }
  void update_rotations(const VecX& x) override {
    ElementRotationSolver::update_rotations(x);
    grs_.update_rotation(x, body_rotation(settings_));
  }
  using DeformableSolver::solve;
  SolveReport solve(const VecX& rhs, VecX& v, const VelocityConstraints& c) override {
    const auto A = [&](const VecX& in, VecX& out) { ers_.apply(in, out); };
    const auto preconditioner = [&](const VecX& in, VecX& out) { grs_.solve(in, out); };  // Rg G0⁻¹ Rgᵀ
    const PcgReport r = pcg_solve(A, preconditioner, rhs, v, c, settings_.pcg);
    if (c.empty()) restore_linear_momentum(*rest_, h_, rhs, v);
    SolveReport report{r.iterations, r.relative_residual, r.converged && grs_.factored(), factorizations_};
    factorizations_ = 0;
    return report;
  }
  void reset_rotations(const Mat3& R) override {
    ElementRotationSolver::reset_rotations(R);
    grs_.reset_rotation(R);
  }

 private:
  detail::GlobalRotationSystem grs_;
  int factorizations_ = 0;
};

}  // namespace

std::unique_ptr<DeformableSolver> make_solver(std::shared_ptr<const RestModel> rest, const SolverSettings& s) {
  switch (s.kind) {
    case SolverKind::element: return std::make_unique<ElementRotationSolver>(std::move(rest), s);
    case SolverKind::global: return std::make_unique<GlobalRotationSolver>(std::move(rest), s);
    case SolverKind::hybrid: return std::make_unique<HybridSolver>(std::move(rest), s);
  }
  return nullptr;
}

}  // namespace toonfem
