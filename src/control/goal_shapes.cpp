// Goal shapes (control/goal_shapes.hpp).
#include "toonfem/control/goal_shapes.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "toonfem/control/deformation_control.hpp"

namespace toonfem {

GoalPose scaled_pose(const RestModel& rest, Real time, const Vec3& scale) {
  GoalPose pose;
  pose.time = time;
  pose.targets.resize(rest.X.size());
  for (Index i = 0; i < rest.num_nodes(); ++i)
    node(pose.targets, i) = rest.rest_com + scale.cwiseProduct(Vec3(node(rest.X, i)) - rest.rest_com);
  return pose;
}

Status validate(const GoalShapes& goals, Index num_nodes) {
  if (!(goals.strength >= 0 && goals.strength <= 1)) return Error{"must be in [0, 1]", "", 0, "strength"};
  for (std::size_t k = 0; k < goals.poses.size(); ++k) {
    const GoalPose& pose = goals.poses[k];
    const auto field = [&](const char* name) { return "poses[" + std::to_string(k) + "]." + name; };
    if (!std::isfinite(pose.time)) return Error{"must be a finite time in s", "", 0, field("time")};
    if (k > 0 && !(pose.time > goals.poses[k - 1].time)) return Error{"pose times must increase", "", 0, field("time")};
    if (pose.targets.size() != 3 * num_nodes)
      return Error{"has " + std::to_string(pose.targets.size()) + " entries, not " + std::to_string(3 * num_nodes) + " (3 per node)", "", 0,
                   field("targets")};
    if (!pose.targets.allFinite()) return Error{"must be finite", "", 0, field("targets")};
  }
  return Ok{};
}

VecX goal_targets(const GoalShapes& goals, Real t) {
  const std::vector<GoalPose>& p = goals.poses;
  if (!(t > p.front().time)) return p.front().targets;
  if (t >= p.back().time) return p.back().targets;
  const auto next = std::upper_bound(p.begin(), p.end(), t, [](Real time, const GoalPose& k) { return time < k.time; });
  const GoalPose& a = *(next - 1);
  const GoalPose& b = *next;
  const Real u = (t - a.time) / (b.time - a.time);
  return (1 - u) * a.targets + u * b.targets;
}

std::vector<Vec6> goal_strain(const GoalShapes& goals, const RestModel& rest, Real t) {
  if (goals.empty() || !(goals.strength > 0)) return {};
  std::vector<Vec6> xi = control_strain_from_targets(rest, goal_targets(goals, t));  // (11)–(14)
  for (Vec6& x : xi) x *= goals.strength;
  return xi;
}

void add_control_strains(std::vector<Vec6>& dst, const std::vector<Vec6>& src, Index num_tets) {
  if (src.empty()) return;
  if (dst.empty()) {
    dst = src;
    return;
  }
  if (dst.size() == 1 && num_tets > 1) dst.assign(num_tets, dst[0]);
  const bool uniform = src.size() == 1;
  for (std::size_t e = 0; e < dst.size(); ++e) dst[e] += src[uniform ? 0 : e];
}

}  // namespace toonfem
