#include "solve/global_rotation_system.hpp"

#include <Eigen/Dense>

#include "math/storage.hpp"
#include "toonfem/math/mass_properties.hpp"

namespace toonfem::detail {

void remove_net_force(const VecX& mass, VecX& f) {
  Vec3 F = Vec3::Zero();
  for (Index i = 0; i < mass.size(); ++i) F += node(f, i);
  const Real M = mass.sum();
  for (Index i = 0; i < mass.size(); ++i) node(f, i) -= mass[i] / M * F;
}

MassFrame mass_frame(const VecX& mass, const VecX& x) {
  MassFrame f;
  f.center = mass_center(mass, x);
  f.inertia = inertia_about(mass, x, f.center);
  return f;
}

void restore_angular_momentum(const VecX& mass, const VecX& x, const MassFrame& frame, const Vec3& target, VecX& v) {
  const Index n = static_cast<Index>(mass.size());
  Vec3 L = Vec3::Zero();
  for (Index i = 0; i < n; ++i) L += mass[i] * Vec3(node(x, i)).cross(Vec3(node(v, i)));
  // A rigid spin about the centre of mass carries no linear momentum and deforms nothing.
  // A body with all nodes on a line has a singular inertia tensor; the pseudo-inverse handles it.
  const Vec3 dw = spin_of(frame.inertia, target - L);
  for (Index i = 0; i < n; ++i) node(v, i) += dw.cross(Vec3(node(x, i) - frame.center));
}

void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x, const MassFrame& frame,
                                              const VecX& f_in, const VecX& rhs, VecX& v) {
  keep_angular_momentum_of_external_forces(mass, mass_damping, h, x, frame, torque_about_origin(x, f_in), rhs, v);
}

void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x,
                                              const VecX& f_in, const VecX& rhs, VecX& v) {
  keep_angular_momentum_of_external_forces(mass, mass_damping, h, x, mass_frame(mass, x), f_in, rhs, v);
}

Vec3 torque_about_origin(const VecX& x, const VecX& f) {
  Vec3 t = Vec3::Zero();
  for (Index i = 0; i < x.size() / 3; ++i) t += Vec3(node(x, i)).cross(Vec3(node(f, i)));
  return t;
}

void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x, const MassFrame& frame,
                                              const Vec3& internal_torque, const VecX& rhs, VecX& v) {
  // G v = rhs would carry the angular momentum of rhs − h f_in, Σ xᵢ × (M v(n) + h f_ext + …)ᵢ,
  // scaled by mass damping, if the internal forces and the linearised step added none.
  const Vec3 target = torque_about_origin(x, rhs) - h * internal_torque;
  restore_angular_momentum(mass, x, frame, target / (1 + h * mass_damping), v);
}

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

GlobalRotationSystem::GlobalRotationSystem(const RestModel& rest) : rest_(rest), K0_(rest.shared->rest_stiffness_blocks(rest)) {}

Result<bool> GlobalRotationSystem::prepare(Real h, const std::vector<char>& fixed_nodes, const FactorOptions& options) {
  const Material& mat = rest_.material;
  auto changed = hold_factor(rest_, FactorKey::System::rest_stiffness, 1 + h * mat.mass_damping, h * mat.stiffness_damping + h * h,
                             fixed_nodes, options, factor_, key_);
  if (!changed || !*changed) return changed;
  fixed_ = fixed_nodes;
  free_ = key_.pinned.empty();
  mass_scale_ = key_.mass_scale;
  stiffness_scale_ = key_.stiffness_scale;
  contacts_.reset();
  node_contacts_.reset();
  return true;
}

Quat GlobalRotationSystem::shape_matching_rotation(const VecX& x, Quat q, const RotationExtraction& settings) const {
  const Index n = rest_.num_nodes();
  const Vec3 c = mass_center(rest_.mass, x);
  Mat3 Apq = Mat3::Zero();
  for (Index i = 0; i < n; ++i)
    Apq += rest_.mass[i] * (node(x, i) - c) * (node(rest_.X, i) - rest_.rest_com).transpose();
  extract_rotation(Apq, q, settings);
  return q;
}

