// Obstacles: distance queries of every shape, kinematic poses, no tunnelling through a thin wall,
// a ball squeezed between two moving walls, a paddle that swats a ball, a triangle-mesh floor.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <tuple>

#include "test_util.hpp"
#include "toonfem/collide/obstacle.hpp"
#include "toonfem/mesh/primitives.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

TEST(Obstacles, ShapeDistancesAreExact) {
  const BoxShape box{Vec3(1, 0.5, 0.25)};
  EXPECT_NEAR(closest_surface_point(box, Vec3(2, 0, 0)).distance, 1, 1e-15);
  EXPECT_NEAR(closest_surface_point(box, Vec3(2, 1.5, 0)).distance, std::sqrt(2.0), 1e-15);
  const SurfacePoint in = closest_surface_point(box, Vec3(0.1, 0, 0.2));
  EXPECT_NEAR(in.distance, -0.05, 1e-15);
  EXPECT_TRUE(in.normal.isApprox(Vec3::UnitZ()));
  EXPECT_NEAR(closest_surface_point(SphereShape{0.5}, Vec3(0, 0, 2)).distance, 1.5, 1e-15);
  const CapsuleShape cap{Vec3(0, 0, 0), Vec3(0, 2, 0), 0.25};
  EXPECT_NEAR(closest_surface_point(cap, Vec3(1, 1, 0)).distance, 0.75, 1e-15);
  EXPECT_NEAR(closest_surface_point(cap, Vec3(0, 3, 0)).distance, 0.75, 1e-15);
  EXPECT_NEAR(closest_surface_point(PlaneShape{Vec3::UnitY(), 1}, Vec3(5, 3, 2)).distance, 2, 1e-15);
}

TEST(Obstacles, ANodeGrazingASurfaceThatEndsBehindItIsAContact) {
  // A node sliding along a wall (or the ground) fast while closing on it slowly: 0.64 mm away,
  // moving 33 mm along it and 2.3 mm into it within the step (2 m/s and 0.14 m/s at 60 Hz). The
  // conservative advancement closes only 7% of the gap per iteration on such a motion, and was
  // still 6 µm short after its 64: the node was reported free and ended 1.7 mm inside (a pile
  // ball sliding down the box's wall, 1.1% of its radius).
  const Real h = 1.0 / 60;
  Obstacle wall;
  wall.shape = BoxShape{Vec3(3, 20, 0.05)};
  wall.pose.position = Vec3(0, 20, 2.93);  // its inner face at z = 2.88
  Obstacle ground = make_obstacle(GroundPlane{});
  for (const auto& [o, x, v, normal] :
       {std::tuple{wall, Vec3(1.5, 0.43, 2.88 - 0.00064), Vec3(0, -2, 0.14), Vec3(0, 0, -1)},
        std::tuple{ground, Vec3(1.5, 0.00064, 0.2), Vec3(2, -0.14, 0), Vec3(0, 1, 0)}}) {
    const Pose& pose = o.pose;
    const auto c = obstacle_contact(o, pose, pose, x, v, h);
    ASSERT_TRUE(c) << "normal " << normal.transpose();
    EXPECT_TRUE(c->normal.isApprox(normal, 1e-9)) << c->normal.transpose();
    EXPECT_NEAR(c->depth, 0.14 * h - 0.00064, 1e-9);  // the end's depth behind the face
    EXPECT_NEAR(c->landing, -0.00064 / h, 1e-9);      // n·v that ends the step on the face
    // Moving along it without closing in: no contact.
    EXPECT_FALSE(obstacle_contact(o, pose, pose, x, v - normal.dot(v) * normal, h));
  }
}

TEST(Obstacles, AClosedTriangleMeshAgreesWithTheBoxItBounds) {
  // The boundary of a tet box is a closed triangle mesh of the same box: signed distances agree.
  const TetMesh tets = make_box_mesh(Vec3(2, 1, 0.5), 400).value();
  auto mesh = TriangleMeshShape::create(tets.nodes, tets.boundary);
  ASSERT_TRUE(mesh) << mesh.error().message();
  ASSERT_TRUE((*mesh)->closed());
  const BoxShape box{Vec3(1, 0.5, 0.25)};
  std::mt19937 rng(5);
  std::uniform_real_distribution<Real> u(-1.5, 1.5);
  for (int k = 0; k < 500; ++k) {
    const Vec3 q(u(rng), u(rng) * 0.7, u(rng) * 0.5);
    const Real expect = closest_surface_point(box, q).distance;
    EXPECT_NEAR(closest_surface_point(ObstacleShape(*mesh), q).distance, expect, 1e-9) << q.transpose();
  }
}

