// The control phase of a world step for one body (DESIGN §3, §4 and docs/model.md "Animation
// principles"): squash on impact, else anticipation of a predicted impact, else stretch; then the
// follow-through and the goal shapes added on top. Bodies with neither squash-and-stretch
// settings nor goals keep the control strain their user set.
#pragma once

#include "toonfem/math/types.hpp"

namespace toonfem {

class World;

/// Sets body b's control strain for the coming step of h (a sub-step's, in a sub-stepped island)
/// and adds the squash's momentum control forces
/// to f_momentum (3N).
void update_body_control(World& world, Index b, Real h, VecX& f_momentum);

}  // namespace toonfem
