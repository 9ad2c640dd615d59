#include "toonfem/collide/ground_plane.hpp"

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

}  // namespace toonfem
