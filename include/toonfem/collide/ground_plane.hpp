// The infinite ground plane {p : n·p = offset}: the commonest obstacle, kept as its own small
// struct for brevity (World::add_plane turns it into an Obstacle, collide/obstacle.hpp).
#pragma once

#include <string>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct GroundPlane {
  std::string name = "ground";
  Vec3 normal = Vec3::UnitY();  ///< unit normal pointing out of the solid half-space
  Real offset = 0;              ///< m: the plane is n·p = offset
  Real friction = 0.5;          ///< Coulomb coefficient μ ≥ 0
  Real restitution = 0;         ///< per-node restitution e in [0, 1] (bodies bounce elastically anyway)
};

Status validate(const GroundPlane& plane);

}  // namespace toonfem
