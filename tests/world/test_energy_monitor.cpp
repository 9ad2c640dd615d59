// StepCode::energy_growth (issue 11): a body whose energy grows without an external source is
// reported, by name, and the step is kept; ordinary motion (falling, bouncing, resting, spinning)
// is never reported.
#include <gtest/gtest.h>

#include "test_util.hpp"

namespace toonfem {
namespace {

class EnergyMonitorSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(EnergyMonitorSolvers, ABallFallingBouncingAndRestingIsNeverReported) {
  World world;
  GroundPlane ground;
  ground.name = "ground";
  world.add_plane(ground);
  Body& ball = world.add_body("ball", test::sphere_model(0.5, 384), SolverSettings{GetParam()});
  ball.place(Mat3::Identity(), Vec3(0, 1.5, 0));
  ball.set_rigid_velocity(Vec3(1, 0, 0), Vec3(0, 0, 3));
  for (int n = 0; n < 300; ++n) {
    const StepStatus s = world.step();
    ASSERT_NE(s.code, StepCode::energy_growth) << "step " << n << ": " << s.message;
    ASSERT_FALSE(s.failed());
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, EnergyMonitorSolvers, ::testing::ValuesIn(test::kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(EnergyMonitor, ABodyThatGainsEnergyWithoutASourceIsReportedByNameAndKept) {
  World world;
  world.add_body("quiet", test::sphere_model(0.5, 156)).place(Mat3::Identity(), Vec3(-3, 2, 0));
  Body& ball = world.add_body("pumped", test::sphere_model(0.5, 156));
  ball.place(Mat3::Identity(), Vec3(3, 2, 0));
  ball.set_rigid_velocity(Vec3(1, 0, 0), Vec3::Zero());
  // An integration that adds energy: 5% more speed after every step, from nowhere.
  StepStatus reported;
  int at = -1;
  for (int n = 0; n < 40 && at < 0; ++n) {
    const StepStatus s = world.step();
    ball.v *= 1.05;
    if (s.code == StepCode::energy_growth) reported = s, at = n;
  }
  ASSERT_GE(at, 0) << "never reported";
  EXPECT_LE(at, 21);
  EXPECT_EQ(reported.body, 1);
  EXPECT_NE(reported.message.find("'pumped'"), std::string::npos) << reported.message;
  EXPECT_FALSE(reported.failed()) << "reported, not a failure: the step is kept";
  EXPECT_STREQ(to_string(StepCode::energy_growth), "energy_growth");
}

TEST(EnergyMonitor, UserForcesAreAnExternalSource) {
  World world(WorldSettings{.gravity = Vec3::Zero()});
  Body& ball = world.add_body("pushed", test::sphere_model(0.5, 156));
  ball.place(Mat3::Identity(), Vec3::Zero());
  ball.user_force = VecX::Constant(ball.x.size(), 0.0);
  for (Index i = 0; i < ball.num_nodes(); ++i) node(ball.user_force, i) = Vec3(50, 0, 0) * ball.rest().mass[i];
  for (int n = 0; n < 60; ++n) EXPECT_NE(world.step().code, StepCode::energy_growth) << n;
  EXPECT_GT(ball.kinetic_energy(), 1.0);
}

TEST(EnergyMonitor, AUserForceSetBetweenStepsIsASourceAndTheWorkOfOneIsCountedNotExcused) {
  // The monitor keeps a body's positions only while a user force acts on it. A force the user
  // sets between steps (no positions kept) must not read as energy from nowhere; a pushed body
  // that also gains energy from nowhere must still be reported: the force's work is counted.
  World world(WorldSettings{.gravity = Vec3::Zero()});
  Body& late = world.add_body("pushed later", test::sphere_model(0.5, 156));
  late.place(Mat3::Identity(), Vec3(-3, 0, 0));
  Body& pumped = world.add_body("pushed and pumped", test::sphere_model(0.5, 156));
  pumped.place(Mat3::Identity(), Vec3(3, 0, 0));
  const auto push = [](Body& b, Real a) {
    b.user_force = VecX::Zero(b.x.size());
    for (Index i = 0; i < b.num_nodes(); ++i) node(b.user_force, i) = Vec3(a, 0, 0) * b.rest().mass[i];
  };
  push(pumped, 5);
  int reported_pumped = -1;
  for (int n = 0; n < 60; ++n) {
    if (n == 10) push(late, 50);
    if (n == 30) late.user_force.setZero();
    const StepStatus s = world.step();
    if (n > 0) pumped.v *= 1.05;
    if (s.code == StepCode::energy_growth) {
      EXPECT_EQ(s.body, 1) << "step " << n << ": " << s.message;
      if (reported_pumped < 0) reported_pumped = n;
    }
  }
  EXPECT_GE(reported_pumped, 0) << "a user force excused the energy from nowhere";
  EXPECT_GT(late.kinetic_energy(), 1.0);
}

}  // namespace
}  // namespace toonfem
