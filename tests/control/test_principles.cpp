// Animation principles beyond the paper (docs/model.md "Animation principles"): exaggeration and
// timing, anticipation, goal shapes, follow-through; each measured on simulated bodies, for every
// solver.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdio>

#include "test_util.hpp"
#include "toonfem/control/anticipation.hpp"
#include "toonfem/control/goal_shapes.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/scene/scene.hpp"
#include "toonfem/world/world.hpp"

#include <filesystem>
#include <nlohmann/json.hpp>

namespace toonfem {
namespace {

std::string solver_name(const ::testing::TestParamInfo<SolverKind>& info) { return std::string(to_string(info.param)); }

Material stiff_ball() {
  Material m;
  m.young_modulus = 1e6;  // the elastic impact squash is small beside the controlled one
  return m;
}

/// A ball of radius 0.5 dropped from 2 m on squashable ground, with the given settings.
struct DropWorld {
  World world;
  Body* ball = nullptr;
  DropWorld(SolverKind kind, const SquashStretchSettings& p, const SquashTiming& timing = {}) {
    GroundPlane ground;
    ground.name = "ground";
    world.add_plane(ground);
    ball = &world.add_body("ball", test::sphere_model(0.5, 720, stiff_ball()), SolverSettings{kind});
    ball->place(Mat3::Identity(), Vec3(0, 2, 0));
    ball->squash_stretch = p;
    ball->squash_stretch->squash_with = {"ground"};
    ball->squash_timing = timing;
  }
  bool touches() const {
    for (const ContactEvent& ev : world.contacts())
      if (ev.obstacle == "ground") return true;
    return false;
  }
};

// ---------------------------------------------------------------------------------------------
// 3. Exaggeration and timing

struct DropMeasure {
  Real peak_stretch = 0;   ///< max over the fall of height / rest height − 1
  Real peak_squash = 0;    ///< max over the first squash of 1 − height / rest height
  Real squash_time = 0;    ///< s from the first squash's start to its end
};

DropMeasure measure_drop(SolverKind kind, Real exaggeration, Real timing) {
  SquashStretchSettings p;
  p.max_stretch = 1.25;
  p.min_squash = 0.8;
  p.exaggeration = exaggeration;
  p.timing = timing;
  DropWorld d(kind, p);
  const Real h = d.world.settings().time_step, rest = d.ball->bounds().sizes().y();
  DropMeasure m;
  bool squashing = false, done = false;
  for (int n = 0; n < 200 && !done; ++n) {
    EXPECT_FALSE(d.world.step().failed());
    const Real height = d.ball->bounds().sizes().y() / rest;
    const SquashPhase phase = d.ball->squash_state.phase;
    if (phase == SquashPhase::free && !squashing) m.peak_stretch = std::max(m.peak_stretch, height - 1);
    if (phase != SquashPhase::free) {
      squashing = true;
      m.squash_time += h;
      m.peak_squash = std::max(m.peak_squash, 1 - height);
    } else if (squashing) {
      done = true;
    }
  }
  EXPECT_TRUE(done);
  return m;
}

class ExaggerationSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(ExaggerationSolvers, PeakStretchAndSquashScaleWithExaggeration) {
  const DropMeasure one = measure_drop(GetParam(), 1, 1);
  std::printf("%s: x 1: stretch %.4f squash %.4f\n", std::string(to_string(GetParam())).c_str(), one.peak_stretch, one.peak_squash);
  ASSERT_GT(one.peak_stretch, 0.03);
  ASSERT_GT(one.peak_squash, 0.03);
  for (Real x : {1.5, 2.0}) {
    const DropMeasure m = measure_drop(GetParam(), x, 1);
    std::printf("  x %.1f: stretch %.4f (%.3f of x 1) squash %.4f (%.3f of x 1)\n", x, m.peak_stretch, m.peak_stretch / one.peak_stretch,
                m.peak_squash, m.peak_squash / one.peak_squash);
    EXPECT_NEAR(m.peak_stretch / one.peak_stretch, x, 0.05 * x);
    EXPECT_NEAR(m.peak_squash / one.peak_squash, x, 0.05 * x);
  }
}

TEST_P(ExaggerationSolvers, TheSquashLastsTimingTimesAsLong) {
  const DropMeasure one = measure_drop(GetParam(), 1, 1);
  const Real h = 1.0 / 60;
  for (Real t : {2.0, 3.0}) {
    const DropMeasure m = measure_drop(GetParam(), 1, t);
    std::printf("%s: timing %.0f: squash %.4f s, %.3f of timing 1 (%.4f s)\n", std::string(to_string(GetParam())).c_str(), t,
                m.squash_time, m.squash_time / one.squash_time, one.squash_time);
    EXPECT_NEAR(m.squash_time, t * one.squash_time, 0.05 * t * one.squash_time + h);
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, ExaggerationSolvers, ::testing::ValuesIn(test::kAllSolvers), solver_name);

TEST(Exaggeration, ScalesTheFactorsDeviationsExactlyAndBadValuesNameTheKey) {
  SquashStretchSettings p;
  const Real s1 = stretch_factor(p, 4), q1 = squash_factor(p, 4);
  p.exaggeration = 1.5;
  EXPECT_NEAR(stretch_factor(p, 4) - 1, 1.5 * (s1 - 1), 1e-12);
  EXPECT_NEAR(1 - squash_factor(p, 4), 1.5 * (1 - q1), 1e-12);
  p.exaggeration = 2.5;  // 1 − 2.5 × 0.4 = 0: flattened
  auto st = validate(p);
  ASSERT_FALSE(st);
  EXPECT_EQ(st.error().field, "exaggeration");
  p.exaggeration = 1;
  p.timing = 0;
  EXPECT_EQ(validate(p).error().field, "timing");
  p.timing = 1;
  p.anticipation = -0.1;
  EXPECT_EQ(validate(p).error().field, "anticipation");
  p.anticipation = 0.1;
  p.anticipation_share = 1.5;
  EXPECT_EQ(validate(p).error().field, "anticipation_share");
  p.anticipation_share = 0.5;
  p.follow_through = 2;
  EXPECT_EQ(validate(p).error().field, "follow_through");
  p.follow_through = 0.5;
  EXPECT_TRUE(validate(p));
  p.exaggeration = 2.2;  // × follow_through 0.5 > 1 (and 1 − 2.2 × 0.4 = 0.12 ≥ 0.1)
  EXPECT_EQ(validate(p).error().field, "exaggeration");
  p.exaggeration = 1;
  p.min_squash = 0.05;  // valid before the exaggeration existed: stays valid at 1
  p.exaggeration = 1;
  EXPECT_TRUE(validate(p));
}

// ---------------------------------------------------------------------------------------------
// 1. Anticipation

struct Anticipated {
  Real flattening = 0;      ///< (rest height − height) / diameter at the step before the first contact
  bool anticipated = false; ///< the phase read anticipate before the contact
  bool contact = false;
};

Anticipated drop_with_lead(SolverKind kind, Real lead) {
  SquashStretchSettings p;
  p.anticipation = lead;
  DropWorld d(kind, p);
  const Real rest = d.ball->bounds().sizes().y();
  Anticipated a;
  Real before = rest;
  for (int n = 0; n < 120; ++n) {
    EXPECT_FALSE(d.world.step().failed());
    if (d.touches()) {
      a.contact = true;
      a.flattening = (rest - before) / rest;
      break;
    }
    a.anticipated = a.anticipated || d.ball->squash_state.phase == SquashPhase::anticipate;
    before = d.ball->bounds().sizes().y();
  }
  return a;
}

class AnticipationSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(AnticipationSolvers, ABallSquashesAlongItsApproachBeforeItTouchesOnlyWithALead) {
  const Anticipated lead = drop_with_lead(GetParam(), 0.1), none = drop_with_lead(GetParam(), 0);
  std::printf("%s: flattened by %.4f of the diameter with a 0.1 s lead, %.4f without\n", std::string(to_string(GetParam())).c_str(),
              lead.flattening, none.flattening);
  ASSERT_TRUE(lead.contact && none.contact);
  EXPECT_TRUE(lead.anticipated);
  EXPECT_FALSE(none.anticipated);
  EXPECT_GE(lead.flattening, 0.05);
  EXPECT_LE(none.flattening, 0.0);  // stretched along its fall, not flattened
}

INSTANTIATE_TEST_SUITE_P(Solvers, AnticipationSolvers, ::testing::ValuesIn(test::kAllSolvers), solver_name);

TEST(Anticipation, PredictsTheBallisticTimeOfImpactWithAPlaneABoxAndABody) {
  World world;
  GroundPlane ground;
  ground.name = "ground";
  world.add_plane(ground);
  Obstacle box;
  box.name = "box";
  box.shape = BoxShape{Vec3(0.5, 0.5, 0.5)};
  box.pose.position = Vec3(5, 0.5, 0);
  world.add_obstacle(box);
  Body& ball = world.add_body("ball", test::sphere_model(0.5, 384), SolverSettings{});
  ball.place(Mat3::Identity(), Vec3(0, 3, 0));
  const Real g = 9.81, r = ball.bounds().sizes().y() / 2;
  // Falling from rest: 3 − r = ½ g τ².
  ImpactPrediction hit = predict_impact(world, 0, {"ground"}, 2);
  ASSERT_TRUE(hit.found);
  EXPECT_NEAR(hit.time, std::sqrt(2 * (3 - r) / g), 1e-4);
  EXPECT_NEAR(hit.approach_speed, g * hit.time, 1e-3);
  EXPECT_NEAR(hit.normal.y(), 1, 1e-9);
  EXPECT_FALSE(predict_impact(world, 0, {"ground"}, 0.5).found);  // beyond the horizon
  EXPECT_FALSE(predict_impact(world, 0, {}, 2).found);             // nothing it squashes on
  // Thrown at the box's top face: lands on it (y = 1) before the ground.
  ball.place(Mat3::Identity(), Vec3(3.5, 3, 0));
  ball.set_rigid_velocity(Vec3(2, 0, 0), Vec3::Zero());
  hit = predict_impact(world, 0, {"ground", "box"}, 2);
  ASSERT_TRUE(hit.found);
  EXPECT_EQ(hit.with, "box");
  EXPECT_NEAR(hit.time, std::sqrt(2 * (2 - r) / g), 1e-3);
  // Another body coming the other way: |Δc + Δv τ| = r + r.
  Body& other = world.add_body("other", test::sphere_model(0.5, 384), SolverSettings{});
  other.place(Mat3::Identity(), Vec3(7.5, 3, 0));
  other.set_rigid_velocity(Vec3(-2, 0, 0), Vec3::Zero());
  const Real r_other = (other.bounds().sizes().maxCoeff()) / 2;
  hit = predict_impact(world, 0, {"other"}, 2);  // (it passes over the box first)
  ASSERT_TRUE(hit.found);
  EXPECT_EQ(hit.with, "other");
  EXPECT_NEAR(hit.time, (4 - r - r_other) / 4, 0.02);
  EXPECT_NEAR(hit.approach_speed, 4, 0.05);
}

// ---------------------------------------------------------------------------------------------
// 4. Goal shapes

/// RMS of the body's shape from the targets (after the best rigid fit), over the RMS of the
/// targets from the rest shape.
Real goal_error(const Body& body, const VecX& targets) {
  const VecX& m = body.rest().mass;
  const Vec3 c = body.center_of_mass(), ct = mass_center(m, targets);
  Mat3 A = Mat3::Zero();
  for (Index i = 0; i < body.num_nodes(); ++i) A += m[i] * (Vec3(node(body.x, i)) - c) * (Vec3(node(targets, i)) - ct).transpose();
  Mat3 R, S;
  polar_decomposition(A, R, S);
  Real err = 0, span = 0, M = 0;
  for (Index i = 0; i < body.num_nodes(); ++i) {
    const Vec3 fitted = R.transpose() * (Vec3(node(body.x, i)) - c) + ct;
    err += m[i] * (fitted - Vec3(node(targets, i))).squaredNorm();
    span += m[i] * (Vec3(node(targets, i)) - Vec3(node(body.rest().X, i))).squaredNorm();
    M += m[i];
  }
  return std::sqrt(err / M) / std::sqrt(span / M);
}

class GoalSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(GoalSolvers, ABodyKeyedToAnElongatedPoseReachesItAndStillCollides) {
  WorldSettings ws;
  ws.gravity = Vec3::Zero();
  World world(ws);
  Body& body = world.add_body("blob", test::sphere_model(0.5, 384, stiff_ball()), SolverSettings{GetParam()});
  body.place(Mat3::Identity(), Vec3(0, 1, 0));
  GoalShapes goals;
  goals.poses = {scaled_pose(body.rest(), 0, Vec3::Ones()), scaled_pose(body.rest(), 0.3, Vec3(1.6, 0.8, 0.8))};
  body.goals = goals;
  const VecX& pose = goals.poses.back().targets;
  Real error_at_key = 0;
  for (int n = 0; n < 90; ++n) {  // the key at 0.3 s, then 1.2 s to settle
    ASSERT_FALSE(world.step().failed());
    if (n == 17) error_at_key = goal_error(body, pose);
  }
  const Real error = goal_error(body, pose);
  std::printf("%s: RMS error from the pose %.4f at the key, %.4f after 1.2 s more\n", std::string(to_string(GetParam())).c_str(),
              error_at_key, error);
  EXPECT_LT(error, 0.05);
  // The same body without goals stays round: the pose is the goals' doing.
  body.goals = GoalShapes{};
  body.control_strain.clear();  // (the last goal strain stays otherwise, as a user's would)
  for (int n = 0; n < 90; ++n) ASSERT_FALSE(world.step().failed());
  EXPECT_GT(goal_error(body, pose), 0.9);
  // Keyed to the pose and dropped on the ground: it lands on it, elongated, without passing through.
  World drop;
  GroundPlane ground;
  ground.name = "ground";
  drop.add_plane(ground);
  Body& b = drop.add_body("blob", body.rest_ptr(), SolverSettings{GetParam()});
  b.place(Mat3::Identity(), Vec3(0, 1.5, 0));
  b.goals = goals;
  Real lowest = 1e9;
  bool touched = false;
  for (int n = 0; n < 150; ++n) {
    ASSERT_FALSE(drop.step().failed());
    for (Index i = 0; i < b.num_nodes(); ++i) lowest = std::min<Real>(lowest, b.x[3 * i + 1]);
    touched = touched || !drop.contacts().empty();
  }
  EXPECT_TRUE(touched);
  EXPECT_GT(lowest, -0.01);
  EXPECT_LT(std::abs(b.com_velocity().y()), 0.05);  // resting on it
  const Vec3 size = b.bounds().sizes();
  EXPECT_GT(size.x() / size.y(), 1.6);  // still elongated (1.6 / 0.8 = 2 keyed; gravity presses it)
}

INSTANTIATE_TEST_SUITE_P(Solvers, GoalSolvers, ::testing::ValuesIn(test::kAllSolvers), solver_name);

TEST(GoalShapes, InterpolatesBetweenKeysAndHoldsOutsideThem) {
  auto rest = test::sphere_model(0.5, 96);
  GoalShapes goals;
  goals.poses = {scaled_pose(*rest, 1, Vec3(2, 1, 1)), scaled_pose(*rest, 2, Vec3(1, 3, 1))};
  const auto extent = [&](Real t) {
    const VecX x = goal_targets(goals, t);
    Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
    for (Index i = 0; i < rest->num_nodes(); ++i) lo = lo.cwiseMin(Vec3(node(x, i))), hi = hi.cwiseMax(Vec3(node(x, i)));
    return Vec3(hi - lo);
  };
  const Vec3 r = extent(-1).cwiseQuotient(Vec3(2, 1, 1));
  EXPECT_NEAR(extent(0.5).x(), 2 * r.x(), 1e-9);
  EXPECT_NEAR(extent(1.5).x(), 1.5 * r.x(), 1e-9);
  EXPECT_NEAR(extent(1.5).y(), 2 * r.y(), 1e-9);
  EXPECT_NEAR(extent(9).y(), 3 * r.y(), 1e-9);
  goals.strength = 0.5;
  const std::vector<Vec6> xi = goal_strain(goals, *rest, 2);
  ASSERT_EQ(xi.size(), std::size_t(rest->num_tets()));
  EXPECT_NEAR(xi[0][1], 0.5 * 2, 1e-9);  // half of the pose's strain 3 − 1 along y
}

// ---------------------------------------------------------------------------------------------
// 2. Follow-through

/// A bar lying on a paddle that carries it down and stops dead; the far ends' height relative to
/// the middle, d, against its rest value (where it settles at the end).
struct Swing {
  Real overshoot = 0;   ///< largest drop of d past rest after the stop, m
  Real settled = 0;     ///< d at 4 s, m
};

Swing carry(SolverKind kind, Real follow_through) {
  WorldSettings settings;
  settings.sleep.enabled = false;  // the shape the bar itself settles to (sleep would hold its last millimetre of swing)
  World world(settings);
  Material m;
  m.young_modulus = 2e6;  // a 33 mm static droop at the ends, first bending mode near 1.5 Hz
  m.density = 500;
  m.stiffness_damping = 0.03;
  auto rest = test::rest_model(make_box_mesh(Vec3(1.2, 0.12, 0.12), 400), m);
  Body& bar = world.add_body("bar", rest, SolverSettings{kind});
  bar.place(Mat3::Identity(), Vec3(0, 1.06 + 0.03, 0));
  SquashStretchSettings p;
  p.max_stretch = 1;  // isolate the follow-through
  p.follow_through = follow_through;
  bar.squash_stretch = p;
  Obstacle paddle;
  paddle.name = "paddle";
  paddle.shape = BoxShape{Vec3(0.15, 0.2, 0.1)};  // its top at 1.03 m
  // At rest until 1 s, down with 4 m/s² to 1.2 m/s, on at 1.2 m/s, then stopped dead at 1.6 s.
  const auto y = [](Real t) {
    if (t < 1.0) return 0.83;
    if (t < 1.3) return 0.83 - 0.5 * 4 * (t - 1.0) * (t - 1.0);
    return 0.83 - 0.18 - 1.2 * (std::min(t, 1.6) - 1.3);
  };
  for (Real t = 0; t <= 1.7001; t += 0.01) paddle.motion.keyframes.push_back({t, Vec3(0, y(t), 0), Mat3::Identity()});
  world.add_obstacle(paddle);
  const auto ends_minus_middle = [&] {
    Real ends = 0, middle = 0;
    int ne = 0, nm = 0;
    for (Index i = 0; i < bar.num_nodes(); ++i) {
      const Real x = bar.rest().X[3 * i], yi = bar.x[3 * i + 1];
      if (std::abs(x) > 0.55) ends += yi, ++ne;
      if (std::abs(x) < 0.05) middle += yi, ++nm;
    }
    return ends / ne - middle / nm;
  };
  Swing s;
  std::vector<Real> d(240);
  for (int n = 0; n < 240; ++n) {  // 4 s
    EXPECT_FALSE(world.step().failed()) << n;
    d[n] = ends_minus_middle();
  }
  const Real settled = d.back();
  for (int n = 96; n < 240; ++n) s.overshoot = std::max(s.overshoot, settled - d[n]);  // after the stop at 1.6 s
  s.settled = settled;
  return s;
}

class FollowThroughSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(FollowThroughSolvers, ABarStoppedDeadSwingsPastRestByMoreWithTheSettingAndReturns) {
  const Swing plain = carry(GetParam(), 0);
  Real previous = plain.overshoot;
  std::printf("%s: follow_through 0.0: the ends swing %.4f m past rest after the stop\n", std::string(to_string(GetParam())).c_str(),
              plain.overshoot);
  for (Real f : {0.5, 1.0}) {
    const Swing s = carry(GetParam(), f);
    std::printf("%s: follow_through %.1f: the ends swing %.4f m past rest after the stop; at 4 s %.5f m from the shape without it\n",
                std::string(to_string(GetParam())).c_str(), f, s.overshoot, std::abs(s.settled - plain.settled));
    EXPECT_GT(s.overshoot, 1.1 * previous + 0.0005);
    EXPECT_LT(std::abs(s.settled - plain.settled), 0.2 * (s.overshoot - plain.overshoot));  // back to rest
    previous = s.overshoot;
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, FollowThroughSolvers, ::testing::ValuesIn(test::kAllSolvers), solver_name);

// ---------------------------------------------------------------------------------------------
// The scene keys

constexpr const char* kPrincipleScene = R"({
  "name": "keys", "duration": 0.1,
  "bodies": [{"name": "ball", "primitive": {"shape": "sphere", "radius": 0.5, "tets": 80}, "position": [0, 1, 0],
              "squash_stretch": {"exaggeration": 1.5, "timing": 2, "anticipation": 0.1, "anticipation_share": 0.7,
                                 "follow_through": 0.4, "squash_with": ["ground"]},
              "goals": [{"time": 0, "scale": [1, 1, 1]}, {"time": 0.5, "scale": [1.2, 0.9, 1]}], "goal_strength": 0.8}],
  "obstacles": [{"name": "ground", "type": "plane"}]
})";

Result<Scene> parse_with(const std::function<void(nlohmann::json&)>& edit, const std::string& dir = ".") {
  auto j = nlohmann::json::parse(kPrincipleScene);
  edit(j);
  return parse_scene(j.dump(), "t.json", dir);
}

TEST(PrincipleKeys, ScenesSetThemAndTheWorldGetsThem) {
  auto scene = parse_with([](nlohmann::json&) {});
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  const SquashStretchSettings& p = *scene->bodies[0].squash_stretch;
  EXPECT_EQ(p.exaggeration, 1.5);
  EXPECT_EQ(p.timing, 2);
  EXPECT_EQ(p.anticipation, 0.1);
  EXPECT_EQ(p.anticipation_share, 0.7);
  EXPECT_EQ(p.follow_through, 0.4);
  auto world = build_world(*scene);
  ASSERT_TRUE(world.ok()) << world.error().message();
  const Body& body = (*world)->body(0);
  ASSERT_EQ(body.goals.poses.size(), 2u);
  EXPECT_EQ(body.goals.strength, 0.8);
  EXPECT_EQ(body.goals.poses[1].time, 0.5);
  for (int n = 0; n < 6; ++n) ASSERT_FALSE((*world)->step().failed());
  EXPECT_FALSE(body.control_strain.empty());  // the goals write it
}

TEST(PrincipleKeys, BadValuesNameTheKey) {
  const auto field_of = [](const std::function<void(nlohmann::json&)>& edit) {
    auto r = parse_with(edit);
    return r.ok() ? std::string("(accepted)") : r.error().field;
  };
  const std::string ss = "bodies[0].squash_stretch.";
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["exaggeration"] = 0; }), ss + "exaggeration");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["exaggeration"] = 3; }), ss + "exaggeration");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["timing"] = "slow"; }), ss + "timing");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["anticipation"] = -1; }), ss + "anticipation");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["anticipation_share"] = 2; }), ss + "anticipation_share");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["squash_stretch"]["follow_through"] = 1.5; }), ss + "follow_through");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["goals"] = nlohmann::json::array(); }), "bodies[0].goals");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["goals"][1]["time"] = 0; }), "bodies[0].goals[1].time");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["goals"][1]["scale"] = {1, 0, 1}; }), "bodies[0].goals[1].scale");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["goals"][1]["mesh"] = "x.node"; }), "bodies[0].goals[1]");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["goals"][0]["colour"] = 1; }), "bodies[0].goals[0].colour");
  EXPECT_EQ(field_of([](auto& j) { j["bodies"][0]["goal_strength"] = 1.5; }), "bodies[0].goal_strength");
  EXPECT_EQ(field_of([](auto& j) {
              j["bodies"][0].erase("goals");
            }),
            "bodies[0].goal_strength");  // without goals
}

