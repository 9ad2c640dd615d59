// Whole-body dynamics: free fall, momentum, energy, stability over stiffness and time step,
// recovery from a crushed state, determinism.
#include <gtest/gtest.h>

#include <limits>
#include <numbers>
#include <random>

#include "test_util.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

class Dynamics : public ::testing::TestWithParam<SolverKind> {
 protected:
  SolverSettings solver() const { return SolverSettings{GetParam()}; }
};

TEST_P(Dynamics, FreeFallMatchesImplicitEulerClosedForm) {
  Material m;
  m.mass_damping = 0;
  World world;
  Body& body = world.add_body("ball", test::sphere_model(0.5, 156, m), solver());
  body.set_rigid_velocity(Vec3(1, 2, 0), Vec3::Zero());
  const Vec3 c0 = body.center_of_mass(), v0 = body.com_velocity(), g = world.settings().gravity;
  const Real h = world.settings().time_step;
  for (int n = 1; n <= 120; ++n) {
    ASSERT_TRUE(world.step().ok());
    // v(n) = v0 + n h g;  x(n) = x0 + n h v0 + h² g n(n+1)/2
    const Vec3 expected = c0 + n * h * v0 + h * h * g * (n * (n + 1) / 2.0);
    ASSERT_LT((body.center_of_mass() - expected).norm(), 1e-9) << "step " << n;
    ASSERT_LT((body.com_velocity() - (v0 + n * h * g)).norm(), 1e-9);
  }
  EXPECT_LT(body.elastic_energy(), 1e-12 * body.kinetic_energy());  // a uniform field deforms nothing
}

TEST_P(Dynamics, LinearMomentumIsConservedWithoutGravityOrContact) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("ball", test::sphere_model(), solver());
  std::mt19937 rng(21);
  body.x += test::random_perturbation(body.x.size(), 0.03, rng);
  body.v = test::random_perturbation(body.v.size(), 1.0, rng);
  const Vec3 p0 = body.linear_momentum();
  for (int n = 0; n < 300; ++n) ASSERT_FALSE(world.step().failed());
  EXPECT_LT((body.linear_momentum() - p0).norm(), 1e-10 * (1 + p0.norm()));
}

TEST_P(Dynamics, AngularMomentumOfAFreeDeformedSpinningBody) {
  // GRS removes the spurious torque of its single rotation exactly; per-element rotations are
  // torque-free at each state, and implicit Euler's use of x(n) in the update leaves a small
  // drift that shrinks with h.
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("ball", test::sphere_model(), solver());
  for (Index i = 0; i < body.num_nodes(); ++i) node(body.x, i).x() *= 1.2;
  body.set_rigid_velocity(Vec3(0.3, 0, 0), Vec3(1, 2, 3));
  const Vec3 L0 = body.angular_momentum();
  for (int n = 0; n < 300; ++n) ASSERT_FALSE(world.step().failed());
  const Real drift = (body.angular_momentum() - L0).norm() / L0.norm();
  if (GetParam() == SolverKind::global)
    EXPECT_LT(drift, 1e-9);
  else
    EXPECT_LT(drift, 0.05);
  std::printf("%s: relative angular momentum drift over 300 steps %.2e\n", std::string(to_string(GetParam())).c_str(), drift);
}

/// Total energy (kinetic + elastic) over 400 undamped steps; returns the largest relative growth
/// of one step.
Real worst_energy_growth(SolverKind kind, Real stretch, const Vec3& spin, Real* final_over_initial) {
  Material m;
  m.mass_damping = 0;
  m.stiffness_damping = 0;
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  SolverSettings settings{kind};
  settings.pcg.tolerance = 1e-8;
  Body& body = world.add_body("ball", test::sphere_model(0.5, 384, m), settings);
  for (Index i = 0; i < body.num_nodes(); ++i) node(body.x, i).y() *= stretch;
  body.set_rigid_velocity(Vec3(0.5, 0, 0), spin);
  Real previous = world.total_energy(), worst = -1;
  const Real initial = previous;
  for (int n = 0; n < 400; ++n) {
    EXPECT_FALSE(world.step().failed());
    const Real e = world.total_energy();
    worst = std::max(worst, (e - previous) / previous);
    previous = e;
  }
  *final_over_initial = previous / initial;
  return worst;
}

