// Follow-through and drag (control/follow_through.hpp).
#include "toonfem/control/follow_through.hpp"

#include <algorithm>
#include <cmath>

#include "toonfem/control/deformation_control.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {
namespace {

/// The rest shape's rotation into the current one (shape matching: polar part of Σ mᵢ rᵢ r̄ᵢᵀ).
Mat3 body_rotation(const Body& body) {
  const Vec3 c = body.center_of_mass(), c0 = body.rest().rest_com;
  Mat3 A = Mat3::Zero();
  for (Index i = 0; i < body.num_nodes(); ++i)
    A += body.rest().mass[i] * (Vec3(node(body.x, i)) - c) * (Vec3(node(body.rest().X, i)) - c0).transpose();
  Mat3 R, S;
  polar_decomposition(A, R, S);
  return R;
}

}  // namespace

VecX follow_through_displacement(const SquashStretchSettings& p, const Body& body, const Vec3& a_rest) {
  const RestModel& rest = body.rest();
  Real L = 0;
  for (Index i = 0; i < body.num_nodes(); ++i) L = std::max(L, (Vec3(node(rest.X, i)) - rest.rest_com).norm());
  VecX W = VecX::Zero(rest.X.size());
  if (!(L > 0)) return W;
  const Vec3 u = a_rest * (kFollowThroughTime * kFollowThroughTime / L);
  const Vec3 lag = -(p.exaggeration * p.follow_through * L / (1 + u.norm())) * u;
  for (Index i = 0; i < body.num_nodes(); ++i) {
    const Real rho = (Vec3(node(rest.X, i)) - rest.rest_com).norm() / L;
    node(W, i) = rho * rho * lag;
  }
  return W;
}

std::vector<Vec6> update_follow_through(const SquashStretchSettings& p, Real h, const Body& body, FollowThroughState& st) {
  const Vec3 v = body.com_velocity();
  if (!st.initialised) {
    st.previous_velocity = v;
    st.acceleration.setZero();
    st.initialised = true;
    return {};
  }
  const Real k = h / (kFollowThroughSmoothing + h);
  st.acceleration += k * ((v - st.previous_velocity) / h - st.acceleration);
  st.previous_velocity = v;
  if (!(p.follow_through > 0) || st.acceleration.isZero(0)) return {};
  const VecX W = follow_through_displacement(p, body, body_rotation(body).transpose() * st.acceleration);
  return control_strain_from_targets(body.rest(), body.rest().X + W);  // (11)–(14)
}

}  // namespace toonfem