TEST(PrincipleKeys, MeshGoalsNeedTheBodysNodeCountAndPullTowardsTheirNodes) {
  const std::string dir = std::string(TOONFEM_BINARY_DIR) + "/test_goal_meshes";
  std::filesystem::create_directories(dir);
  auto mesh = make_sphere_mesh(0.5, 80);
  ASSERT_TRUE(mesh.ok());
  TetMesh tall = *mesh;
  tall.nodes.row(1) *= 1.4;
  ASSERT_TRUE(io::write_tet_mesh(tall, dir + "/tall.node").ok());
  auto other = make_sphere_mesh(0.5, 180);
  ASSERT_TRUE(io::write_tet_mesh(*other, dir + "/other.node").ok());
  const auto with_mesh = [&](const std::string& file) {
    return parse_with([&](nlohmann::json& j) { j["bodies"][0]["goals"][1] = {{"time", 0.5}, {"mesh", file}}; }, dir);
  };
  auto scene = with_mesh("tall.node");
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  auto world = build_world(*scene);
  ASSERT_TRUE(world.ok()) << world.error().message();
  const GoalShapes& goals = (*world)->body(0).goals;
  EXPECT_NEAR(goals.poses[1].targets[4], 1.4 * mesh->nodes(1, 1), 1e-12);
  const std::vector<Vec6> xi = goal_strain(goals, (*world)->body(0).rest(), 1);
  ASSERT_EQ(xi.size(), std::size_t((*world)->body(0).rest().num_tets()));
  EXPECT_NEAR(xi[0][1], 0.8 * 0.4, 1e-9);  // strength × the pose's 40 % along y
  auto wrong = with_mesh("other.node");
  ASSERT_TRUE(wrong.ok());
  auto bad = build_world(*wrong);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "bodies[0].goals[1].mesh") << bad.error().message();
  EXPECT_NE(bad.error().message().find("nodes"), std::string::npos) << bad.error().message();
  auto missing = with_mesh("missing.node");
  ASSERT_TRUE(missing.ok());
  auto gone = build_world(*missing);
  ASSERT_FALSE(gone.ok());
  EXPECT_EQ(gone.error().field, "bodies[0].goals[1].mesh") << gone.error().message();
}

}  // namespace
}  // namespace toonfem