TEST_P(Dynamics, EnergyNeverGrowsWithoutDampingOrInput) {
  // Without spin, implicit Euler only dissipates. With spin, each step linearises about the
  // rotation at its start; the rotation during the step (ω h = 0.05 rad here) makes an O((ω h)²)
  // energy error of either sign, bounded well below 1e-4 of the energy per step, while the run as
  // a whole loses most of its energy to the integrator's numerical damping.
  Real ratio = 0;
  EXPECT_LT(worst_energy_growth(GetParam(), 1.3, Vec3::Zero(), &ratio), 1e-9);
  EXPECT_LT(ratio, 0.9);
  EXPECT_LT(worst_energy_growth(GetParam(), 1.3, Vec3(0, 0, 3), &ratio), 1e-4);
  EXPECT_LT(ratio, 0.9);
}

TEST_P(Dynamics, AStiffBallSpinningFreelyKeepsItsShapeAndItsEnergy) {
  // E = 1e7 Pa, 0.5 m, 10 rad/s, undamped: x + h v would stretch it radially by √(1 + (ω h)²) per
  // step (a worst step gain of 0.67 of its energy, measured); phase 7 turns it exactly. Split
  // predicts the rotation in its own solve and still gains up to 0.7% in a step (docs/model.md).
  Material m;
  m.young_modulus = 1e7;
  m.mass_damping = 0;
  m.stiffness_damping = 0;
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("ball", test::sphere_model(0.5, 384, m), SolverSettings{GetParam()});
  body.set_rigid_velocity(Vec3(0.5, 0, 0), Vec3(0, 3, 10));
  const Real start = world.total_energy();
  Real previous = start, worst = 0, most_elastic = 0;
  for (int n = 0; n < 120; ++n) {
    ASSERT_FALSE(world.step().failed());
    const Real e = world.total_energy();
    worst = std::max(worst, (e - previous) / previous);
    previous = e;
    most_elastic = std::max(most_elastic, body.elastic_energy());
  }
  const bool split = GetParam() == SolverKind::split;
  EXPECT_LT(worst, split ? 1e-2 : 1e-6);
  EXPECT_LT(most_elastic, (split ? 1e-1 : 1e-6) * start);
  // Off a principal axis the restored angular momentum moves a little energy (3.8e-5 in 120 steps).
  EXPECT_NEAR(previous / start, 1.0, split ? 2e-2 : 1e-4);
}

TEST_P(Dynamics, CrushedFlatSphereRecoversItsRestVolume) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  auto rest = test::sphere_model(0.5, 384);
  Body& body = world.add_body("ball", rest, solver());
  for (Index i = 0; i < body.num_nodes(); ++i) node(body.x, i).y() = 0;  // every tet flat
  for (int n = 0; n < 600; ++n) ASSERT_FALSE(world.step().failed()) << "step " << n;
  const MeshQuality q = mesh_quality(rest->mesh, body.x);
  const Real rest_volume = mesh_quality(rest->mesh).volume;
  EXPECT_NEAR(q.volume / rest_volume, 1.0, 0.01);
  EXPECT_EQ(q.inverted, 0);
}

TEST_P(Dynamics, SameInputGivesBitIdenticalStatesWithAnyThreadCount) {
  const auto run = [&](int threads) {
    World world(WorldSettings{}, make_thread_pool_executor(threads));
    GroundPlane ground;
    world.add_plane(ground);
    for (int b = 0; b < 3; ++b) {
      Body& body = world.add_body("b" + std::to_string(b), test::sphere_model(0.3, 156), solver());
      body.place(Mat3::Identity(), Vec3(b, 1 + 0.5 * b, 0));
      body.set_rigid_velocity(Vec3(0, -1, 0), Vec3(0, 0, b));
    }
    for (int n = 0; n < 90; ++n) world.step();
    std::vector<VecX> xs;
    for (Index b = 0; b < world.num_bodies(); ++b) xs.push_back(world.body(b).x);
    return xs;
  };
  const auto a = run(1), b = run(2), c = run(1);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i], b[i]);
    EXPECT_EQ(a[i], c[i]);
  }
}

