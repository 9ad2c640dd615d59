#include "toonfem/math/mass_properties.hpp"

#include <Eigen/QR>

namespace toonfem {

Vec3 mass_center(const VecX& mass, const VecX& x) {
  Vec3 c = Vec3::Zero();
  for (Eigen::Index i = 0; i < mass.size(); ++i) c += mass[i] * x.segment<3>(3 * i);
  return c / mass.sum();
}

Mat3 inertia_about(const VecX& mass, const VecX& x, const Vec3& c) {
  Mat3 I = Mat3::Zero();
  for (Eigen::Index i = 0; i < mass.size(); ++i) {
    const Vec3 r = x.segment<3>(3 * i) - c;
    I += mass[i] * (r.squaredNorm() * Mat3::Identity() - r * r.transpose());
  }
  return I;
}

Vec3 spin_of(const Mat3& inertia, const Vec3& L) {
  const Real scale = inertia.trace() / 3;
  if (inertia.determinant() > 1e-9 * scale * scale * scale) return inertia.inverse() * L;
  return inertia.completeOrthogonalDecomposition().solve(L);
}

namespace {

/// weight(i) turns the i-th 3-vector of `per_node` into a momentum. One pass over the nodes, about
/// the first node o (so that round-off is at the body's scale, not at its distance from the
/// origin): the mass, first and second moments, momentum and angular momentum about o; then the
/// centre c = o + d and, by parallel axes, Σ m (r − d)(r − d)ᵀ = S − M d dᵀ and L_c = L_o − d × p.
template <class Weight>
RigidMotion rigid_motion_impl(const VecX& mass, const VecX& x, const VecX& per_node, Weight weight) {
  RigidMotion m;
  const Eigen::Index n = mass.size();
  if (n == 0) return m;
  const Vec3 o = x.segment<3>(0);
  Real M = 0;
  Vec3 first = Vec3::Zero(), p = Vec3::Zero(), L = Vec3::Zero();
  Mat3 second = Mat3::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vec3 r = x.segment<3>(3 * i) - o;
    const Vec3 pi = weight(i) * per_node.segment<3>(3 * i);
    M += mass[i];
    first += mass[i] * r;
    second.noalias() += (mass[i] * r) * r.transpose();
    p += pi;
    L += r.cross(pi);
  }
  const Vec3 d = first / M;
  const Mat3 C = second - M * d * d.transpose();
  m.center = o + d;
  m.velocity = p / M;
  m.inertia = C.trace() * Mat3::Identity() - C;
  m.spin = spin_of(m.inertia, L - d.cross(p));
  return m;
}

}  // namespace

Mat3 RigidMotion::turn(Real t) const {
  const Real angle = t * spin.norm();
  return angle > 0 ? Mat3(Eigen::AngleAxis<Real>(angle, spin.normalized())) : Mat3::Identity();
}

RigidMotion rigid_motion(const VecX& mass, const VecX& x, const VecX& v) {
  return rigid_motion_impl(mass, x, v, [&](Eigen::Index i) { return mass[i]; });
}

RigidMotion rigid_motion_of_momenta(const VecX& mass, const VecX& x, const VecX& p) {
  return rigid_motion_impl(mass, x, p, [](Eigen::Index) { return 1.0; });
}

}  // namespace toonfem