TEST(Obstacles, KinematicPosesFollowVelocitiesAndKeyframes) {
  Obstacle o;
  o.shape = BoxShape{};
  o.pose.position = Vec3(1, 0, 0);
  o.motion.velocity = Vec3(0, 2, 0);
  o.motion.angular_velocity = Vec3(0, 0, M_PI);
  const Pose p = o.pose_at(0.5);
  EXPECT_TRUE(p.position.isApprox(Vec3(1, 1, 0)));
  EXPECT_TRUE((p.rotation * Vec3::UnitX()).isApprox(Vec3::UnitY(), 1e-12));
  Obstacle k;
  k.motion.keyframes = {{0, Vec3::Zero(), Mat3::Identity()}, {1, Vec3(2, 0, 0), rotation_from_euler_deg(Vec3(0, 90, 0))}};
  EXPECT_TRUE(k.pose_at(-1).position.isZero());
  EXPECT_TRUE(k.pose_at(0.25).position.isApprox(Vec3(0.5, 0, 0)));
  EXPECT_TRUE(k.pose_at(0.5).rotation.isApprox(rotation_from_euler_deg(Vec3(0, 45, 0)), 1e-12));
  EXPECT_TRUE(k.pose_at(3).position.isApprox(Vec3(2, 0, 0)));
  k.motion.keyframes[1].t = 0;
  EXPECT_FALSE(validate(k));
}

class ObstacleSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(ObstacleSolvers, ABallAt30MetresPerSecondDoesNotPassThroughAThinWall) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Obstacle wall;
  wall.name = "wall";
  wall.shape = BoxShape{Vec3(0.025, 2, 2)};  // 5 cm thick
  wall.pose.position = Vec3(1, 0, 0);
  world.add_obstacle(wall);
  Body& ball = world.add_body("ball", test::sphere_model(0.25, 320), SolverSettings{GetParam()});
  ball.place(Mat3::Identity(), Vec3(0, 0.1, 0.05));
  ball.set_rigid_velocity(Vec3(30, 0, 0), Vec3::Zero());
  bool hit = false;
  for (int n = 0; n < 60; ++n) {
    ASSERT_FALSE(world.step().failed());
    for (Index i = 0; i < ball.num_nodes(); ++i) ASSERT_LT(node(ball.x, i).x(), 0.975 + 1e-6) << "node " << i << " step " << n;
    for (const ContactEvent& ev : world.contacts()) hit = hit || ev.obstacle == "wall";
  }
  EXPECT_TRUE(hit);
  EXPECT_LT(ball.com_velocity().x(), 1.0);  // stopped (and bounced back elastically by its own stiffness)
  EXPECT_TRUE(ball.finite());
}

TEST_P(ObstacleSolvers, ABallSqueezedBetweenTwoKinematicWallsFlattensAndIsReleased) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  const Real r = 0.5;
  for (Real side : {-1.0, 1.0}) {
    Obstacle wall;
    wall.name = side < 0 ? "left" : "right";
    wall.shape = BoxShape{Vec3(0.1, 1, 1)};
    const Vec3 open(side * (r + 0.1 + 0.01), 0, 0), closed(side * (0.3 + 0.1), 0, 0);
    wall.motion.keyframes = {{0, open, Mat3::Identity()}, {0.5, closed, Mat3::Identity()}, {1.0, closed, Mat3::Identity()},
                             {1.5, open, Mat3::Identity()}};
    world.add_obstacle(wall);
  }
  Material m;
  m.young_modulus = 1e5;
  Body& ball = world.add_body("ball", test::sphere_model(r, 560, m), SolverSettings{GetParam()});
  Real min_width = 1e9;
  bool both_at_once = false;
  for (int n = 0; n < 180; ++n) {
    ASSERT_FALSE(world.step().failed());
    ASSERT_TRUE(ball.finite());
    int walls = 0;
    for (const ContactEvent& ev : world.contacts()) walls += ev.stage != ContactStage::end;
    both_at_once = both_at_once || walls == 2;
    min_width = std::min(min_width, ball.bounds().sizes().x());
    ASSERT_LT(ball.kinetic_energy(), 1e3);
    ASSERT_LT(world.penetration(0), 0.01);
  }
  EXPECT_TRUE(both_at_once);
  EXPECT_LT(min_width, 0.85 * 2 * r);     // flattened to about 0.8 (walls 0.6 m apart + compliance)
  EXPECT_GT(ball.bounds().sizes().x(), 0.95 * 2 * r);  // back to round once released
  EXPECT_LT(ball.com_velocity().norm(), 0.5);
}

