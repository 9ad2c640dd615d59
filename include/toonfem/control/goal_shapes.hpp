// Goal shapes (docs/model.md "Goal shapes"): an animator keys poses of a body at times; the
// control strain pulls the body towards the pose interpolated at the current time, and the
// simulation fills the motion in between, with collisions and squash on top.
//
// A pose is a set of target rest positions X̂ (3N, the body's node count): a deformed copy of its
// mesh, or an affine scale about the rest centre of mass, X̂ᵢ = X̄ + diag(s)(Xᵢ − X̄). Between keys
// the targets are interpolated linearly in time (held before the first key and after the last);
// the control strain is strength × ξ(X̂) of (11)–(14).
#pragma once

#include <vector>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct GoalPose {
  Real time = 0;  ///< s
  VecX targets;   ///< X̂, 3N, m
};

struct GoalShapes {
  std::vector<GoalPose> poses;  ///< sorted by time (strictly increasing); empty: none
  Real strength = 1;            ///< in [0, 1]: share of the pose's strain imposed
  bool empty() const { return poses.empty(); }
};

/// The affine pose diag(scale) about the rest centre of mass.
GoalPose scaled_pose(const RestModel& rest, Real time, const Vec3& scale);

/// Poses with finite, strictly increasing times and finite targets of 3 per node (num_nodes);
/// strength in [0, 1].
Status validate(const GoalShapes& goals, Index num_nodes);

/// The targets at time t (before the first pose, or t not a number: the first pose's).
VecX goal_targets(const GoalShapes& goals, Real t);

/// strength × ξ(X̂(t)), one strain per element.
std::vector<Vec6> goal_strain(const GoalShapes& goals, const RestModel& rest, Real t);

/// dst += src, per element (either may be empty, or hold one strain for all elements).
void add_control_strains(std::vector<Vec6>& dst, const std::vector<Vec6>& src, Index num_tets);

}  // namespace toonfem
