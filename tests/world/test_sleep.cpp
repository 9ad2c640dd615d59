// Sleeping (SleepSettings, docs/collision.md "Sleeping"): bodies at rest stop being stepped, hold
// their shape and contacts, and wake when anything can disturb them.
#include <gtest/gtest.h>

#include <functional>

#include "test_util.hpp"
#include "toonfem/parallel/executor.hpp"

namespace toonfem {
namespace {

const Material kSoft{1e5, 0.3, 1000, 0, 0.01};

/// A world with the ground (μ = 0.5) and a soft ball of radius 0.15 m just above it.
std::unique_ptr<World> ball_world(SolverKind kind, WorldSettings settings = {}, std::unique_ptr<Executor> ex = nullptr) {
  auto world = std::make_unique<World>(settings, std::move(ex));
  world->add_plane(GroundPlane{});
  Body& b = world->add_body("ball", test::sphere_model(0.15, 107, kSoft), SolverSettings{kind});
  b.place(Mat3::Identity(), Vec3(0, 0.2, 0));
  return world;
}

/// Steps until body b sleeps (at most `limit` steps); the steps taken, or −1.
int steps_until_asleep(World& world, Index b, int limit = 600) {
  for (int n = 0; n < limit; ++n) {
    const StepStatus s = world.step();
    EXPECT_FALSE(s.failed()) << s.message;
    if (world.asleep(b)) return n + 1;
  }
  return -1;
}

Real max_speed(const Body& body) { return body.v.cwiseAbs().maxCoeff(); }

class SleepSolvers : public testing::TestWithParam<SolverKind> {};

TEST_P(SleepSolvers, ABallAtRestOnTheGroundFallsAsleepAndHoldsItsShapeAndSupport) {
  auto world = ball_world(GetParam());
  const int steps = steps_until_asleep(*world, 0);
  ASSERT_GT(steps, 0) << "never fell asleep";
  // Not before it had been quiet for SleepSettings::time (0.5 s) after landing (about 0.1 s).
  EXPECT_GE(steps, 6 + 30);
  std::printf("%s: asleep after %.2f s\n", std::string(to_string(GetParam())).c_str(), steps / 60.0);
  const Body& ball = world->body(0);
  const VecX x = ball.x;
  for (int n = 0; n < 60; ++n) {
    ASSERT_FALSE(world->step().failed());
    ASSERT_TRUE(world->asleep(0));
    EXPECT_EQ(world->last_profile().sleeping_bodies, 1);
    EXPECT_EQ(world->last_profile().solves, 0);  // not stepped
    ASSERT_EQ(ball.x, x);                        // exactly where it fell asleep
    ASSERT_TRUE(ball.v.isZero(0));
  }
  // Its ground contact goes on: a persisting event still carrying the support of its weight.
  ASSERT_EQ(world->contacts().size(), 1u);
  const ContactEvent& ev = world->contacts()[0];
  EXPECT_EQ(ev.stage, ContactStage::persist);
  EXPECT_EQ(ev.approach_speed, 0);
  EXPECT_NEAR(ev.impulse, ball.rest().total_mass * 9.81 / 60, 0.2 * ball.rest().total_mass * 9.81 / 60);
  EXPECT_EQ(world->num_asleep(), 1);

  // Where it sleeps is where it rests awake. (Solved to 1e-10: the coarse ball lands balanced on
  // one vertex, and at the default tolerance element and hybrid tip it over after a second or so;
  // docs/collision.md, Sleeping.)
  WorldSettings awake;
  awake.sleep.enabled = false;
  auto reference = ball_world(GetParam(), awake);
  SolverSettings tight{GetParam()};
  tight.pcg.tolerance = 1e-10;
  reference->body(0).set_solver(tight);
  for (int n = 0; n < steps + 60; ++n) ASSERT_FALSE(reference->step().failed());
  EXPECT_FALSE(reference->asleep(0));
  EXPECT_LT((reference->body(0).x - x).cwiseAbs().maxCoeff(), 2e-3);
}

TEST_P(SleepSolvers, ASleeperWakesBeforeAFallingBallReachesIt) {
  auto world = ball_world(GetParam());
  ASSERT_GT(steps_until_asleep(*world, 0), 0);
  Body& top = world->add_body("top", test::sphere_model(0.15, 107, kSoft), SolverSettings{GetParam()});
  top.place(Mat3::Identity(), Vec3(0.03, 1.2, 0));
  top.set_rigid_velocity(Vec3(0, -2, 0), Vec3::Zero());
  const VecX x_bottom = world->body(0).x;
  bool woke = false, touched_asleep = false;
  Real deepest = 0;
  for (int n = 0; n < 120; ++n) {
    ASSERT_FALSE(world->step().failed());
    woke = woke || !world->asleep(0);
    for (const ContactEvent& ev : world->contacts())
      if (ev.other_body >= 0 && ev.stage != ContactStage::end && world->asleep(0)) touched_asleep = true;
    deepest = std::max(deepest, world->penetration(1));
    if (n == 2) {
      EXPECT_TRUE(world->asleep(0)) << "woke while the falling ball was still far";
    }
  }
  EXPECT_TRUE(woke);
  EXPECT_FALSE(touched_asleep) << "a contact with a sleeping body";
  EXPECT_LT(deepest, 0.05 * 0.15);
  // The impact went through the bottom ball (it squashed into the ground and moved).
  EXPECT_GT((world->body(0).x - x_bottom).cwiseAbs().maxCoeff(), 1e-3);
  // It landed 3 cm off the top and rolls off to the side, as it does with sleep off.
  EXPECT_GT(world->body(1).center_of_mass().x(), 0.2);
}

INSTANTIATE_TEST_SUITE_P(Solvers, SleepSolvers, testing::ValuesIn(test::kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(Sleep, ChangesFromOutsideWakeASleeper) {
  const std::vector<std::pair<std::string, std::function<void(World&)>>> changes = {
      {"velocity", [](World& w) { w.body(0).set_rigid_velocity(Vec3(0.5, 0, 0), Vec3::Zero()); }},
      {"place", [](World& w) { w.body(0).place(Mat3::Identity(), Vec3(0.5, 0.16, 0)); }},
      {"positions", [](World& w) { w.body(0).x[1] += 0.01; }},
      {"user force", [](World& w) { w.body(0).user_force = VecX::Constant(w.body(0).x.size(), 0.5); }},
      {"pins", [](World& w) { w.body(0).fixed[0] = 1; }},
      {"gravity", [](World& w) { w.set_gravity(Vec3(2, -9.81, 0)); }},
      {"drag", [](World& w) { w.body(0).drag = NodeDrag{0, Vec3(0, 1, 0)}; }},
      {"wake()", [](World& w) { w.wake(0); }},
      {"control strain", [](World& w) { w.body(0).control_strain = {Vec6(0, 0.3, 0, 0, 0, 0)}; }},
      {"squash_stretch", [](World& w) { w.body(0).squash_stretch = SquashStretchSettings{}; }},
      {"solver", [](World& w) { w.body(0).set_solver(SolverSettings{SolverKind::split}); }},
      {"a new obstacle", [](World& w) { w.add_plane(GroundPlane{"riser", Vec3::UnitY(), 0.1, 0.5, 0.0}); }},
      {"an obstacle moved", [](World& w) { w.obstacles()[0].pose.position.y() += 0.05; }},
      {"the clock", [](World& w) { w.set_time(w.time() + 10); }},
      {"sleep off", [](World& w) { w.set_sleep(SleepSettings{.enabled = false}); }},
  };
  for (const auto& [what, change] : changes) {
    auto world = ball_world(SolverKind::global);
    ASSERT_GT(steps_until_asleep(*world, 0), 0) << what;
    change(*world);
    ASSERT_FALSE(world->step().failed()) << what;
    EXPECT_FALSE(world->asleep(0)) << what;
    EXPECT_GT(world->last_profile().solves, 0) << what;
    // And it stays awake at least SleepSettings::time before it may sleep again.
    for (int n = 0; n < 25; ++n) ASSERT_FALSE(world->step().failed()) << what;
    EXPECT_FALSE(world->asleep(0)) << what;
  }
}

TEST(Sleep, NothingSleepsInFlight) {
  // Thrown straight up with time 0 (one quiet step is enough): at the top of its flight it moves
  // at nothing, but gravity changes its velocity by g h every step, so it is never quiet there.
  WorldSettings settings;
  settings.sleep.time = 0;
  auto world = ball_world(SolverKind::global, settings);
  world->body(0).set_rigid_velocity(Vec3(0, 4.905, 0), Vec3::Zero());
  bool slept = false;
  for (int n = 0; n < 240; ++n) {
    ASSERT_FALSE(world->step().failed());
    if (world->asleep(0)) {
      slept = true;
      EXPECT_LT(world->body(0).center_of_mass().y(), 0.16) << "asleep in the air at step " << n;
    }
  }
  EXPECT_TRUE(slept);  // once back on the ground it does sleep
}

TEST(Sleep, AHugeTimeMeansNever) {
  WorldSettings settings;
  settings.sleep.time = 1e12;  // (1e12 / h steps overflows an int)
  auto world = ball_world(SolverKind::global, settings);
  EXPECT_EQ(steps_until_asleep(*world, 0, 240), -1);
  settings.sleep.speed = 11;
  EXPECT_EQ(validate(settings).error().field, "sleep.speed");
}

TEST(Sleep, ABodyPushedOrSwattedIntoASleeperWakesItFirst) {
  // Two balls side by side on the ground, 2 cm apart, asleep. (a) A user force of 300 m/s² on one
  // towards the other; (b) a paddle that holds still until 2 s, then sweeps at 9 m/s into the first.
  // Either way the second wakes before the first reaches it: they meet as with sleep off.
  for (const bool paddle : {false, true}) {
    Real deepest[2] = {0, 0};
    for (const bool sleep : {false, true}) {
      WorldSettings settings;
      settings.sleep.enabled = sleep;
      auto world = ball_world(SolverKind::global, settings);
      Body& b = world->add_body("b", test::sphere_model(0.15, 107, kSoft), SolverSettings{SolverKind::global});
      b.place(Mat3::Identity(), Vec3(0.32, 0.2, 0));
      if (paddle) {
        Obstacle p;
        p.name = "paddle";
        p.shape = BoxShape{Vec3(0.05, 0.1, 0.3)};
        p.motion.keyframes = {{0, Vec3(-1, 0.15, 0), Mat3::Identity()}, {2, Vec3(-1, 0.15, 0), Mat3::Identity()},
                              {2.5, Vec3(3.5, 0.15, 0), Mat3::Identity()}};
        world->add_obstacle(p);
      }
      int n = 0;
      for (; n < 115; ++n) ASSERT_FALSE(world->step().failed());
      if (sleep) {
        ASSERT_TRUE(world->asleep(0) && world->asleep(1));
      }
      if (!paddle) {
        Body& a = world->body(0);
        a.user_force.setZero(a.x.size());
        for (Index i = 0; i < a.num_nodes(); ++i) a.user_force[3 * i] = 300 * a.rest().mass[i];
      }
      for (; n < 160; ++n) {
        ASSERT_FALSE(world->step().failed());
        deepest[sleep] = std::max({deepest[sleep], world->penetration(0), world->penetration(1)});
        for (const ContactEvent& ev : world->contacts())
          if (ev.other_body >= 0 && ev.stage != ContactStage::end) {
            EXPECT_FALSE(world->asleep(0) || world->asleep(1)) << n;
          }
      }
    }
    std::printf("%s: deepest into the second ball %.2f mm asleep, %.2f mm with sleep off\n", paddle ? "paddle" : "user force",
                1e3 * deepest[1], 1e3 * deepest[0]);
    EXPECT_LT(deepest[1], deepest[0] + 1e-3);
  }
}

TEST(Sleep, AMovingObstacleWakesASleeperAndPushesIt) {
  auto world = ball_world(SolverKind::global);
  Obstacle pusher;
  pusher.name = "pusher";
  pusher.shape = BoxShape{Vec3(0.1, 0.2, 0.3)};
  pusher.pose.position = Vec3(-1.2, 0.25, 0);
  pusher.motion.velocity = Vec3(0.4, 0, 0);  // reaches the ball after about 2.3 s
  world->add_obstacle(pusher);
  const int steps = steps_until_asleep(*world, 0);
  ASSERT_GT(steps, 0) << "a moving obstacle far away keeps nothing awake";
  ASSERT_LT(steps, 120);
  const Real x0 = world->body(0).center_of_mass().x();
  bool woke = false;
  for (int n = steps; n < 240; ++n) {
    ASSERT_FALSE(world->step().failed());
    if (!world->asleep(0)) woke = true;
    EXPECT_TRUE(woke || world->body(0).center_of_mass().x() == x0);
  }
  EXPECT_TRUE(woke);
  EXPECT_GT(world->body(0).center_of_mass().x(), x0 + 0.3);  // pushed along
  EXPECT_LT(world->penetration(0), 0.05 * 0.15);
}

TEST(Sleep, AnIslandSleepsAsAWhole) {
  // Two balls side by side, touching; one is held by a drag (never quiet): neither sleeps. Let go,
  // both fall asleep in the same step.
  auto world = ball_world(SolverKind::global);
  Body& other = world->add_body("other", test::sphere_model(0.15, 107, kSoft), SolverSettings{SolverKind::global});
  other.place(Mat3::Identity(), Vec3(0.305, 0.2, 0));
  other.drag = NodeDrag{0, Vec3(0.305, 0.16, 0) + Vec3(other.x.segment<3>(0) - other.center_of_mass())};
  for (int n = 0; n < 180; ++n) {
    ASSERT_FALSE(world->step().failed());
    ASSERT_FALSE(world->asleep(0));
    ASSERT_FALSE(world->asleep(1));
  }
  EXPECT_LT(max_speed(world->body(0)), 0.01);  // quiet, but its island is not
  other.drag.reset();
  for (int n = 0; n < 300 && !world->asleep(0); ++n) {
    ASSERT_FALSE(world->step().failed());
    EXPECT_EQ(world->asleep(0), world->asleep(1));
  }
  EXPECT_TRUE(world->asleep(0));
  EXPECT_TRUE(world->asleep(1));
}

TEST(Sleep, ASquashingBallDoesNotSleepMidSquash) {
  auto world = ball_world(SolverKind::global);
  Body& ball = world->body(0);
  ball.place(Mat3::Identity(), Vec3(0, 1.0, 0));
  SquashStretchSettings squash;
  squash.squash_with = {"ground"};
  ball.squash_stretch = squash;
  bool squashed = false;
  int n = 0;
  for (; n < 600 && !world->asleep(0); ++n) {
    ASSERT_FALSE(world->step().failed());
    squashed = squashed || ball.squash_state.phase != SquashPhase::free;
    if (world->asleep(0)) {
      EXPECT_EQ(ball.squash_state.phase, SquashPhase::free);
    }
  }
  EXPECT_TRUE(squashed);
  EXPECT_TRUE(world->asleep(0));
}

TEST(Sleep, APileFallsAsleepTheSameWayOnAnyThreadCount) {
  std::vector<VecX> finals;
  std::vector<int> asleep_at;
  for (int threads : {1, 2}) {
    World world(WorldSettings{}, make_thread_pool_executor(threads));
    world.add_plane(GroundPlane{});
    test::add_box_walls(world, 0.36);
    const auto ball = test::sphere_model(0.15, 107, kSoft);
    for (int k = 0; k < 12; ++k) {
      const int layer = k / 4, i = (k / 2) % 2, j = k % 2;
      Body& b = world.add_body("ball" + std::to_string(k), ball, SolverSettings{SolverKind::global});
      b.place(Mat3::Identity(), Vec3(-0.17 + 0.34 * i + 0.03 * layer, 0.2 + 0.4 * layer, -0.17 + 0.34 * j));
    }
    int at = -1;
    Real deepest = 0;
    for (int n = 0; n < 600 && at < 0; ++n) {
      ASSERT_FALSE(world.step().failed());
      for (const Real d : world.penetrations()) deepest = std::max(deepest, d);
      if (world.num_asleep() == world.num_bodies()) at = n;
      // One island (they touch): all asleep or none.
      EXPECT_TRUE(world.num_asleep() == 0 || world.num_asleep() == world.num_bodies()) << n;
    }
    ASSERT_GT(at, 0) << "the pile never fell asleep";
    EXPECT_LT(deepest, 0.03 * 0.15);
    for (int n = 0; n < 30; ++n) {
      ASSERT_FALSE(world.step().failed());
      EXPECT_EQ(world.last_profile().solves, 0);
    }
    VecX all(0);
    for (Index b = 0; b < world.num_bodies(); ++b) {
      all.conservativeResize(all.size() + world.body(b).x.size());
      all.tail(world.body(b).x.size()) = world.body(b).x;
    }
    finals.push_back(all);
    asleep_at.push_back(at);
  }
  std::printf("the pile fell asleep after %.2f s\n", asleep_at[0] / 60.0);
  EXPECT_EQ(asleep_at[0], asleep_at[1]);
  EXPECT_EQ(finals[0], finals[1]);
}

TEST(Sleep, DisabledNothingSleeps) {
  WorldSettings settings;
  settings.sleep.enabled = false;
  auto world = ball_world(SolverKind::global, settings);
  EXPECT_EQ(steps_until_asleep(*world, 0, 300), -1);
  EXPECT_EQ(world->last_profile().sleeping_bodies, 0);
}

TEST(Sleep, SettingsAreChecked) {
  WorldSettings s;
  s.sleep.speed = -1;
  auto st = validate(s);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().field, "sleep.speed");
  s.sleep.speed = 0.01;
  s.sleep.time = std::nan("");
  st = validate(s);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().field, "sleep.time");
  s.sleep.time = 0;
  EXPECT_TRUE(validate(s));
}

}  // namespace
}  // namespace toonfem