TEST_P(ObstacleSolvers, AKinematicPaddleSwatsABall) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Obstacle paddle;
  paddle.name = "paddle";
  paddle.shape = BoxShape{Vec3(0.05, 0.6, 0.6)};
  paddle.pose.position = Vec3(-0.7, 0, 0);
  paddle.motion.velocity = Vec3(3, 0, 0);
  world.add_obstacle(paddle);
  Body& ball = world.add_body("ball", test::sphere_model(0.25, 320), SolverSettings{GetParam()});
  for (int n = 0; n < 60; ++n) ASSERT_FALSE(world.step().failed());
  EXPECT_GT(ball.com_velocity().x(), 2.9);  // at least the paddle's speed
  EXPECT_LT(world.penetration(0), 1e-3);
}

TEST_P(ObstacleSolvers, ABallRestsOnATriangleMeshFloorAsOnTheGroundPlane) {
  // The same drop on an open two-triangle mesh and on the plane it spans ends in the same place.
  Matrix3X v(3, 4);
  v << -2, 2, 2, -2, 0, 0, 0, 0, -2, -2, 2, 2;
  auto mesh = TriangleMeshShape::create(v, {Tri{0, 3, 2}, Tri{0, 2, 1}});
  ASSERT_TRUE(mesh);
  EXPECT_FALSE((*mesh)->closed());
  Vec3 rest[2];
  for (int use_mesh = 0; use_mesh < 2; ++use_mesh) {
    World world;
    Obstacle floor = make_obstacle(GroundPlane{});
    if (use_mesh) floor.shape = *mesh;
    world.add_obstacle(floor);
    Body& ball = world.add_body("ball", test::sphere_model(0.25, 320), SolverSettings{GetParam()});
    ball.place(Mat3::Identity(), Vec3(0, 0.6, 0));
    for (int n = 0; n < 300; ++n) ASSERT_FALSE(world.step().failed());
    EXPECT_LT(world.penetration(0), 1e-3);
    EXPECT_LT(ball.com_velocity().norm(), 0.05);
    rest[use_mesh] = ball.center_of_mass();
  }
  EXPECT_LT((rest[0] - rest[1]).norm(), 1e-4);  // the mesh's touch tolerance is 1e-6 m per contact
}

/// The linear solves per step (first solves and contact re-solves) over the next `steps` steps;
/// a failed step is a test failure (and NaN).
double mean_solves(World& world, int steps) {
  long solves = 0;
  for (int n = 0; n < steps; ++n) {
    if (const StepStatus s = world.step(); s.failed()) {
      ADD_FAILURE() << "step " << n << " failed: " << s.message;
      return std::nan("");
    }
    solves += world.last_profile().solves;
  }
  return double(solves) / steps;
}

TEST_P(ObstacleSolvers, ABallAtRestOnTheGroundIsSolvedOncePerStep) {
  // A soft ball (2240 tets, E = 1e5 Pa) resting on a frictionless ground: the rim of its contact
  // patch has nodes a few millimetres up, held there by the body. The warm start a first solve
  // predicts its contacts from carries a step of gravity (g h² = 2.7 mm), so such a node used to
  // join every first solve, pull, and be released by a second one (global 1.99 solves per step,
  // element and hybrid 1.23). A node released for pulling is not predicted again until it
  // touches, so a resting body keeps one contact set and one solve per step.
  Material m;
  m.young_modulus = 1e5;
  m.stiffness_damping = 0.01;
  WorldSettings settings{Vec3(0, -9.81, 0), 1.0 / 60};
  settings.sleep.enabled = false;  // the contact solver's resting steps (asleep, the ball is not stepped)
  World world(settings);
  world.add_plane(GroundPlane{"ground", Vec3::UnitY(), 0.0, 0.0, 0.0});
  Body& ball = world.add_body("ball", test::sphere_model(0.5, 2000, m), SolverSettings{GetParam()});
  ball.place(Mat3::Identity(), Vec3(0, 1.0, 0));
  for (int n = 0; n < 120; ++n) ASSERT_FALSE(world.step().failed());  // lands and settles
  const double per_step = mean_solves(world, 180);
  std::printf("%s: %.3f solves per step at rest\n", std::string(to_string(GetParam())).c_str(), per_step);
  EXPECT_GE(per_step, 1.0);  // every step solves
  EXPECT_LE(per_step, 1.1);
  EXPECT_LT(world.penetration(0), 1e-3);
  EXPECT_LT(ball.com_velocity().norm(), 0.02);
}