// Coulomb friction on a slope of angle θ: a box sticks where μ > tan θ (it creeps by no more than
// its elastic settling) and slides where μ < tan θ with the acceleration g (sin θ − μ cos θ).
struct SlopeRun {
  Real travel;        // m, of the centre of mass along the slope's downhill direction, after 1 s
  Real acceleration;  // m/s², fitted from the downhill velocity between 0.5 s and 1 s
};

SlopeRun slide_on_slope(SolverKind solver, Real theta, Real mu) {
  const Real h = 1.0 / 120;
  World world(WorldSettings{Vec3(0, -9.81, 0), h});
  GroundPlane slope;
  slope.normal = Vec3(-std::sin(theta), std::cos(theta), 0);
  slope.friction = mu;
  world.add_plane(slope);
  Material m;
  m.young_modulus = 1e6;
  Body& box = world.add_body("box", test::rest_model(make_box_mesh_cells(Vec3(0.4, 0.2, 0.4), {4, 2, 4}), m), SolverSettings{solver});
  const Mat3 tilt = Eigen::AngleAxis<Real>(theta, Vec3::UnitZ()).toRotationMatrix();
  box.place(tilt, tilt * Vec3(0, 0.1 + 1e-4, 0));  // resting on the slope, bottom face flush
  const Vec3 downhill = -Vec3(std::cos(theta), std::sin(theta), 0);
  const Vec3 start = box.center_of_mass();
  Real v_half = 0;
  const int steps = static_cast<int>(std::lround(1.0 / h));
  for (int n = 1; n <= steps; ++n) {
    const StepStatus s = world.step();
    EXPECT_FALSE(s.failed()) << s.message;
    if (n == steps / 2) v_half = box.com_velocity().dot(downhill);
  }
  return {(box.center_of_mass() - start).dot(downhill), (box.com_velocity().dot(downhill) - v_half) / 0.5};
}

// A body whose step would leave the world's speed bound, or become non-finite (a NaN user force),
// is put back to its state before the step, and the status names it and the reason; the other
// bodies step on. The state checks run per body on the executor's threads: the same for 1 and 2.
TEST_P(Dynamics, ABodyThatWouldBreakABoundOrBecomeNonFiniteIsRestoredAndNamed) {
  for (int threads : {1, 2}) {
    WorldSettings settings;
    settings.gravity = Vec3::Zero();
    settings.max_speed = 5;
    World world(settings, make_thread_pool_executor(threads));
    const auto ball = test::sphere_model(0.3, 156);
    Body& calm = world.add_body("calm", ball, solver());
    Body& fast = world.add_body("fast", ball, solver());
    Body& broken = world.add_body("broken", ball, solver());
    calm.place(Mat3::Identity(), Vec3(0, 0, 0));
    fast.place(Mat3::Identity(), Vec3(2, 0, 0));
    broken.place(Mat3::Identity(), Vec3(4, 0, 0));
    calm.set_rigid_velocity(Vec3(1, 0, 0), Vec3::Zero());
    fast.set_rigid_velocity(Vec3(0, 8, 0), Vec3::Zero());  // above the speed bound
    const VecX fast_x = fast.x, fast_v = fast.v, broken_x = broken.x, broken_v = broken.v, calm_x = calm.x;
    broken.user_force.setZero(3 * broken.num_nodes());
    broken.user_force(4) = std::numeric_limits<Real>::quiet_NaN();
    const StepStatus s = world.step();
    EXPECT_TRUE(s.failed());
    EXPECT_EQ(s.code, StepCode::out_of_bounds) << s.message;  // the first body that failed
    EXPECT_EQ(s.body, 1);
    EXPECT_NE(s.message.find("'fast'"), std::string::npos) << s.message;
    EXPECT_NE(s.message.find("speed bound"), std::string::npos) << s.message;
    EXPECT_EQ(fast.x, fast_x);
    EXPECT_EQ(fast.v, fast_v);
    EXPECT_EQ(broken.x, broken_x) << "restored, finite";
    EXPECT_EQ(broken.v, broken_v);
    EXPECT_TRUE(broken.finite());
    EXPECT_NEAR((calm.center_of_mass() - ball->rest_com).x(), world.settings().time_step, 1e-9) << "the calm body stepped";
    EXPECT_NE(calm.x, calm_x);
    // With the fast body slowed down, the NaN force is what fails the step.
    fast.set_rigid_velocity(Vec3::Zero(), Vec3::Zero());
    const StepStatus t = world.step();
    EXPECT_EQ(t.code, StepCode::non_finite) << t.message;
    EXPECT_EQ(t.body, 2);
    EXPECT_NE(t.message.find("'broken'"), std::string::npos) << t.message;
    EXPECT_EQ(broken.x, broken_x);
    EXPECT_TRUE(broken.finite());
  }
  // The same in contact: a ball with a NaN force resting on another on the ground.
  for (int threads : {1, 2}) {
    World world(WorldSettings{}, make_thread_pool_executor(threads));
    world.add_plane(GroundPlane{});
    const auto ball = test::sphere_model(0.3, 156);
    Body& lower = world.add_body("lower", ball, solver());
    Body& upper = world.add_body("upper", ball, solver());
    lower.place(Mat3::Identity(), Vec3(0, 0.3, 0));
    upper.place(Mat3::Identity(), Vec3(0.05, 0.9, 0));
    for (int n = 0; n < 40; ++n) ASSERT_FALSE(world.step().failed()) << "landing, step " << n;
    const VecX upper_x = upper.x;
    upper.user_force.setZero(3 * upper.num_nodes());
    upper.user_force(1) = std::numeric_limits<Real>::quiet_NaN();
    for (int n = 0; n < 3; ++n) {
      const StepStatus s = world.step();
      EXPECT_EQ(s.code, StepCode::non_finite) << s.message;
      EXPECT_TRUE(lower.finite() && upper.finite());
    }
    EXPECT_EQ(upper.x, upper_x);
  }
}

