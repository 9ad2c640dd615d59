// Follow-through and drag (docs/model.md "Follow-through"): parts far from the centre of mass lag
// behind changes of the body's velocity and overshoot when it stops, through a control
// displacement field turned into control strains by (11)–(14).
//
// With a the centre of mass's acceleration (low-passed with kFollowThroughSmoothing, in the
// body's rest frame via its shape-matching rotation), L the rest shape's largest distance of a
// node from its centre and ρᵢ = |Xᵢ − X̄| / L, the field is
//   Wᵢ = −x f ρᵢ² L u / (1 + |u|),   u = a T² / L,   T = kFollowThroughTime,
// x the exaggeration and f the follow_through setting: the far parts are pushed against the
// acceleration (lag while it speeds up, lead when it slows down), by less than x f L however hard
// the acceleration. The targets X + W give per-element control strains (11)–(14); like every
// control strain they add no net force, and the world removes their net torque on free bodies.
#pragma once

#include <vector>

#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class Body;

inline constexpr Real kFollowThroughSmoothing = 0.1;  ///< s, time constant of the acceleration's low-pass
inline constexpr Real kFollowThroughTime = 0.06;       ///< s, T: the drag's response time

struct FollowThroughState {
  Vec3 previous_velocity = Vec3::Zero();  ///< centre of mass, last step, m/s
  Vec3 acceleration = Vec3::Zero();       ///< low-passed, world, m/s²
  bool initialised = false;
};

/// W (3N, rest frame) for a rest-frame acceleration a_rest.
VecX follow_through_displacement(const SquashStretchSettings& settings, const Body& body, const Vec3& a_rest);

/// Updates the state from the body's velocity and returns the control strains of X + W (empty
/// when W vanishes).
std::vector<Vec6> update_follow_through(const SquashStretchSettings& settings, Real h, const Body& body,
                                        FollowThroughState& state);

}  // namespace toonfem
