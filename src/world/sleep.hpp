// Sleeping (SleepSettings, docs/collision.md "Sleeping"): which bodies the world steps.
//
// Before a step (plan): sleepers whose state was changed from outside wake; then over the islands
// of bodies that can meet within the step (union–find over the world's meeting pairs), an island
// with an awake body that is not quiet enough wakes all its sleepers, and an island whose bodies
// have all been quiet for SleepSettings::time falls asleep: velocities zeroed, and the state it
// sleeps in recorded (positions, user forces, pins, gravity) so that a change to any of them is
// seen. After a step (observe): each body that stepped is quiet or not, by its fastest node and
// by what drives it (a drag, goal shapes, a squash or a changing control strain, a moving
// obstacle within reach).
//
// An island sleeps and wakes as a whole, as in game physics engines (a body asleep under an awake
// one would be an immovable support): a pile sleeps once its last body settles, and the first
// body that can reach it wakes it.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "toonfem/collide/obstacle.hpp"
#include "toonfem/collide/sphere_tree.hpp"
#include "toonfem/math/disjoint_sets.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {

struct SleepSettings;

class SleepTracker {
 public:
  /// What plan() and observe() read of the world.
  struct View {
    std::span<const std::unique_ptr<Body>> bodies;
    std::span<const Obstacle> obstacles;
    Real time = 0, h = 0;
    Vec3 gravity = Vec3::Zero();
  };

  /// Before a step, first: wakes the sleepers whose state was changed from outside, or under a
  /// changed gravity, or with a moving obstacle coming within reach.
  void wake_disturbed(const SleepSettings& settings, const View& world);
  /// Then: wakes and puts to sleep (see the header) and returns the bodies to step, one
  /// flag per body (1: awake). roots and margins are each body's bounding sphere and how far its
  /// motion can grow it within the step; pairs the bodies that can meet.
  const std::vector<char>& plan(const SleepSettings& settings, const View& world, std::span<const Sphere> roots,
                                std::span<const Real> margins, std::span<const std::pair<Index, Index>> pairs);
  /// After the step: whether each body that stepped was quiet. speed[b] is its fastest node's
  /// speed over the step (of the velocities it moved with and kept), m/s.
  void observe(const SleepSettings& settings, const View& world, std::span<const Real> speed);

  /// The flags of the last plan (1: awake), kept while every body sleeps.
  const std::vector<char>& awake() const { return awake_; }
  bool asleep(Index b) const { return b >= 0 && b < static_cast<Index>(asleep_.size()) && asleep_[b]; }
  void wake(Index b);
  Index count() const { return asleep_count_; }
  /// Whether any body sleeps (then plan's flags are not all 1).
  bool any() const { return asleep_count_ > 0; }

 private:
  struct Slept {  // what a sleeper's state was when it fell asleep
    VecX x, user_force;
    std::vector<char> fixed;
    std::vector<Vec6> control_strain;
    std::optional<SquashStretchSettings> squash_stretch;
    const DeformableSolver* solver = nullptr;
    Sphere reach;  // its bounding sphere grown by how far gravity moves it in a step, and the skin
  };
  /// What the sleepers' world was when they fell asleep: a change wakes them all.
  struct ObstacleKey {
    std::string name;
    std::size_t shape = 0;
    std::vector<Real> numbers;  // pose, motion, shape sizes, friction, restitution
    const void* mesh = nullptr;
    bool operator==(const ObstacleKey&) const = default;
  };
  std::vector<ObstacleKey> obstacles_;
  Real next_time_ = 0;  // the time the next step should start at (a clock set otherwise wakes all)
  std::vector<char> asleep_, awake_;
  std::vector<int> quiet_;                    // per body: steps it has been quiet in a row
  std::vector<Slept> slept_;                  // per body (empty while awake)
  std::vector<std::vector<Vec6>> control_;    // per body with squash_stretch: its control strain before the step
  std::vector<char> island_quiet_;            // per island root: all its bodies quiet long enough
  std::vector<char> island_asleep_;           // per island root: all its bodies asleep
  DisjointSets islands_;
  Vec3 gravity_ = Vec3::Zero();               // while anything sleeps: the gravity it fell asleep under
  Index asleep_count_ = 0;

  void resize(Index n);
  void fall_asleep(Index b, const Body& body, const Vec3& gravity, const Sphere& reach);
  /// Whether a sleeper's state differs from the one it fell asleep in.
  bool disturbed(Index b, const Body& body) const;
  /// The obstacles' keys into `keys` (its storage reused: a sleeping world's step allocates nothing).
  static void keys_of(std::span<const Obstacle> obstacles, std::vector<ObstacleKey>& keys);
  std::vector<ObstacleKey> keys_now_;  // scratch of wake_disturbed
};

/// How far the surface of a moving obstacle that can come within reach of the sphere `reach`
/// between t and t + h moves over that step (the sweep the contact solver bounds it by; the
/// largest of such obstacles), m; 0 if none can.
Real moving_obstacle_sweep(std::span<const Obstacle> obstacles, const Sphere& reach, Real t, Real h);

}  // namespace toonfem
