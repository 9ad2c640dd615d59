#include "toonfem/control/drag.hpp"

#include <cmath>

#include "toonfem/world/body.hpp"

namespace toonfem {

Vec3 drag_velocity(const NodeDrag& d, const Body& body, Real h) {
  const Real M = body.rest().total_mass;
  const Real k = std::max<Real>(d.stiffness_per_mass, 0) * M;
  const Real c = 2 * std::max<Real>(d.damping_ratio, 0) * std::sqrt(k * M);
  const Vec3 x = node(body.x, d.node), v = node(body.v, d.node);
  return (M * v + h * k * (d.target - x)) / (M + h * c + h * h * k);
}

std::vector<PrescribedVelocity> drag_constraints(const Body& body, Real h) {
  if (!body.drag) return {};
  const NodeDrag& d = *body.drag;
  if (d.node < 0 || d.node >= body.num_nodes() || body.fixed[d.node] || !d.target.allFinite()) return {};
  return {PrescribedVelocity{d.node, drag_velocity(d, body, h)}};
}

Real drag_potential(const NodeDrag& d, const Body& body) {
  if (d.node < 0 || d.node >= body.num_nodes()) return 0;
  const Real k = std::max<Real>(d.stiffness_per_mass, 0) * body.rest().total_mass;
  return 0.5 * k * (d.target - Vec3(node(body.x, d.node))).squaredNorm();
}

}  // namespace toonfem
