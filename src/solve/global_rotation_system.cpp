#include "solve/global_rotation_system.hpp"

#include <Eigen/Dense>

#include "solve/corotational_system.hpp"
#include "toonfem/math/mass_properties.hpp"

namespace toonfem::detail {

void remove_net_force(const VecX& mass, VecX& f) {
  Vec3 F = Vec3::Zero();
  for (Index i = 0; i < mass.size(); ++i) F += node(f, i);
  const Real M = mass.sum();
  for (Index i = 0; i < mass.size(); ++i) node(f, i) -= mass[i] / M * F;
}

void restore_angular_momentum(const VecX& mass, const VecX& x, const Vec3& target, VecX& v) {
  const Index n = static_cast<Index>(mass.size());
  Vec3 L = Vec3::Zero();
  for (Index i = 0; i < n; ++i) L += mass[i] * Vec3(node(x, i)).cross(Vec3(node(v, i)));
  const Vec3 c = mass_center(mass, x);
  // A rigid spin about the centre of mass carries no linear momentum and deforms nothing.
  // A body with all nodes on a line has a singular inertia tensor; the pseudo-inverse handles it.
  const Vec3 dw = inertia_about(mass, x, c).completeOrthogonalDecomposition().solve(target - L);
  for (Index i = 0; i < n; ++i) node(v, i) += dw.cross(Vec3(node(x, i) - c));
}

void keep_angular_momentum_of_external_forces(const VecX& mass, Real mass_damping, Real h, const VecX& x,
                                              const VecX& f_in, const VecX& rhs, VecX& v) {
  // G v = rhs would carry the angular momentum of rhs − h f_in, Σ xᵢ × (M v(n) + h f_ext + …)ᵢ,
  // scaled by mass damping, if the internal forces and the linearised step added none.
  Vec3 target = Vec3::Zero();
  for (Index i = 0; i < static_cast<Index>(mass.size()); ++i)
    target += Vec3(node(x, i)).cross(Vec3(node(rhs, i) - h * node(f_in, i)));
  restore_angular_momentum(mass, x, target / (1 + h * mass_damping), v);
}

GlobalRotationSystem::GlobalRotationSystem(const RestModel& rest) : rest_(rest) {
  ElementPattern pattern(rest);
  for (Index e = 0; e < rest.num_tets(); ++e) pattern.scatter(e, rest.Ke[e], 1.0);
  K0_ = pattern.matrix;
}

bool GlobalRotationSystem::prepare(Real h, const std::vector<char>& fixed_nodes) {
  if (factored_ && h == h_ && fixed_nodes == fixed_nodes_) return false;
  h_ = h;
  fixed_nodes_ = fixed_nodes;
  const Material& mat = rest_.material;
  G0_ = (h * mat.stiffness_damping + h * h) * K0_;
  for (Index i = 0; i < rest_.num_nodes(); ++i)
    for (int r = 0; r < 3; ++r) G0_.coeffRef(3 * i + r, 3 * i + r) += (1 + h * mat.mass_damping) * rest_.mass[i];
  if (!fixed_nodes_.empty()) {
    // Fixed DOFs: identity rows and columns (their right-hand side is zeroed in solve()).
    const auto fixed_dof = [&](Eigen::Index dof) { return fixed_nodes_[dof / 3] != 0; };
    for (int col = 0; col < G0_.outerSize(); ++col)
      for (SparseMatrix::InnerIterator it(G0_, col); it; ++it)
        if (fixed_dof(it.row()) || fixed_dof(it.col())) it.valueRef() = (it.row() == it.col()) ? 1.0 : 0.0;
  }
  llt_.compute(G0_);
  factored_ = llt_.info() == Eigen::Success;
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

void GlobalRotationSystem::internal_forces(const VecX& x, VecX& f) const {
  VecX u;
  rotate(R_.transpose(), x, u);
  u -= rest_.X;  // K0 annihilates translations, so no centring is needed
  const VecX k = K0_ * u;
  rotate(R_, k, f);
  f = -f;
  const bool free_body = std::find(fixed_nodes_.begin(), fixed_nodes_.end(), 1) == fixed_nodes_.end();
  if (free_body) remove_net_force(rest_.mass, f);
}

void GlobalRotationSystem::solve_conserving_momentum(const VecX& x, const VecX& f_in, const VecX& rhs, VecX& v) const {
  solve(rhs, v);
  if (std::find(fixed_nodes_.begin(), fixed_nodes_.end(), 1) != fixed_nodes_.end()) return;
  // Removes the spurious torque of a single rotation.
  keep_angular_momentum_of_external_forces(rest_.mass, rest_.material.mass_damping, h_, x, f_in, rhs, v);
}

void GlobalRotationSystem::solve(const VecX& in, VecX& out) const {
  VecX b;
  rotate(R_.transpose(), in, b);
  for (std::size_t i = 0; i < fixed_nodes_.size(); ++i)
    if (fixed_nodes_[i]) node(b, static_cast<Index>(i)).setZero();
  const VecX y = llt_.solve(b);
  rotate(R_, y, out);
}

void GlobalRotationSystem::apply(const VecX& in, VecX& out) const {
  VecX b;
  rotate(R_.transpose(), in, b);
  const VecX y = G0_ * b;
  rotate(R_, y, out);
}

Real GlobalRotationSystem::energy(const VecX& x, const RotationExtraction& settings) const {
  const Mat3 R = shape_matching_rotation(x, q_, settings).toRotationMatrix();
  VecX u;
  rotate(R.transpose(), x, u);
  u -= rest_.X;
  return 0.5 * u.dot(K0_ * u);
}

}  // namespace toonfem::detail