void GlobalRotationSystem::update_rotation(const VecX& x, const RotationExtraction& settings) {
  q_ = shape_matching_rotation(x, q_, settings);
  R_ = q_.toRotationMatrix();
}

void GlobalRotationSystem::rotate(const Mat3& R, const VecX& in, VecX& out) {
  out.resize(in.size());
  for (Eigen::Index i = 0; i < in.size() / 3; ++i) out.segment<3>(3 * i) = R * in.segment<3>(3 * i);
}

GlobalRotationSystem::CallScratch& GlobalRotationSystem::call_scratch() const { return thread_scratch<CallScratch>(rest_.num_nodes()); }

void GlobalRotationSystem::internal_forces(const VecX& x, VecX& f) const {
  CallScratch& s = call_scratch();
  // u = Rgᵀ (x − c) − (X − c0): K0 annihilates translations, but only up to round-off, and a body
  // far from the origin or moving fast would feel that round-off as force.
  const Vec3 c = mass_center(rest_.mass, x);
  s.a.resize(x.size());
  for (Index i = 0; i < rest_.num_nodes(); ++i)
    node(s.a, i) = R_.transpose() * (node(x, i) - c) - (node(rest_.X, i) - rest_.rest_com);
  K0_.multiply(s.a, s.b);
  rotate(R_, s.b, f);
  f = -f;
  if (free_) remove_net_force(rest_.mass, f);
}

void GlobalRotationSystem::solve(const VecX& in, VecX& out) const {
  CallScratch& s = call_scratch();
  rotate(R_.transpose(), in, s.a);
  for (std::size_t i = 0; i < fixed_.size(); ++i)
    if (fixed_[i]) node(s.a, static_cast<Index>(i)).setZero();
  factor_->solve(s.a, s.b, s.work);
  rotate(R_, s.b, out);
}

void GlobalRotationSystem::solve_node_rotated(const std::vector<Mat3>& Q, const VecX& in, VecX& out) const {
  CallScratch& s = call_scratch();
  const Index n = rest_.num_nodes();
  s.a.resize(in.size());
  for (Index i = 0; i < n; ++i)
    node(s.a, i) = (!fixed_.empty() && fixed_[i]) ? Vec3::Zero() : Vec3(Q[i].transpose() * node(in, i));
  factor_->solve_single(s.a, s.b, s.work);  // a preconditioner: the rounded factor will do
  out.resize(in.size());
  for (Index i = 0; i < n; ++i) node(out, i) = Q[i] * node(s.b, i);
}

bool GlobalRotationSystem::solve_constrained(const VecX& rhs, const VelocityConstraints& c, VecX& v, std::vector<Real>* impulses,
                                             SolveScope scope) {
  const bool rows_only = scope == SolveScope::constrained_nodes && !c.normals.empty() && v.size() == rhs.size();
  contacts_.solve(*factor_, R_, rhs, c, v, impulses, call_scratch().work, rows_only);
  return rows_only;
}

void GlobalRotationSystem::apply(const VecX& in, VecX& out) const {
  CallScratch& s = call_scratch();
  rotate(R_.transpose(), in, s.a);
  K0_.multiply(s.a, s.b);
  s.b *= stiffness_scale_;
  for (Index i = 0; i < rest_.num_nodes(); ++i) node(s.b, i) += mass_scale_ * rest_.mass[i] * node(s.a, i);
  rotate(R_, s.b, out);
}

Real GlobalRotationSystem::energy(const VecX& x, const RotationExtraction& settings) const {
  CallScratch& s = call_scratch();
  const Mat3 R = shape_matching_rotation(x, q_, settings).toRotationMatrix();
  const Vec3 c = mass_center(rest_.mass, x);
  VecX& u = s.a;  // the same scratch as apply(): energies are read between solves
  u.resize(x.size());
  for (Index i = 0; i < rest_.num_nodes(); ++i) node(u, i) = R.transpose() * (node(x, i) - c) - (node(rest_.X, i) - rest_.rest_com);
  K0_.multiply(u, s.b);
  return 0.5 * u.dot(s.b);
}

}  // namespace toonfem::detail
