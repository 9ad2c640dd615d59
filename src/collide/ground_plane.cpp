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

std::vector<PlaneContact> find_plane_contacts(const GroundPlane& plane, const VecX& x, const VecX& v, Real h) {
  const Vec3 n = plane.normal.normalized();
  std::vector<PlaneContact> out;
  for (Index i = 0; i < x.size() / 3; ++i) {
    const Real height = n.dot(node(x, i)) - plane.offset;
    const Real vn = n.dot(node(v, i));
    const Real depth = -(height + h * vn);
    if (depth > 0) out.push_back({i, depth, -vn, -height / h});
  }
  return out;
}

Real plane_penetration(const GroundPlane& plane, const VecX& x) {
  const Vec3 n = plane.normal.normalized();
  Real depth = 0;
  for (Index i = 0; i < x.size() / 3; ++i) depth = std::max(depth, plane.offset - n.dot(node(x, i)));
  return depth;
}

}  // namespace toonfem
