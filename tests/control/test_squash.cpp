// The squash on impact (DESIGN §4), for every solver.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "test_util.hpp"
#include "toonfem/control/squash.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

TEST(Squash, FactorIsOneAtTheThresholdMonotoneAndApproachesTheMinimum) {
  SquashStretchSettings p;
  EXPECT_EQ(squash_factor(p, 0.3), 1.0);
  EXPECT_EQ(squash_factor(p, p.squash_threshold), 1.0);
  Real previous = 1;
  for (Real v = 0.6; v < 300; v *= 1.3) {
    const Real q = squash_factor(p, v);
    EXPECT_LT(q, previous);
    EXPECT_GT(q, p.min_squash);
    previous = q;
  }
  EXPECT_NEAR(squash_factor(p, 1e8), p.min_squash, 1e-6);
}

Vec3 spin_of(const Body& body) {
  const Vec3 c = body.center_of_mass(), vc = body.com_velocity();
  Vec3 L = Vec3::Zero();
  Mat3 I = Mat3::Zero();
  for (Index i = 0; i < body.num_nodes(); ++i) {
    const Vec3 r = node(body.x, i) - c;
    L += body.rest().mass[i] * r.cross(Vec3(node(body.v, i) - vc));
    I += body.rest().mass[i] * (r.squaredNorm() * Mat3::Identity() - r * r.transpose());
  }
  return I.inverse() * L;
}

struct Drop {
  Real min_height_ratio = 1e9, max_width_ratio = 0, impact_speed = 0, target = 1, rebound = 0;
  bool squashed = false;
  Vec3 spin_before = Vec3::Zero(), spin_after = Vec3::Zero();
};

Drop drop(SolverKind kind, bool squashable, bool hold_spin = true, Vec3 spin = Vec3::Zero()) {
  World world;
  GroundPlane ground;
  ground.name = "ground";
  world.add_plane(ground);
  Material m;
  m.young_modulus = 1e6;  // stiff enough that the elastic impact squash is small
  auto rest = test::sphere_model(0.5, 720, m);
  Body& body = world.add_body("ball", rest, SolverSettings{kind});
  body.place(Mat3::Identity(), Vec3(0, 2, 0));
  body.set_rigid_velocity(Vec3::Zero(), spin);
  SquashStretchSettings p;
  p.hold_spin = hold_spin;
  p.max_stretch = 1.0;  // isolate the squash
  if (squashable) p.squash_with = {"ground"};
  body.squash_stretch = p;
  const Vec3 rest_size = body.bounds().sizes();
  Drop d;
  bool released = false;
  for (int n = 0; n < 120; ++n) {
    const SquashPhase before = body.squash_state.phase;
    if (before == SquashPhase::free && !d.squashed) d.spin_before = spin_of(body);
    EXPECT_FALSE(world.step().failed());
    const SquashState& st = body.squash_state;
    if (st.phase != SquashPhase::free && !released) {  // the first squash (the ball bounces again, lower)
      d.squashed = true;
      d.target = st.target;
      d.impact_speed = st.impact_speed;
      const Vec3 size = body.bounds().sizes();
      d.min_height_ratio = std::min(d.min_height_ratio, size.y() / rest_size.y());
      d.max_width_ratio = std::max(d.max_width_ratio, size.x() / rest_size.x());
    }
    // The rebound is the centre's take-off speed: the largest upward velocity of the squash (once
    // off the ground it decelerates under gravity; the release no longer holds it at e·vn).
    if (st.phase != SquashPhase::free && !released) d.rebound = std::max(d.rebound, body.com_velocity().y());
    if (before == SquashPhase::release && st.phase == SquashPhase::free && !released) {
      released = true;
      d.spin_after = spin_of(body);
    }
  }
  return d;
}

class SquashSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(SquashSolvers, ABallDroppedOnSquashableGroundSquashesAndReboundsWithTheRestitution) {
  const Drop d = drop(GetParam(), true);
  ASSERT_TRUE(d.squashed);
  std::printf("%s: impact %.2f m/s, q %.3f, min height %.3f of rest, max width %.3f, rebound %.2f m/s (e·vn %.2f)\n",
              std::string(to_string(GetParam())).c_str(), d.impact_speed, d.target, d.min_height_ratio, d.max_width_ratio,
              d.rebound, 0.8 * d.impact_speed);
  EXPECT_GT(d.impact_speed, 5.0);  // dropped from 1.5 m above the ground: √(2 g 1.5) = 5.4 m/s
  EXPECT_NEAR(d.min_height_ratio, d.target, 0.15 * d.target);
  EXPECT_GT(d.max_width_ratio, 1.02);
  EXPECT_NEAR(d.rebound, 0.8 * d.impact_speed, 0.1 * 0.8 * d.impact_speed);
}

TEST_P(SquashSolvers, GroundNotListedInSquashWithGivesNoSquash) {
  const Drop d = drop(GetParam(), false);
  EXPECT_FALSE(d.squashed);
}

TEST_P(SquashSolvers, HoldSpinKeepsTheAngularVelocityThroughTheSquash) {
  const Vec3 spin(0, 0, 4);
  const Drop held = drop(GetParam(), true, true, spin);
  ASSERT_TRUE(held.squashed);
  EXPECT_LT((held.spin_after - held.spin_before).norm(), 0.1 * held.spin_before.norm())
      << "before " << held.spin_before.transpose() << " after " << held.spin_after.transpose();
}

INSTANTIATE_TEST_SUITE_P(Solvers, SquashSolvers, ::testing::ValuesIn(test::kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

}  // namespace
}  // namespace toonfem
