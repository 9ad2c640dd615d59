#include "toonfem/collide/ground_plane.hpp"

#include <algorithm>
#include <cmath>

namespace toonfem {

Status validate(const GroundPlane& p) {
  if (!p.normal.allFinite() || p.normal.norm() < 1e-9)
    return Error{"plane normal must be a non-zero vector", "", 0, "normal"};
  if (!std::isfinite(p.offset)) return Error{"plane offset must be finite", "", 0, "offset"};
  if (!(p.friction >= 0) || !std::isfinite(p.friction)) return Error{"friction must be ≥ 0", "", 0, "friction"};
  if (!(p.restitution >= 0 && p.restitution <= 1))
    return Error{"restitution must be in [0, 1]", "", 0, "restitution"};
  return Ok{};
}

bool resolve_plane_contact(const GroundPlane& plane, const VecX& x, const VecX& mass, Real h, VecX& v_move,
                           VecX& v_keep, ContactEvent& ev) {
  const Vec3 n = plane.normal.normalized();
  const Index count = static_cast<Index>(mass.size());
  ev = ContactEvent{};
  ev.obstacle = plane.name;
  ev.normal = n;
  for (Index i = 0; i < count; ++i) {
    const Vec3 xi = node(x, i);
    const Vec3 vi = node(v_move, i);
    const Real depth = plane.offset - n.dot(xi + h * vi);  // > 0: predicted below the plane
    if (depth <= 0) continue;
    const Real vn = n.dot(vi);
    const Real vn_land = (plane.offset - n.dot(xi)) / h;  // lands exactly on the plane
    const Real dvn = vn_land - vn;                          // > 0
    Vec3 vt = vi - vn * n;
    const Real vt_norm = vt.norm();
    const Real friction_dv = plane.friction * dvn;
    vt = (vt_norm <= friction_dv) ? Vec3::Zero() : Vec3(vt * (1 - friction_dv / vt_norm));
    node(v_move, i) = vt + vn_land * n;
    const Real vn_out = (vn < 0) ? -plane.restitution * vn : 0.0;
    node(v_keep, i) = vt + vn_out * n;
    ev.point += xi;
    ev.approach_speed = std::max(ev.approach_speed, -vn);
    ev.impulse += mass[i] * (vn_out - vn);
    ev.max_penetration = std::max(ev.max_penetration, depth);
    ++ev.nodes;
  }
  if (ev.nodes == 0) return false;
  ev.point /= ev.nodes;
  return true;
}

Real plane_penetration(const GroundPlane& plane, const VecX& x) {
  const Vec3 n = plane.normal.normalized();
  Real depth = 0;
  for (Index i = 0; i < x.size() / 3; ++i) depth = std::max(depth, plane.offset - n.dot(node(x, i)));
  return depth;
}

}  // namespace toonfem
