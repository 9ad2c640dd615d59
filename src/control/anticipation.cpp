// Anticipation of a predicted impact (control/anticipation.hpp).
#include "toonfem/control/anticipation.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "toonfem/collide/obstacle.hpp"
#include "toonfem/control/stretch.hpp"
#include "toonfem/world/body.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

constexpr int kSamples = 24;     // over the horizon, then bisection
constexpr int kBisections = 30;

/// What the body meets at a moment τ: the gap (≤ 0 touching), the surface normal and velocity.
struct Gap {
  Real gap = 0;
  Vec3 normal = Vec3::UnitY();
  Vec3 surface_velocity = Vec3::Zero();
};

/// The body's extent from its centre along u, maxᵢ u·(xᵢ − c).
Real support(const Body& body, const Vec3& c, const Vec3& u) {
  Real s = 0;
  for (Index i = 0; i < body.num_nodes(); ++i) s = std::max(s, u.dot(Vec3(node(body.x, i)) - c));
  return s;
}

bool named(const std::vector<std::string>& with, const std::string& name) {
  return std::find(with.begin(), with.end(), name) != with.end();
}

/// The first τ in [0, horizon] with gap(τ) ≤ 0 (sampled, then bisected), or a negative value.
Real first_touch(Real horizon, const std::function<Gap(Real)>& gap) {
  Real before = 0;
  for (int k = 0; k <= kSamples; ++k) {
    const Real tau = horizon * k / kSamples;
    if (gap(tau).gap > 0) {
      before = tau;
      continue;
    }
    if (k == 0) return 0;
    Real lo = before, hi = tau;
    for (int i = 0; i < kBisections; ++i) {
      const Real mid = 0.5 * (lo + hi);
      (gap(mid).gap > 0 ? lo : hi) = mid;
    }
    return hi;
  }
  return -1;
}

}  // namespace

ImpactPrediction predict_impact(const World& world, Index b, const std::vector<std::string>& with, Real horizon) {
  ImpactPrediction best;
  const Body& body = world.body(b);
  const Vec3 c0 = body.center_of_mass(), v0 = body.com_velocity(), g = world.settings().gravity;
  const Real t0 = world.time();
  const auto center = [&](Real tau) -> Vec3 { return c0 + v0 * tau + 0.5 * tau * tau * g; };
  const auto consider = [&](const std::string& name, const std::function<Gap(Real)>& gap) {
    const Real tau = first_touch(horizon, gap);
    if (tau < 0 || (best.found && tau >= best.time)) return;
    const Gap at = gap(tau);
    best.found = true;
    best.time = tau;
    best.with = name;
    best.normal = at.normal;
    best.approach = v0 + tau * g - at.surface_velocity;
    best.approach_speed = -at.normal.dot(best.approach);
  };
  for (const Obstacle& o : world.obstacles()) {
    if (!named(with, o.name)) continue;
    consider(o.name, [&](Real tau) {
      const Vec3 c = center(tau);
      const Pose pose = o.pose_at(t0 + tau);
      const SurfacePoint sp = closest_surface_point(o.shape, pose.inverse(c));
      Gap out;
      out.normal = pose.rotation * sp.normal;
      out.gap = sp.distance - support(body, c0, -out.normal);
      if (o.motion.moving()) {  // the surface point's velocity, by a central difference
        constexpr Real dt = 1e-4;
        out.surface_velocity = (o.pose_at(t0 + tau + dt).apply(sp.point) - o.pose_at(t0 + tau - dt).apply(sp.point)) / (2 * dt);
      }
      return out;
    });
  }
  for (Index j = 0; j < world.num_bodies(); ++j) {
    const Body& other = world.body(j);
    if (j == b || !named(with, other.name())) continue;
    const Vec3 cj = other.center_of_mass(), vj = other.com_velocity();
    Real radius = 0;
    for (Index i = 0; i < other.num_nodes(); ++i) radius = std::max(radius, (Vec3(node(other.x, i)) - cj).norm());
    consider(other.name(), [&](Real tau) {
      const Vec3 d = (c0 - cj) + (v0 - vj) * tau;  // both fall under gravity: relative motion is linear
      Gap out;
      const Real dist = d.norm();
      out.normal = dist > 0 ? Vec3(d / dist) : Vec3::UnitY();
      out.gap = dist - radius - support(body, c0, -out.normal);
      out.surface_velocity = vj + tau * g;
      return out;
    });
  }
  return best;
}

Real anticipation_factor(const SquashStretchSettings& p, const ImpactPrediction& hit, Real stretch) {
  const Real lead = p.anticipation * p.timing;
  if (!(lead > 0) || !hit.found || hit.time > lead || !(hit.approach_speed > p.squash_threshold)) return 0;
  const Real u = smoothstep(1 - hit.time / lead);
  const Real a = 1 - p.anticipation_share * (1 - squash_factor(p, hit.approach_speed));
  return 1 + u * (a - 1) + (1 - u) * (stretch - 1);
}

bool update_anticipation(const SquashStretchSettings& p, const World& world, Index b, Body& body, SquashState& st) {
  if (!(p.anticipation > 0)) return false;
  const ImpactPrediction hit = predict_impact(world, b, p.squash_with, p.anticipation * p.timing);
  const Real f = anticipation_factor(p, hit, body.stretch_state.stretch);
  if (!(f > 0)) return false;
  st.phase = SquashPhase::anticipate;
  st.current = f;
  set_control_stretch(body, stretch_matrix(hit.approach, f));
  return true;
}

}  // namespace toonfem
