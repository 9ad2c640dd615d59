// What World::step refuses to step (StepCode::invalid_input): state vectors of the wrong size,
// settings their validate() rejects, a world time that is not a number, obstacles that are not
// what they say. Each names the body or obstacle and the field, and leaves everything as it was;
// once mended, the next step runs.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "test_util.hpp"
#include "toonfem/control/goal_shapes.hpp"
#include "toonfem/world/world.hpp"
#include "world/failure_message.hpp"

namespace toonfem {
namespace {

constexpr Real kNaN = std::numeric_limits<Real>::quiet_NaN();

struct Broken {
  const char* what;                     ///< a word the message must hold (the field)
  std::function<void(World&, Body&)> break_it, mend_it;
  Index body = 1;                       ///< the body the status names (−1: the world or an obstacle)
};

std::vector<Broken> broken_inputs() {
  return {
      {"'b': x", [](World&, Body& b) { b.x.resize(3); }, [](World&, Body& b) {
         b.x.resize(3 * b.num_nodes());
         b.place(Mat3::Identity(), Vec3(1, 1, 0));
       }},
      {"'b': v", [](World&, Body& b) { b.v.resize(0); }, [](World&, Body& b) { b.v.setZero(b.x.size()); }},
      {"'b': user_force", [](World&, Body& b) { b.user_force.setZero(6); }, [](World&, Body& b) { b.user_force.resize(0); }},
      {"'b': fixed", [](World&, Body& b) { b.fixed.assign(3, 0); }, [](World&, Body& b) { b.fixed.assign(b.num_nodes(), 0); }},
      {"'b': control_strain", [](World&, Body& b) { b.control_strain.assign(3, Vec6::Zero()); },
       [](World&, Body& b) { b.control_strain.clear(); }},
      {"'b': squash_stretch", [](World&, Body& b) { b.squash_stretch.emplace().min_squash = kNaN; },
       [](World&, Body& b) { b.squash_stretch.reset(); }},
      {"'b': goals: poses[1].time",
       [](World&, Body& b) {
         b.goals.poses = {scaled_pose(b.rest(), 0, Vec3::Ones()), scaled_pose(b.rest(), kNaN, Vec3(1, 0.5, 1))};
       },
       [](World&, Body& b) { b.goals.poses.clear(); }},
      {"'b': goals: poses[0].targets",
       [](World&, Body& b) {
         b.goals.poses = {scaled_pose(b.rest(), 0, Vec3::Ones())};
         b.goals.poses[0].targets.resize(6);
       },
       [](World&, Body& b) { b.goals.poses.clear(); }},
      {"time_step", [](World& w, Body&) { w.set_time_step(-1.0 / 60); }, [](World& w, Body&) { w.set_time_step(1.0 / 60); }, -1},
      {"time is not finite", [](World& w, Body&) { w.set_time(kNaN); }, [](World& w, Body&) { w.set_time(0); }, -1},
      {"obstacle 'ground': normal",
       [](World& w, Body&) { std::get<PlaneShape>(w.obstacles()[0].shape).normal.setZero(); },
       [](World& w, Body&) { std::get<PlaneShape>(w.obstacles()[0].shape).normal = Vec3::UnitY(); }, -1},
      {"obstacle 'ground': rotation", [](World& w, Body&) { w.obstacles()[0].pose.rotation *= 2; },
       [](World& w, Body&) { w.obstacles()[0].pose.rotation.setIdentity(); }, -1},
  };
}

TEST(StepInput, EachBrokenInputIsRefusedNamedAndLeavesTheWorldAsItWas) {
  for (const Broken& c : broken_inputs()) {
    SCOPED_TRACE(c.what);
    World world;
    world.add_plane(GroundPlane{});
    Body& a = world.add_body("a", test::sphere_model(0.3, 156));
    Body& b = world.add_body("b", test::sphere_model(0.3, 156));
    a.place(Mat3::Identity(), Vec3(-1, 1, 0));
    b.place(Mat3::Identity(), Vec3(1, 1, 0));
    for (int n = 0; n < 3; ++n) ASSERT_TRUE(world.step().ok());
    c.break_it(world, b);
    const VecX a_x = a.x;
    const Real t = world.time();
    const StepStatus s = world.step();
    EXPECT_EQ(s.code, StepCode::invalid_input) << s.message;
    EXPECT_TRUE(s.failed());
    EXPECT_EQ(s.body, c.body);
    EXPECT_NE(s.message.find(c.what), std::string::npos) << s.message;
    EXPECT_EQ(a.x, a_x) << "nothing was stepped";
    if (std::isfinite(t)) {
      EXPECT_EQ(world.time(), t);
    }
    EXPECT_STREQ(to_string(s.code), "invalid_input");
    c.mend_it(world, b);
    const StepStatus mended = world.step();
    EXPECT_TRUE(mended.ok()) << mended.message;
    EXPECT_TRUE(a.finite() && b.finite());
  }
}

TEST(StepInput, ASolverThatCannotBeSetUpIsNamedWithItsMaterialAndTheStep) {
  Material m;
  m.young_modulus = 1e20;
  const std::string definite = detail::solver_setup_failure(m, 1.0 / 60, "the matrix is not positive definite (CHOLMOD status 1)");
  for (const char* word : {"could not set up its solver (the matrix is not positive definite (CHOLMOD status 1))",
                           "too stiff or too light for the time step?", "young_modulus 1e+20 Pa", "density 1e+03 kg/m³", "time step 0.0167 s"})
    EXPECT_NE(definite.find(word), std::string::npos) << word << " in: " << definite;
  const std::string other = detail::solver_setup_failure(m, 1.0 / 60, "ordering the node graph failed (CHOLMOD status -2)");
  EXPECT_EQ(other.find("too stiff"), std::string::npos) << other;
  EXPECT_NE(other.find("young_modulus 1e+20 Pa"), std::string::npos) << other;
}

TEST(StepInput, AMaterialFarStifferThanDiamondFailsNamedOrRunsNeverCrashes) {
  // E = 1e20 and 1e24 Pa (diamond: 1.2e12): at h = 1/60 s the mass is at or below round-off
  // against the stiffness, and whether a factorisation finds its matrix not positive definite
  // depends on the machine's round-off (on this one, element and split fail at 1e20). Every
  // outcome is a status: the step runs, or it fails naming the body, its material and the step
  // with the body's state restored.
  for (const Real E : {1e20, 1e24})
    for (const SolverKind kind : test::kAllSolvers) {
      SCOPED_TRACE(std::string(to_string(kind)) + " at E = " + std::to_string(E));
      Material m;
      m.young_modulus = E;
      World world;
      world.add_plane(GroundPlane{});
      Body& b = world.add_body("stiff", test::sphere_model(0.5, 300, m), SolverSettings{kind});
      b.place(Mat3::Identity(), Vec3(0, 1, 0));
      for (int n = 0; n < 3; ++n) {
        const VecX x = b.x;
        const StepStatus s = world.step();
        EXPECT_TRUE(b.finite());
        if (!s.failed()) continue;
        EXPECT_EQ(s.body, 0);
        EXPECT_NE(s.message.find("body 'stiff'"), std::string::npos) << s.message;
        if (s.code == StepCode::solver_failed) {
          EXPECT_NE(s.message.find("could not set up its solver"), std::string::npos) << s.message;
          EXPECT_NE(s.message.find("young_modulus"), std::string::npos) << s.message;
        }
        EXPECT_EQ(b.x, x) << "its state was restored";
        break;
      }
    }
}

TEST(StepInput, GoalTargetsAtATimeThatIsNotANumberAreTheFirstPoses) {
  const auto rest = test::sphere_model(0.3, 156);
  GoalShapes goals;
  goals.poses = {scaled_pose(*rest, 0, Vec3::Ones()), scaled_pose(*rest, 1, Vec3(1, 0.5, 1))};
  EXPECT_EQ(goal_targets(goals, kNaN), goals.poses[0].targets);
  EXPECT_EQ(goal_targets(goals, 5), goals.poses[1].targets);
  EXPECT_TRUE(validate(goals, rest->num_nodes()).ok());
  goals.strength = 2;
  EXPECT_FALSE(validate(goals, rest->num_nodes()).ok());
}

}  // namespace
}  // namespace toonfem