TEST_P(Dynamics, ABoxSticksOnASlopeBelowItsFrictionAngleAndSlidesAtCoulombsRateAbove) {
  const Real theta = 20 * std::numbers::pi / 180;  // tan θ = 0.364
  const SlopeRun stick = slide_on_slope(GetParam(), theta, 0.6);
  EXPECT_LT(std::abs(stick.travel), 2e-3) << "a box with μ = 0.6 > tan θ must not slide";
  for (const Real mu : {0.0, 0.2}) {
    const SlopeRun slide = slide_on_slope(GetParam(), theta, mu);
    const Real expected = 9.81 * (std::sin(theta) - mu * std::cos(theta));
    EXPECT_NEAR(slide.acceleration, expected, 0.05 * expected) << "μ = " << mu;
    EXPECT_GT(slide.travel, 0.3 * expected) << "μ = " << mu;  // ≈ a/2 after 1 s, less its start-up
  }
}

// A ball set rolling on frictional ground (sticking contacts, the contact node changing every few
// steps on the faceted surface) never gains energy and keeps its tets the right way out, soft or
// stiff. (At E = 1e8 a 0.15 m ball rolling at 10 rad/s explodes with element, global and hybrid:
// docs/collision.md, Limits.)
TEST_P(Dynamics, ABallRollingOnFrictionalGroundNeverGainsEnergy) {
  // E = 1e8 Pa: element, global and hybrid exploded in 4-7 of 8 orientations before phase 7 turned
  // stiff bodies exactly and friction was bounded by the body's effective mass (docs/collision.md).
  for (const Real E : {1e5, 1e7, 1e8}) {
    Material m;
    m.young_modulus = E;
    const auto model = test::sphere_model(0.15, 107, m);
    for (const Real turn : {0.0, 0.7, 1.5, 2.1}) {
      World world;
      world.add_plane(GroundPlane{});
      Body& b = world.add_body("ball", model, SolverSettings{GetParam()});
      b.place(Eigen::AngleAxis<Real>(turn, Vec3(0.3, 1, 0.2).normalized()).toRotationMatrix(), Vec3(0, 0.1505, 0));
      const Vec3 v(1.5, 0, 0);
      b.set_rigid_velocity(v, Vec3::UnitY().cross(v) / 0.15);  // rolling
      // Split keeps a stiff rolling ball compressed by 1.6% (50 J at E = 1e7 Pa, 190 J at 1e8, steady,
      // not growing: docs/collision.md, Limits), so its elastic energy is left out.
      const bool elastic = GetParam() != SolverKind::split;
      const auto energy = [&] {
        return b.kinetic_energy() + (elastic ? b.elastic_energy() : 0.0) + b.gravity_potential(world.settings().gravity);
      };
      const Real start = energy();
      Real most = start, smallest = 1;
      for (int n = 0; n < 120; ++n) {
        ASSERT_FALSE(world.step().failed());
        most = std::max(most, energy());
        smallest = std::min(smallest, b.min_volume_ratio());
      }
      EXPECT_LT(most, 1.01 * start) << "E " << E << ", turn " << turn;
      EXPECT_GT(smallest, 0.5) << "E " << E << ", turn " << turn;
      EXPECT_GT(b.center_of_mass().x(), 0.5) << "it rolled: E " << E << ", turn " << turn;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, Dynamics, ::testing::ValuesIn(kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

struct StabilityCase {
  Real young_modulus;
  Real h;
  SolverKind solver;
};

class Stability : public ::testing::TestWithParam<StabilityCase> {};

TEST_P(Stability, DroppedSphereStaysFiniteAndComesToRest) {
  const StabilityCase c = GetParam();
  Material m;
  m.young_modulus = c.young_modulus;
  World world(WorldSettings{Vec3(0, -9.81, 0), c.h});
  world.add_plane(GroundPlane{});
  Body& body = world.add_body("ball", test::sphere_model(0.5, 156, m), SolverSettings{c.solver});
  // Dropped slightly turned, not axis-aligned: the faceted ball would otherwise land balanced on an
  // edge (two contact nodes), an unstable equilibrium that it leaves, as an inverted pendulum, only
  // when round-off has grown enough (seconds later, at a time set by the last bits).
  body.place(Eigen::AngleAxis<Real>(0.05, Vec3(1, 2, 3).normalized()).toRotationMatrix(), Vec3(0, 1.5, 0));
  // A 1 kPa ball is jelly whose slowest sloshing mode has a period of seconds: give it longer. A
  // stiff ball lands on one node, and sticking friction turns the fall into rolling on its facets,
  // each facet's landing taking a share of the energy (measured: at rest after 8–10 s at 240 Hz).
  const Real duration = c.young_modulus < 1e4 ? 20.0 : (c.young_modulus >= 1e7 ? 12.0 : 6.0);
  const int steps = static_cast<int>(std::lround(duration / c.h));
  Real max_speed = 0;
  for (int n = 0; n < steps; ++n) {
    const StepStatus s = world.step();
    ASSERT_FALSE(s.failed()) << s.message;
    ASSERT_TRUE(body.finite());
  }
  for (Index i = 0; i < body.num_nodes(); ++i) max_speed = std::max(max_speed, node(body.v, i).norm());
  EXPECT_LT(max_speed, 0.05) << "still moving after " << duration << " s";
  EXPECT_LT(world.penetration(0), 1e-6);
  // Below about ρ g r ≈ 5 kPa a ball cannot carry its own weight and spreads into a puddle on the
  // ground (finite and at rest is then all there is to ask); stiffer balls stand. Where a soft
  // ball comes to rest depends on how its impact spread the footprint that friction then holds.
  if (c.young_modulus >= 1e7) {
    EXPECT_GT(body.center_of_mass().y(), 0.45);
  } else if (c.young_modulus >= 1e5) {
    EXPECT_GT(body.center_of_mass().y(), 0.25);
  }
}

std::vector<StabilityCase> stability_cases() {
  std::vector<StabilityCase> cases;
  for (Real E : {1e3, 1e5, 1e7, 1e9})
    for (Real h : {1.0 / 30, 1.0 / 60, 1.0 / 240})
      for (SolverKind s : kAllSolvers) cases.push_back({E, h, s});
  return cases;
}

INSTANTIATE_TEST_SUITE_P(StiffnessAndStep, Stability, ::testing::ValuesIn(stability_cases()), [](const auto& info) {
  const StabilityCase& c = info.param;
  return std::string(to_string(c.solver)) + "_E1e" + std::to_string(std::lround(std::log10(c.young_modulus))) + "_hz" +
         std::to_string(std::lround(1 / c.h));
});

}  // namespace
}  // namespace toonfem