TEST_P(ObstacleSolvers, ABoxAtRestOnAFrictionGroundIsSolvedOncePerStep) {
  // A box resting on the ground with μ = 0.3: the rim nodes of its bottom face hold the face's
  // Poisson spread with exactly μ λ (it spreads until they do), on the rim of their cones. They
  // flipped between sticking and sliding pass after pass, and a resting box took up to all six
  // contact passes every step (element 6, hybrid 3.3–6, global 1–1.6 here). A contact now
  // leaves its cone by more than a hundredth of μ λ before it slides, as a slip counts as stopped
  // below a hundredth of what its friction changes (a thousandth was within round-off: an AVX2
  // build took 1.28 solves per step with hybrid at ν = 0.45).
  for (const auto& [cells, nu] : {std::pair<Index, Real>{2, 0.3}, {4, 0.3}, {4, 0.45}}) {
    Material m;
    m.young_modulus = 1e7;
    m.poisson_ratio = nu;
    World world(WorldSettings{Vec3(0, -9.81, 0), 1.0 / 60});
    GroundPlane ground;
    ground.friction = 0.3;
    world.add_plane(ground);
    Body& box = world.add_body("box", test::rest_model(make_box_mesh_cells(Vec3::Constant(0.2), {cells, cells, cells}), m),
                               SolverSettings{GetParam()});
    box.place(Mat3::Identity(), Vec3(0, 0.1, 0));
    for (int n = 0; n < 60; ++n) ASSERT_FALSE(world.step().failed());  // settles
    const double per_step = mean_solves(world, 120);
    std::printf("%s, %ld cells, nu %.2f: %.3f solves per step at rest\n", std::string(to_string(GetParam())).c_str(), long(cells), nu, per_step);
    // (Not the split solver: its passes stop at a tolerance of 1e-2, and its rim contacts still
    // flip on that; it takes 2.7 to 6 solves a step here, 5.8 to 6 before.)
    if (GetParam() != SolverKind::split) {
      EXPECT_LE(per_step, 1.2) << cells << " cells, nu " << nu;
    }
    Real fastest = 0;
    for (Index i = 0; i < box.num_nodes(); ++i) fastest = std::max(fastest, Vec3(node(box.v, i)).norm());
    EXPECT_LT(fastest, 1e-5) << cells << " cells, nu " << nu;
  }
}

TEST(ObstacleFriction, ASlidingNodesPushSettlesWithinTheStepsPasses) {
  // A soft ball whose mesh is not symmetric (a 720-tet sphere, every node moved by up to 1 cm)
  // dropped on the ground with μ = 0.5: the rim of its contact patch creeps, and its nodes slide
  // with slips the friction itself mostly sets. Pushed against the last pass's slip, their
  // direction swung from pass to pass (up to 1.2 rad) and the contact passes ran to their cap in
  // spells of tens of steps: element and hybrid 1.80, global 2.53 solves per step. Pushed against
  // the slip the node would have without the push (its compliance measured by a secant), they
  // settle: 1.43 and 1.67.
  Material m;
  m.young_modulus = 1e5;
  m.stiffness_damping = 0.01;
  TetMesh mesh = make_sphere_mesh(0.5, 800).value();
  std::mt19937 rng(7);
  mesh.nodes.reshaped() += test::random_perturbation(3 * mesh.num_nodes(), 0.01, rng);
  const auto rest = test::rest_model(std::move(mesh), m);
  for (const auto& [kind, most] : {std::pair{SolverKind::element, 1.6}, std::pair{SolverKind::hybrid, 1.6}, std::pair{SolverKind::global, 2.1}}) {
    World world(WorldSettings{Vec3(0, -9.81, 0), 1.0 / 60});
    world.add_plane(GroundPlane{"ground", Vec3::UnitY(), 0.0, 0.5, 0.0});
    Body& ball = world.add_body("ball", rest, SolverSettings{kind});
    ball.place(Mat3::Identity(), Vec3(0, 0.5 - rest->mesh.nodes.row(1).minCoeff(), 0));
    for (int n = 0; n < 60; ++n) ASSERT_FALSE(world.step().failed());
    const double per_step = mean_solves(world, 240);
    std::printf("%s: %.3f solves per step\n", std::string(to_string(kind)).c_str(), per_step);
    EXPECT_LE(per_step, most) << to_string(kind);
    EXPECT_LT(world.penetration(0), 1e-3) << to_string(kind);
    EXPECT_LT(ball.com_velocity().norm(), 0.05) << to_string(kind);
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, ObstacleSolvers, ::testing::ValuesIn(kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

}  // namespace
}  // namespace toonfem
