// Fast impacts and overlapping starts (docs/collision.md): adaptive sub-steps for islands of
// fast-colliding bodies, the separation of bodies that start inside each other or an obstacle.
#include <set>
#include <gtest/gtest.h>

#include "test_util.hpp"

namespace toonfem {
namespace {

Real fastest_node(const World& w) {
  Real v = 0;
  for (Index b = 0; b < w.num_bodies(); ++b)
    for (Index i = 0; i < w.body(b).num_nodes(); ++i) v = std::max(v, Vec3(node(w.body(b).v, i)).norm());
  return v;
}

Real deepest(const World& w) {
  Real d = 0;
  for (Index b = 0; b < w.num_bodies(); ++b) d = std::max(d, w.penetration(b));
  return d;
}

Real min_volume(const World& w) {
  Real v = 1e30;
  for (Index b = 0; b < w.num_bodies(); ++b) v = std::min(v, w.body(b).min_volume_ratio());
  return v;
}

/// A 0.15 m ball of 107 tets with Young's modulus E, Pa.
std::shared_ptr<const RestModel> ball(Real young_modulus) {
  Material m;
  m.young_modulus = young_modulus;
  return test::sphere_model(0.15, 107, m);
}

Vec3 momentum(const World& w) {
  Vec3 p = Vec3::Zero();
  for (Index b = 0; b < w.num_bodies(); ++b)
    for (Index i = 0; i < w.body(b).num_nodes(); ++i) p += w.body(b).rest().mass[i] * Vec3(node(w.body(b).v, i));
  return p;
}

// The case: soft balls (r = 0.1 m, E = 2e5 Pa, β = 0.01 s) meeting head-on at 20 m/s each,
// a closing speed of about three times their elastic wave speed (14 m/s): in one step of 1/60 s
// each travels 3.3 radii.
constexpr Real kRadius = 0.1;

WorldSettings without_gravity(int max_substeps) {
  WorldSettings s;
  s.gravity = Vec3::Zero();
  s.substeps.max_substeps = max_substeps;
  return s;
}

struct HeadOn {
  World world;
  explicit HeadOn(SolverKind kind, Real offset, int max_substeps = SubstepSettings{}.max_substeps)
      : world(without_gravity(max_substeps)) {
    Material m;
    m.young_modulus = 2e5;
    m.stiffness_damping = 0.01;
    const auto model = test::sphere_model(kRadius, 300, m);
    Body& a = world.add_body("a", model, SolverSettings{kind});
    a.place(Mat3::Identity(), Vec3(-0.5, 0, 0));
    a.set_rigid_velocity(Vec3(20, 0, 0), Vec3::Zero());
    Body& b = world.add_body("b", model, SolverSettings{kind});
    b.place(Mat3::Identity(), Vec3(0.5, offset, 0));
    b.set_rigid_velocity(Vec3(-20, 0, 0), Vec3::Zero());
  }
};

struct HeadOnCase {
  SolverKind solver;
  Real offset;
};

class FastImpact : public ::testing::TestWithParam<HeadOnCase> {};

TEST_P(FastImpact, HeadOnSoftBallsAtThreeTimesTheWaveSpeedNeitherSinkInNorLoseMomentum) {
  HeadOn rig(GetParam().solver, GetParam().offset);
  World& w = rig.world;
  const Real scale = 2 * w.body(0).rest().total_mass * 20;  // |p| of one ball
  const Vec3 p0 = momentum(w);
  Real worst = 0, momentum_error = 0;
  int substepped = 0, begins = 0;
  Real impulse = 0;
  for (int n = 0; n < 90; ++n) {  // 1.5 s: the impact, then the balls fly apart and ring down
    const StepStatus st = w.step();
    ASSERT_FALSE(st.failed()) << st.message;
    worst = std::max(worst, deepest(w));
    momentum_error = std::max(momentum_error, (momentum(w) - p0).norm() / scale);
    substepped += w.last_profile().substeps > 1;
    for (const ContactEvent& ev : w.contacts())
      if (ev.body == 0 && ev.other_body == 1) {
        begins += ev.stage == ContactStage::begin;
        impulse += ev.impulse;
      }
  }
  // The events sum the sub-steps: the impact begins once, and its impulses add up to ball a's
  // change of momentum along x (normal impulses only: friction and the offset make up the rest).
  EXPECT_EQ(begins, 1);
  const Real dp = w.body(0).rest().total_mass * (20 - w.body(0).com_velocity().x());
  EXPECT_NEAR(impulse, dp, 0.25 * dp) << "Σ event impulses against m Δv";
  EXPECT_GT(substepped, 0);
  EXPECT_LT(worst, 0.1 * kRadius) << "deepest node of one ball inside the other, m";
  EXPECT_LT(momentum_error, 1e-9);
  EXPECT_GT(min_volume(w), 0) << "a tet is inverted after the impact";
  // Apart and moving away from each other.
  EXPECT_GT((w.body(1).center_of_mass() - w.body(0).center_of_mass()).norm(), 2 * kRadius);
}

// Every solver at every offset; split at 5 cm too: its passes diverged there (a node at 27 m/s,
// tets to −0.28, a node 0.08 m deep) until nodes over the other ball's edges and pairs whose
// motion the contact rounds changed were searched for contacts (docs/collision.md).
std::vector<HeadOnCase> head_on_cases() {
  std::vector<HeadOnCase> out;
  for (SolverKind k : test::kAllSolvers)
    for (Real offset : {0.0, 0.02, 0.05}) out.push_back({k, offset});
  return out;
}

INSTANTIATE_TEST_SUITE_P(SolversAndOffsets, FastImpact, ::testing::ValuesIn(head_on_cases()), [](const auto& info) {
  return std::string(to_string(info.param.solver)) + "_offset_" + std::to_string(std::lround(info.param.offset * 1000)) + "mm";
});

TEST(FastImpactSubsteps, WithoutSubstepsTheSameBallsSinkIntoEachOtherOrInvert) {
  // The control for the test above: it must be the sub-steps that keep the balls apart. Without
  // them every solver, at some offset, lets a node sink more than a tenth of the radius or
  // inverts tets (global's exact contact-space impulses hold the 2 cm case, not the 5 cm one).
  for (SolverKind kind : test::kAllSolvers) {
    bool damaged = false;
    for (Real offset : {0.0, 0.02, 0.05}) {
      HeadOn rig(kind, offset, /*max_substeps=*/1);
      Real worst = 0, volume = 1;
      for (int n = 0; n < 20; ++n) {
        rig.world.step();
        worst = std::max(worst, deepest(rig.world));
        volume = std::min(volume, min_volume(rig.world));
        EXPECT_EQ(rig.world.last_profile().substeps, 1);
      }
      damaged = damaged || worst > 0.1 * kRadius || volume < 0;
    }
    EXPECT_TRUE(damaged) << to_string(kind);
  }
}

TEST(FastImpactSubsteps, OnlyTheIslandOfTheImpactIsSubstepped) {
  // A third ball far away makes ordinary steps while the two collide.
  HeadOn rig(SolverKind::global, 0.02);
  Material m;
  rig.world.add_body("far", test::sphere_model(kRadius, 300, m), SolverSettings{SolverKind::global})
      .place(Mat3::Identity(), Vec3(0, 5, 0));
  Real most = 1;
  for (int n = 0; n < 10; ++n) {
    rig.world.step();
    most = std::max<Real>(most, rig.world.last_profile().substeps);
    if (rig.world.last_profile().substeps > 1) {
      EXPECT_EQ(rig.world.last_profile().substepped_bodies, 2);
    }
  }
  EXPECT_GT(most, 8);
  // The far ball's clock and motion: it fell freely for 10 steps of h (no gravity here: at rest).
  EXPECT_LT(rig.world.body(2).com_velocity().norm(), 1e-12);
  EXPECT_NEAR(rig.world.time(), 10.0 / 60, 1e-12);
}

TEST(OverlappingStarts, CoincidentBodiesAreReportedAndSeparateAtABoundedSpeed) {
  World w;
  w.add_plane(GroundPlane{});
  const auto model = test::sphere_model(0.15, 107);
  w.add_body("a", model).place(Mat3::Identity(), Vec3(0, 0.5, 0));
  w.add_body("b", model).place(Mat3::Identity(), Vec3(0, 0.5, 0));
  const auto overlaps = w.overlaps(1e-3);
  ASSERT_EQ(overlaps.size(), 1u);
  EXPECT_EQ(overlaps[0].other, "b");
  EXPECT_GT(overlaps[0].depth, 0.1);
  Real fastest = 0;
  for (int n = 0; n < 60; ++n) {
    ASSERT_FALSE(w.step().failed());
    fastest = std::max(fastest, fastest_node(w));
  }
  EXPECT_GT((w.body(1).center_of_mass() - w.body(0).center_of_mass()).norm(), 0.3) << "apart within 1 s";
  EXPECT_LT(deepest(w), 1e-3);
  EXPECT_LT(fastest, 10);
  EXPECT_TRUE(w.overlaps(1e-3).empty());
}

TEST(OverlappingStarts, StiffBallsStartedDeepInEachOtherSeparateWithoutInverting) {
  World w;
  w.add_plane(GroundPlane{});
  const auto model = ball(1e8);
  w.add_body("a", model).place(Mat3::Identity(), Vec3(0, 0.3, 0));
  w.add_body("b", model).place(Mat3::Identity(), Vec3(0.1, 0.3, 0));  // 0.2 m into each other
  ASSERT_EQ(w.overlaps(1e-3).size(), 1u);
  Real fastest = 0, worst_volume = 1;
  for (int n = 0; n < 60; ++n) {
    ASSERT_FALSE(w.step().failed());
    fastest = std::max(fastest, fastest_node(w));
    worst_volume = std::min(worst_volume, min_volume(w));
  }
  EXPECT_LT(deepest(w), 1e-3);
  EXPECT_GT((w.body(1).center_of_mass() - w.body(0).center_of_mass()).norm(), 0.3);
  EXPECT_LT(fastest, 10);
  EXPECT_GT(worst_volume, 0.5);
}

TEST(OverlappingStarts, ABallStartedInsideTheGroundClimbsOutAtTheSeparationSpeed) {
  World w;
  w.add_plane(GroundPlane{});
  w.add_body("a", ball(1e8)).place(Mat3::Identity(), Vec3(0, -1, 0));
  const auto overlaps = w.overlaps(1e-3);
  ASSERT_EQ(overlaps.size(), 1u);
  EXPECT_EQ(overlaps[0].other, "ground");
  EXPECT_NEAR(overlaps[0].depth, 1.15, 0.01);
  const Real bound = w.settings().body_contact.max_separation_speed;
  Real y = w.body(0).center_of_mass().y(), fastest = 0;
  const int climb = 20;  // 1/3 s: still inside
  for (int n = 0; n < 120; ++n) {
    const StepStatus st = w.step();
    ASSERT_FALSE(st.failed());
    EXPECT_NE(st.code, StepCode::energy_growth) << st.message << " (the ground did the work)";
    const Real y1 = w.body(0).center_of_mass().y();
    fastest = std::max(fastest, (y1 - y) / w.settings().time_step);
    y = y1;
    if (n + 1 == climb) {
      EXPECT_NEAR(y, -1 + bound * climb * w.settings().time_step, 0.02) << "rises at the bound";
    }
  }
  EXPECT_LT(fastest, bound * 1.01) << "was shot out at 254 m/s from 5 m";
  EXPECT_LT(w.penetration(0), 1e-3) << "out after 2 s";
  EXPECT_NEAR(y, 0.15, 0.01) << "resting on the ground";
}

TEST(RunDiagnostics, EveryBodysPenetrationInContactFromOnePassAgreesWithTheBodyByBodyOne) {
  // Three soft balls dropped in a stack onto the ground: body–body and obstacle events.
  World w;
  w.add_plane(GroundPlane{});
  const auto model = ball(1e5);
  for (int k = 0; k < 3; ++k) w.add_body("ball" + std::to_string(k), model).place(Mat3::Identity(), Vec3(0.03 * k, 0.16 + 0.29 * k, 0));
  int touching = 0;
  for (int n = 0; n < 60; ++n) {
    ASSERT_FALSE(w.step().failed());
    const std::vector<Real> all = w.penetrations_in_contact();
    ASSERT_EQ(all.size(), 3u);
    for (Index b = 0; b < 3; ++b) {
      EXPECT_EQ(all[b], w.penetration_in_contact(b)) << "body " << b << " step " << n;
      touching += all[b] > 0;
    }
  }
  EXPECT_GT(touching, 0) << "the stack should press into something";
}

TEST(RunDiagnostics, EveryBodysPenetrationFromTheBroadPhaseAgreesWithTheBodyByBodyOneAndOverlapsFindEveryPair) {
  // Twelve balls of radius 0.15 on a line, each pair of neighbours overlapping by 5 cm; one 10 cm
  // into the ground; and three far away that touch nothing.
  World w;
  w.add_plane(GroundPlane{});
  const auto model = ball(1e5);
  for (int k = 0; k < 12; ++k) w.add_body("row" + std::to_string(k), model).place(Mat3::Identity(), Vec3(0.25 * k, 1, 0));
  w.add_body("low", model).place(Mat3::Identity(), Vec3(10, 0.05, 0));
  for (int k = 0; k < 3; ++k) w.add_body("far" + std::to_string(k), model).place(Mat3::Identity(), Vec3(0, 3 + k, 5));
  const std::vector<World::Overlap> overlaps = w.overlaps(1e-3);
  std::set<std::pair<Index, Index>> pairs;
  int ground = 0;
  for (const World::Overlap& o : overlaps) {
    if (o.other_body < 0) ++ground;
    else pairs.insert({o.body, o.other_body});
  }
  EXPECT_EQ(ground, 1);
  std::set<std::pair<Index, Index>> neighbours;
  for (Index k = 0; k + 1 < 12; ++k) neighbours.insert({k, k + 1});
  EXPECT_EQ(pairs, neighbours);
  const std::vector<Real> all = w.penetrations();
  ASSERT_EQ(all.size(), 16u);
  for (Index b = 0; b < 16; ++b) {
    EXPECT_EQ(all[b], w.penetration(b)) << "body " << b;
    if (b < 13) EXPECT_GT(all[b], 0.01) << "body " << b;
    else EXPECT_EQ(all[b], 0) << "body " << b;
  }
}

}  // namespace
}  // namespace toonfem
