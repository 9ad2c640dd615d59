#include "world/sleep.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>
#include <variant>

#include "toonfem/world/world.hpp"

namespace toonfem {

Status validate(const SleepSettings& s) {
  if (!(s.speed >= 0 && s.speed <= 10)) return Error{"must be a speed from 0 to 10 m/s (a body slower than it is at rest)", "", 0, "speed"};
  if (!(s.time >= 0) || !std::isfinite(s.time)) return Error{"must be a time ≥ 0 in s", "", 0, "time"};
  return Ok{};
}

Real moving_obstacle_sweep(std::span<const Obstacle> obstacles, const Sphere& reach, Real t, Real h) {
  Real most = 0;
  for (const Obstacle& o : obstacles) {
    if (!o.motion.moving()) continue;
    const Pose now = o.pose_at(t), next = o.pose_at(t + h);
    const Real sweep = surface_sweep(now, next, reach.center, reach.radius);
    if (!(sweep > 0)) continue;  // holding still over this step (between keyframes, or after the last)
    if (closest_surface_point(o.shape, now.inverse(reach.center)).distance <= reach.radius + 2 * sweep) most = std::max(most, sweep);
  }
  return most;
}

void SleepTracker::keys_of(std::span<const Obstacle> obstacles, std::vector<ObstacleKey>& keys) {
  keys.resize(obstacles.size());
  for (std::size_t n = 0; n < obstacles.size(); ++n) {
    const Obstacle& o = obstacles[n];
    ObstacleKey& k = keys[n];
    k.name = o.name;
    k.shape = o.shape.index();
    k.numbers.clear();
    k.mesh = nullptr;
    const auto add = [&](const auto& m) {
      for (Index i = 0; i < m.size(); ++i) k.numbers.push_back(m.data()[i]);
    };
    add(o.pose.rotation), add(o.pose.position), add(o.motion.velocity), add(o.motion.angular_velocity);
    for (const Keyframe& f : o.motion.keyframes) k.numbers.push_back(f.t), add(f.position), add(f.rotation);
    k.numbers.push_back(o.friction), k.numbers.push_back(o.restitution);
    std::visit(
        [&](const auto& shape) {
          using S = std::decay_t<decltype(shape)>;
          if constexpr (std::is_same_v<S, PlaneShape>) add(shape.normal), k.numbers.push_back(shape.offset);
          else if constexpr (std::is_same_v<S, BoxShape>) add(shape.half_extents);
          else if constexpr (std::is_same_v<S, SphereShape>) k.numbers.push_back(shape.radius);
          else if constexpr (std::is_same_v<S, CapsuleShape>) add(shape.a), add(shape.b), k.numbers.push_back(shape.radius);
          else k.mesh = shape.get();
        },
        o.shape);
  }
}

void SleepTracker::resize(Index n) {
  const auto size = static_cast<std::size_t>(n);
  asleep_.resize(size, 0);
  awake_.resize(size, 1);
  quiet_.resize(size, 0);
  slept_.resize(size);
  control_.resize(size);
}

void SleepTracker::wake(Index b) {
  if (b < 0) return;
  resize(std::max<Index>(b + 1, static_cast<Index>(asleep_.size())));
  if (asleep_[b]) {
    asleep_[b] = 0;
    --asleep_count_;  // (slept_[b] keeps its storage for the next time)
  }
  quiet_[b] = 0;
}

void SleepTracker::fall_asleep(Index b, const Body& body, const Vec3& gravity, const Sphere& reach) {
  asleep_[b] = 1;
  ++asleep_count_;
  Slept& s = slept_[b];
  s.reach = reach;
  s.x = body.x;
  s.user_force = body.user_force;
  s.fixed = body.fixed;
  s.control_strain = body.control_strain;
  s.squash_stretch = body.squash_stretch;
  s.solver = &body.solver();
  if (asleep_count_ == 1) gravity_ = gravity;
}

bool SleepTracker::disturbed(Index b, const Body& body) const {
  const Slept& s = slept_[b];
  if (body.drag || !body.goals.empty()) return true;
  if (!body.v.isZero(0)) return true;
  if (body.x.size() != s.x.size() || body.x != s.x) return true;
  if (body.user_force.size() != s.user_force.size() || body.user_force != s.user_force) return true;
  if (body.control_strain != s.control_strain || body.squash_stretch != s.squash_stretch) return true;
  return body.fixed != s.fixed || &body.solver() != s.solver;
}

void SleepTracker::wake_disturbed(const SleepSettings& settings, const View& world) {
  const Index nb = static_cast<Index>(world.bodies.size());
  resize(nb);
  if (!settings.enabled) {
    for (Index b = 0; b < nb; ++b) wake(b);
    std::fill(awake_.begin(), awake_.end(), 1);
    return;
  }
  // The world around the sleepers: the same gravity, obstacles and clock as when they fell asleep
  // (an obstacle added, moved by hand or reshaped, or the clock set, wakes every sleeper).
  bool world_changed = false;
  if (any()) {
    keys_of(world.obstacles, keys_now_);
    world_changed = world.gravity != gravity_ || std::abs(world.time - next_time_) > 1e-9 * (1 + std::abs(next_time_)) ||
                    keys_now_ != obstacles_;
  }
  for (Index b = 0; b < nb; ++b) {
    if (!asleep_[b]) continue;
    if (world_changed || disturbed(b, *world.bodies[b]) || moving_obstacle_sweep(world.obstacles, slept_[b].reach, world.time, world.h) > 0)
      wake(b);
    awake_[b] = !asleep_[b];
  }
}

const std::vector<char>& SleepTracker::plan(const SleepSettings& settings, const View& world, std::span<const Sphere> roots,
                                            std::span<const Real> margins, std::span<const std::pair<Index, Index>> pairs) {
  const Index nb = static_cast<Index>(world.bodies.size());
  resize(nb);
  if (!settings.enabled) return awake_;  // (wake_disturbed woke every body)
  // An island sleeps when all its bodies are asleep or have been quiet long enough; otherwise all
  // of it is awake.
  const Real steps = std::ceil(settings.time / world.h - 1e-9);  // (a huge time: never)
  const int needed = steps >= Real(1 << 30) ? std::numeric_limits<int>::max() : std::max(1, static_cast<int>(steps));
  islands_.reset(nb);
  for (const auto& [a, b] : pairs) islands_.join(a, b);
  island_quiet_.assign(static_cast<std::size_t>(nb), 1);
  island_asleep_.assign(static_cast<std::size_t>(nb), 1);
  for (Index b = 0; b < nb; ++b) {
    const Index r = islands_.find(b);
    if (!asleep_[b]) island_asleep_[r] = 0;
    if (!asleep_[b] && quiet_[b] < needed) island_quiet_[r] = 0;
  }
  for (Index b = 0; b < nb; ++b) {
    const Index r = islands_.find(b);
    if (island_asleep_[r]) continue;
    if (!island_quiet_[r]) {
      if (asleep_[b]) wake(b);
      continue;
    }
    if (asleep_[b]) continue;
    Body& body = *world.bodies[b];
    body.v.setZero();
    Sphere reach{roots[b].center, roots[b].radius + margins[b]};
    if (!(roots[b].radius >= 0)) {  // a body without a sphere tree meets no body, but obstacles
      const auto box = body.bounds();
      reach = {box.center(), 0.5 * box.sizes().norm() + margins[b]};
    }
    fall_asleep(b, body, world.gravity, reach);
    if (asleep_count_ == 1) keys_of(world.obstacles, obstacles_);
  }
  for (Index b = 0; b < nb; ++b) {
    awake_[b] = !asleep_[b];
    // The control strain before the step, to tell a settled controller from a working one.
    const Body& body = *world.bodies[b];
    if (awake_[b] && body.squash_stretch) control_[b] = body.control_strain;
    else control_[b].clear();
  }
  return awake_;
}

void SleepTracker::observe(const SleepSettings& settings, const View& world, std::span<const Real> speed) {
  const Index nb = static_cast<Index>(world.bodies.size());
  resize(nb);
  next_time_ = world.time;  // (observe runs once the clock has advanced)
  if (!settings.enabled) return;
  for (Index b = 0; b < nb; ++b) {
    if (asleep_[b]) continue;
    const Body& body = *world.bodies[b];
    bool quiet = speed[b] <= settings.speed && !body.drag && body.goals.empty();
    if (quiet && body.squash_stretch) {
      // A squash in progress, or a control strain still moving (a stretch relaxing), works on the
      // body whatever its speed.
      quiet = body.squash_state.phase == SquashPhase::free && control_[b].size() == body.control_strain.size();
      for (std::size_t e = 0; quiet && e < body.control_strain.size(); ++e)
        quiet = (body.control_strain[e] - control_[b][e]).cwiseAbs().maxCoeff() <= 1e-9;
    }
    if (quiet) {
      const auto box = body.bounds();
      quiet = !(moving_obstacle_sweep(world.obstacles, {box.center(), 0.5 * box.sizes().norm()}, world.time, world.h) > 0);
    }
    quiet_[b] = quiet ? std::min(quiet_[b] + 1, 1 << 30) : 0;
  }
}

}  // namespace toonfem
