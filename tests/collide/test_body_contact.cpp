// Contact between deformable bodies: momentum, fast head-on impacts, a resting stack, a pile of
// 40 balls in a box, contact events and determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>

#include "test_util.hpp"
#include "toonfem/collide/geometry.hpp"
#include "toonfem/collide/obstacle.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

class BodyContactSolvers : public ::testing::TestWithParam<SolverKind> {
 protected:
  SolverSettings solver() const { return SolverSettings{GetParam()}; }
};

/// Every body's node positions, one after the other (to compare runs bit for bit).
VecX all_positions(const World& w) {
  VecX all(0);
  for (Index b = 0; b < w.num_bodies(); ++b) {
    VecX next(all.size() + w.body(b).x.size());
    next << all, w.body(b).x;
    all = next;
  }
  return all;
}

Vec3 total_momentum(const World& w) {
  Vec3 p = Vec3::Zero();
  for (Index b = 0; b < w.num_bodies(); ++b) p += w.body(b).linear_momentum();
  return p;
}

Real largest_penetration(const World& w) {
  Real d = 0;
  for (Index b = 0; b < w.num_bodies(); ++b) d = std::max(d, w.penetration(b));
  return d;
}

TEST_P(BodyContactSolvers, AHeadOnCollisionWithoutGravityConservesLinearMomentum) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  const auto big = test::sphere_model(0.5, 560), small = test::sphere_model(0.3, 320);
  Body& a = world.add_body("a", big, solver());
  Body& b = world.add_body("b", small, solver());
  a.place(Mat3::Identity(), Vec3(-1, 0, 0));
  b.place(Mat3::Identity(), Vec3(1, 0.1, 0));
  a.set_rigid_velocity(Vec3(3, 0, 0), Vec3::Zero());
  b.set_rigid_velocity(Vec3(-4, 0, 0), Vec3::Zero());
  const Vec3 p0 = total_momentum(world);
  bool touched = false;
  for (int n = 0; n < 120; ++n) {
    ASSERT_FALSE(world.step().failed());
    touched = touched || !world.body_contacts().empty();
    ASSERT_LT((total_momentum(world) - p0).norm(), 1e-6 * p0.norm()) << "step " << n;
  }
  EXPECT_TRUE(touched);
  EXPECT_LT(a.com_velocity().x(), b.com_velocity().x());  // separating
  EXPECT_LT(largest_penetration(world), 0.01 * 0.3);
}

TEST_P(BodyContactSolvers, TwoBallsAt20MetresPerSecondEachHitAndSeparate) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  // Rubber balls: at E = 1e5 Pa the elastic wave speed √(E/ρ) is 10 m/s, four times slower than
  // the 40 m/s closing speed, and no elastic model keeps such jelly balls apart (they merge and
  // invert); rubber at 1e7 Pa has 100 m/s.
  Material rubber;
  rubber.young_modulus = 1e7;
  const auto model = test::sphere_model(0.25, 320, rubber);
  Body& a = world.add_body("a", model, solver());
  Body& b = world.add_body("b", model, solver());
  a.place(Mat3::Identity(), Vec3(-1.5, 0, 0));
  b.place(Mat3::Identity(), Vec3(1.5, 0.05, 0));
  a.set_rigid_velocity(Vec3(20, 0, 0), Vec3::Zero());
  b.set_rigid_velocity(Vec3(-20, 0, 0), Vec3::Zero());
  bool touched = false;
  for (int n = 0; n < 90; ++n) {
    ASSERT_FALSE(world.step().failed());
    ASSERT_TRUE(a.finite() && b.finite());
    touched = touched || !world.body_contacts().empty();
    // Never through each other: a stays on its side.
    ASSERT_LT(a.center_of_mass().x(), b.center_of_mass().x()) << "step " << n;
  }
  EXPECT_TRUE(touched);
  // Bounced back. Implicit Euler at 1/60 s keeps little of a 1e7 Pa ball's impact energy (element:
  // 2.5 m/s of 40); the split solver's single pass is more dissipative still in the stiff modes
  // (its matrix over-estimates shear stiffness), and separates at 0.85 m/s.
  const Real bounce = GetParam() == SolverKind::split ? 0.5 : 1.0;
  EXPECT_LT(a.com_velocity().x(), -bounce);
  EXPECT_GT(b.com_velocity().x(), bounce);
  EXPECT_LT(largest_penetration(world), 0.01 * 0.25);
}

TEST_P(BodyContactSolvers, AStackOfThreeSoftBodiesRestsOnTheGround) {
  World world;
  world.add_plane(GroundPlane{});
  // Soft, but stiff enough to stand: the stack is a free-standing column of height L = 1.2 m and
  // section a = 0.4 m, whose Euler load π²EI/(4L²), I = a⁴/12, is 365 N at E = 1e5 Pa, below the
  // 1256 N weight of the two upper boxes — such a stack buckles (every solver topples it). At
  // E = 1e6 Pa the load is 3650 N, three times the weight.
  Material m;
  m.young_modulus = 1e6;
  const auto cube = test::rest_model(make_box_mesh(Vec3(0.4, 0.4, 0.4), 384), m);
  std::vector<Body*> stack;
  for (int k = 0; k < 3; ++k) {
    Body& b = world.add_body("box" + std::to_string(k), cube, solver());
    b.place(Mat3::Identity(), Vec3(0.01 * k, 0.2 + 0.41 * k, 0));
    stack.push_back(&b);
  }
  const int steps = 600;  // 10 s at 60 Hz
  std::vector<Real> lo(3, 1e9), hi(3, -1e9);
  for (int n = 0; n < steps; ++n) {
    ASSERT_FALSE(world.step().failed());
    if (n >= steps / 2)  // after settling: the jitter of the last 5 s
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], stack[k]->center_of_mass().y());
        hi[k] = std::max(hi[k], stack[k]->center_of_mass().y());
      }
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(hi[k] - lo[k], 1e-3) << "box " << k << " jitters";
    // No sinking: each box stands on the one below at about its (compressed) height.
    EXPECT_GT(stack[k]->center_of_mass().y(), 0.2 + 0.4 * k - 0.02) << "box " << k;
  }
  EXPECT_LT(largest_penetration(world), 1e-3);
}

/// A stiff 0.2 m box (2 × 2 × 2 cells, E = 1e7 Pa) set 1 mm above a 4 × 0.2 × 1 m slab of 0.5 m
/// cells (global), the slab pinned or lying on the ground; top: the slab's top.
Body& stiff_box_on_slab(World& world, bool pinned, const SolverSettings& box_solver, Real& top) {
  Material stiff;
  stiff.young_modulus = 1e7;
  Body& slab = world.add_body("slab", test::rest_model(make_box_mesh_cells(Vec3(4, 0.2, 1), {8, 1, 2}), stiff),
                              SolverSettings{SolverKind::global});
  top = 0.1;
  if (pinned) {
    slab.fixed.assign(slab.num_nodes(), 1);
  } else {
    world.add_plane(GroundPlane{});
    slab.place(Mat3::Identity(), Vec3(0, 0.1, 0));
    top = 0.2;
  }
  Body& box = world.add_body("box", test::rest_model(make_box_mesh_cells(Vec3::Constant(0.2), {2, 2, 2}), stiff), box_solver);
  box.place(Mat3::Identity(), Vec3(-1.2, top + 0.1 + 1e-3, 0));
  return box;
}

TEST_P(BodyContactSolvers, ABoxRestsOnAThinBodyWithLargeTrianglesPinnedOrLying) {
  // A 0.2 m slab of 0.5 m cells: a node of the box above it lies behind the slab's bottom face
  // too, within the reach of that face's leaf, and counted as 0.3 m deep inside until the inside
  // of the slab was asked: the box was driven down into the slab at the separation speed.
  for (const bool pinned : {true, false}) {
    World world;
    Real top = 0;
    Body& box = stiff_box_on_slab(world, pinned, solver(), top);
    Real fastest = 0;
    for (int n = 0; n < 60; ++n) {
      ASSERT_FALSE(world.step().failed()) << n;
      fastest = std::max(fastest, box.v.cwiseAbs().maxCoeff());
    }
    EXPECT_NEAR(box.center_of_mass().y(), top + 0.1, 2e-3) << (pinned ? "pinned" : "lying");
    EXPECT_LT(fastest, 0.5) << (pinned ? "pinned" : "lying");  // a 1 mm drop: nothing faster than the landing
    EXPECT_LT(box.v.cwiseAbs().maxCoeff(), 1e-2) << (pinned ? "pinned" : "lying");
    EXPECT_LT(largest_penetration(world), 1e-3) << (pinned ? "pinned" : "lying");
  }
}

TEST_P(BodyContactSolvers, AStiffBoxOnASlabComesToRest) {
  // The box of the test above, over 5 s instead of at one step. Friction was updated with the
  // compliance of the pair's sliding mode, at which the box's torsion (twice as compliant) sits at
  // its stability limit: the rounds rang and the resting box's nodes shook at 6–9 mm/s (90th
  // percentile of steps 60–300) with bursts of 1.7–11 cm/s, with every solver. Friction now steps
  // with the compliance it measures on the gripping contacts (docs/collision.md, Response).
  for (const bool pinned : {true, false}) {
    World world;
    Real top = 0;
    Body& box = stiff_box_on_slab(world, pinned, solver(), top);
    std::vector<Real> fastest;
    for (int n = 0; n < 300; ++n) {
      ASSERT_FALSE(world.step().failed()) << n;
      if (n >= 60) fastest.push_back(box.v.cwiseAbs().maxCoeff());
    }
    std::sort(fastest.begin(), fastest.end());
    const Real p90 = fastest[fastest.size() * 9 / 10], worst = fastest.back();
    std::printf("%-7s box on a %s slab, steps 60-300: fastest node median %.4f, 90th percentile %.4f, worst %.4f m/s\n",
                std::string(to_string(GetParam())).c_str(), pinned ? "pinned" : "lying", fastest[fastest.size() / 2], p90, worst);
    EXPECT_LT(p90, 5.5e-3) << (pinned ? "pinned" : "lying");
    EXPECT_LT(worst, 3e-2) << (pinned ? "pinned" : "lying");
  }
}

TEST_P(BodyContactSolvers, ABoxSlidingOnAnotherBodyBrakesAtMuGAndStops) {
  // Body–body Coulomb friction (μ = 0.3) on a pinned slab of 0.1 m cells: the slab's nodes lie in
  // the plane of the box's bottom, on the bottom edge of its front face. That face once caught
  // them and stopped a 3 m/s slide within a step (the box hopped, 9 times its weight).
  struct Slide {
    Real deceleration, velocity, hop, creep;
  };
  const auto slide = [&](Real v0) {
    World world;
    Material stiff;
    stiff.young_modulus = 1e7;
    Body& slab = world.add_body("slab", test::rest_model(make_box_mesh_cells(Vec3(4, 0.2, 1), {40, 2, 10}), stiff),
                                SolverSettings{SolverKind::global});
    slab.fixed.assign(slab.num_nodes(), 1);
    Body& box = world.add_body("box", test::rest_model(make_box_mesh_cells(Vec3::Constant(0.2), {2, 2, 2}), stiff), solver());
    box.place(Mat3::Identity(), Vec3(-1.2, 0.201, 0));
    for (int n = 0; n < 30; ++n) EXPECT_FALSE(world.step().failed());  // settle
    box.set_rigid_velocity(Vec3(v0, 0, 0), Vec3::Zero());
    Slide s{0, 0, 0, 0};
    Real v_early = 0, x_half = 0;
    for (int n = 1; n <= 60; ++n) {
      EXPECT_FALSE(world.step().failed());
      s.hop = std::max(s.hop, std::abs(box.com_velocity().y()));
      if (n == 6) v_early = box.com_velocity().x();
      if (n == 30) {
        s.velocity = box.com_velocity().x();
        s.deceleration = (v_early - s.velocity) / (24.0 / 60);
        x_half = box.center_of_mass().x();
      }
    }
    s.creep = std::abs(box.center_of_mass().x() - x_half);
    return s;
  };
  const Real mu_g = 0.3 * 9.81;
  const Slide fast = slide(3);
  EXPECT_NEAR(fast.deceleration, mu_g, 0.03 * mu_g);
  EXPECT_NEAR(fast.velocity, 3 - mu_g * 0.5, 0.1);
  EXPECT_LT(fast.hop, 0.02);  // m/s: it slides, it does not hop
  // Stops within 0.17 s, then stays: it creeps by less than a millimetre, its centre left
  // vibrating at 1–3 mm/s around the gripping nodes (measured).
  const Slide slow = slide(0.5);
  EXPECT_LT(std::abs(slow.velocity), 5e-3);
  EXPECT_LT(slow.creep, 1e-3);
}

TEST_P(BodyContactSolvers, FortyBallsPouredIntoABoxSettleWithoutPenetrating) {
  WorldSettings settings;
  settings.sleep.enabled = false;  // the contact solver's pile (tests/world/test_sleep.cpp puts one to sleep)
  World world(settings);
  world.add_plane(GroundPlane{});
  const Real half = 0.6;  // inner half width of the box
  test::add_box_walls(world, half);
  const Real r = 0.15;
  const auto ball = test::sphere_model(r, 107);
  int k = 0;
  for (int layer = 0; layer < 5 && k < 40; ++layer)
    for (int i = 0; i < 3 && k < 40; ++i)
      for (int j = 0; j < 3 && k < 40; ++j, ++k) {
        Body& b = world.add_body("ball" + std::to_string(k), ball, solver());
        b.place(Mat3::Identity(), Vec3(-0.36 + 0.36 * i + 0.02 * layer, 0.3 + 0.4 * layer, -0.36 + 0.36 * j));
        b.set_rigid_velocity(Vec3(0, -1, 0), Vec3::Zero());
      }
  ASSERT_EQ(world.num_bodies(), 40);
  // 7 s: the last balls of the pile find their gaps by rolling and sliding (measured with the
  // split solver: a ball still slides into a gap at 0.15 m/s at 5 s, all below 4 mm/s at 7 s).
  // The deepest node of any ball inside another, over every step: while they pour in (impacts at
  // up to 2.5 m/s) and once they pile up (from 1.5 s). A resting contact whose nodes hover a
  // fraction of a millimetre apart must keep its support, and nodes over the other ball's edges and
  // vertices count (before: 23–27% of r while pouring, 9–15% piled; now about 2% with every solver).
  Real pour = 0, piled = 0;
  double rounds = 0, space_rounds = 0;  // body–body re-solve rounds while piled
  for (int n = 0; n < 420; ++n) {
    const StepStatus s = world.step();
    ASSERT_FALSE(s.failed()) << s.message;
    Real& deepest = n < 90 ? pour : piled;
    for (const Real d : world.penetrations()) deepest = std::max(deepest, d);
    if (n >= 90) rounds += world.last_profile().contact_rounds, space_rounds += world.last_profile().contact_space_rounds;
  }
  EXPECT_LT(pour, 0.05 * r);
  EXPECT_LT(piled, 0.03 * r);
  std::printf("%s: rounds per step %.2f, in contact space %.2f; deepest pouring %.2f%%, piled %.2f%% of r\n",
              std::string(to_string(GetParam())).c_str(), rounds / 330, space_rounds / 330, 100 * pour / r, 100 * piled / r);
  // The global solver gives its compliance: the first round between bodies is solved in contact
  // space, and the heap then needs few more (measured 1.30 rounds per step, 0.70 of them in
  // contact space); the other solvers run secant rounds, which rarely converge (3.7 of 4).
  if (GetParam() == SolverKind::global) {
    EXPECT_GT(space_rounds / 330, 0.5);
    EXPECT_LT(rounds / 330, 2.0);
  } else {
    EXPECT_EQ(space_rounds, 0);
  }
  for (Index b = 0; b < world.num_bodies(); ++b) {
    ASSERT_TRUE(world.body(b).finite());
    EXPECT_LT(world.penetration(b), 0.01 * r) << world.body(b).name();
    EXPECT_LT(world.body(b).com_velocity().norm(), 0.2) << world.body(b).name();
  }
}

TEST_P(BodyContactSolvers, ContactEventsBeginPersistAndEnd) {
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  const auto model = test::sphere_model(0.25, 320);
  Body& a = world.add_body("a", model, solver());
  Body& b = world.add_body("b", model, solver());
  a.place(Mat3::Identity(), Vec3(-0.5, 0, 0));
  b.place(Mat3::Identity(), Vec3(0.5, 0, 0));
  a.set_rigid_velocity(Vec3(2, 0, 0), Vec3::Zero());
  b.set_rigid_velocity(Vec3(-2, 0, 0), Vec3::Zero());
  std::vector<ContactStage> seen_a;
  Real peak_impulse = 0;
  for (int n = 0; n < 60; ++n) {
    ASSERT_FALSE(world.step().failed());
    for (const ContactEvent& ev : world.contacts()) {
      if (ev.body != 0) continue;
      EXPECT_EQ(ev.obstacle, "b");
      EXPECT_EQ(ev.other_body, 1);
      if (ev.stage != ContactStage::end) {
        // From b towards a (the impulse-weighted mean over a curved patch). The split solver
        // separates the balls more slowly (its single pass is more dissipative), and its last step
        // of contact is a graze on the rim of the faceted patch, whose normal tilts further.
        EXPECT_LT(ev.normal.x(), GetParam() == SolverKind::split && ev.impulse < 0.05 * peak_impulse ? 0.0 : -0.7);
        peak_impulse = std::max(peak_impulse, ev.impulse);
        EXPECT_GT(ev.nodes, 0);
      }
      if (seen_a.empty() || seen_a.back() != ev.stage) seen_a.push_back(ev.stage);
      if (ev.stage == ContactStage::begin) {
        EXPECT_GT(ev.approach_speed, 3);
      }
    }
  }
  ASSERT_GE(seen_a.size(), 2u);
  EXPECT_EQ(seen_a.front(), ContactStage::begin);
  EXPECT_EQ(seen_a.back(), ContactStage::end);
}

TEST(BodyContact, ABodyNamedLikeAnObstacleHasItsOwnContactStages) {
  // Balls "ground" and "b" side by side on the ground plane, also named "ground": b touches an
  // obstacle and a body of the same name. The two contacts are told apart by the other body (−1
  // for the obstacle): when b is pushed away, its contact with the ball ends while the one with
  // the plane goes on, and every event names the body it is with.
  World world;
  world.add_plane(GroundPlane{});
  const auto model = test::sphere_model(0.2, 200);
  Body& ball = world.add_body("ground", model, SolverSettings{SolverKind::global});
  Body& b = world.add_body("b", model, SolverSettings{SolverKind::global});
  ball.place(Mat3::Identity(), Vec3(-0.2, 0.2, 0));
  b.place(Mat3::Identity(), Vec3(0.2, 0.2, 0));
  b.set_rigid_velocity(Vec3(-0.3, 0, 0), Vec3::Zero());
  std::map<std::pair<Index, Index>, std::vector<ContactStage>> stages;  // (body, other) → stages seen
  const auto seen = [&](Index body, Index other) { return stages[std::pair{body, other}]; };
  for (int n = 0; n < 90; ++n) {
    ASSERT_FALSE(world.step().failed());
    if (n == 40) b.set_rigid_velocity(Vec3(2, 0, 0), Vec3::Zero());  // pushed away along the plane
    for (const ContactEvent& ev : world.contacts()) {
      EXPECT_EQ(ev.obstacle, ev.other_body >= 0 ? world.body(ev.other_body).name() : std::string("ground"));
      auto& list = stages[std::pair{ev.body, ev.other_body}];
      if (list.empty() || list.back() != ev.stage) list.push_back(ev.stage);
    }
  }
  for (const auto& [body, other] : {std::pair<Index, Index>{1, 0}, {0, 1}}) {  // b with the ball "ground", both ways
    const std::vector<ContactStage> with_ball = seen(body, other);
    ASSERT_FALSE(with_ball.empty());
    EXPECT_EQ(with_ball.front(), ContactStage::begin);
    EXPECT_EQ(with_ball.back(), ContactStage::end);  // ended, though b still touches a "ground"
  }
  const std::vector<ContactStage> lives{ContactStage::begin, ContactStage::persist};
  EXPECT_EQ(seen(1, -1), lives);  // b on the plane "ground", still
  EXPECT_EQ(seen(0, -1), lives);
}

TEST_P(BodyContactSolvers, ABallSquashesOnABodyListedInSquashWithAndNotOnOthers) {
  // The squash reads body–body contact events exactly as obstacle ones: a ball dropped onto a
  // resting block squashes when the block is named in squash_with.
  for (const bool listed : {true, false}) {
    World world;
    world.add_plane(GroundPlane{});
    Material stiff;
    stiff.young_modulus = 1e6;
    Body& block = world.add_body("block", test::rest_model(make_box_mesh(Vec3(2, 0.4, 2), 600), stiff), solver());
    block.place(Mat3::Identity(), Vec3(0, 0.2, 0));
    Body& ball = world.add_body("ball", test::sphere_model(0.3, 560, stiff), solver());
    ball.place(Mat3::Identity(), Vec3(0, 1.8, 0));
    SquashStretchSettings p;
    p.max_stretch = 1.0;  // isolate the squash
    p.squash_with = {listed ? "block" : "ground"};
    ball.squash_stretch = p;
    bool squashed = false;
    Real smallest = 1;
    for (int n = 0; n < 90; ++n) {
      ASSERT_FALSE(world.step().failed());
      squashed = squashed || ball.squash_state.phase != SquashPhase::free;
      smallest = std::min(smallest, ball.squash_state.current);
    }
    EXPECT_EQ(squashed, listed);
    if (listed) {
      EXPECT_LT(smallest, 0.9);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, BodyContactSolvers, ::testing::ValuesIn(kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(BodyContact, ManyBodiesAreDeterministicForAnyThreadCount) {
  const auto run = [](std::unique_ptr<Executor> ex) {
    World world(WorldSettings{}, std::move(ex));
    world.add_plane(GroundPlane{});
    const auto ball = test::sphere_model(0.2, 107);
    for (int k = 0; k < 8; ++k) {
      Body& b = world.add_body("b" + std::to_string(k), ball, SolverSettings{SolverKind::global});
      b.place(Mat3::Identity(), Vec3(0.05 * (k % 3), 0.3 + 0.45 * k, 0.03 * (k % 2)));
    }
    for (int n = 0; n < 120; ++n) world.step();
    return all_positions(world);
  };
  const VecX serial = run(make_serial_executor());
  const VecX again = run(make_serial_executor());
  const VecX threaded = run(make_thread_pool_executor(2));
  EXPECT_EQ((serial - again).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((serial - threaded).cwiseAbs().maxCoeff(), 0.0);
}

/// Triangles wound so that their normals point away from the centre of the nodes (convex shapes).
std::vector<Tri> outward(const VecX& x, std::vector<Tri> tris) {
  Vec3 c = Vec3::Zero();
  for (Index i = 0; i < x.size() / 3; ++i) c += node(x, i);
  c /= static_cast<Real>(x.size() / 3);
  for (Tri& t : tris) {
    const Vec3 a = node(x, t[0]), b = node(x, t[1]), d = node(x, t[2]);
    if (triangle_normal(a, b, d).dot((a + b + d) / 3 - c) < 0) std::swap(t[1], t[2]);
  }
  return tris;
}

TEST(BodyContact, AHeapSolvedInContactSpaceIsDeterministicForAnyThreadCount) {
  // A heap's islands relax in parallel, each in its contacts' order (docs/collision.md), and the
  // re-solves, measures and secant rounds run over the thread pool: the result must not depend on
  // the thread count, for a heap with an island of hundreds of contacts too.
  long largest = 0;  // contacts of the largest island in any step of the serial run
  const auto run = [&](std::unique_ptr<Executor> ex, bool count) {
    World world(WorldSettings{}, std::move(ex));
    world.add_plane(GroundPlane{});
    test::add_box_walls(world, 0.45);
    Material m;
    m.young_modulus = 1e5;
    const auto ball = test::sphere_model(0.15, 107, m);
    for (int k = 0; k < 72; ++k) {
      const int layer = k / 9, i = (k / 3) % 3, j = k % 3;
      Body& b = world.add_body("ball" + std::to_string(k), ball, SolverSettings{SolverKind::global});
      b.place(Mat3::Identity(), Vec3(-0.3 + 0.3 * i + 0.02 * (layer % 2), 0.16 + 0.31 * layer, -0.3 + 0.3 * j));
    }
    for (int n = 0; n < 100; ++n) {
      const StepStatus st = world.step();
      EXPECT_FALSE(st.failed()) << st.message;
      if (st.failed()) break;
      if (!count) continue;
      DisjointSets islands;
      islands.reset(world.num_bodies());
      for (const BodyContact& c : world.body_contacts()) islands.join(c.body_a, c.body_b);
      std::map<Index, long> per_island;
      for (const BodyContact& c : world.body_contacts()) largest = std::max(largest, ++per_island[islands.find(c.body_a)]);
    }
    return all_positions(world);
  };
  const VecX serial = run(make_serial_executor(), true);
  const VecX threaded = run(make_thread_pool_executor(2), false);
  const VecX three = run(make_thread_pool_executor(3), false);
  EXPECT_GT(largest, 256) << "the heap never made an island of hundreds of contacts";
  ASSERT_EQ(serial.size(), threaded.size());
  ASSERT_EQ(serial.size(), three.size());
  EXPECT_EQ((serial - threaded).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((serial - three).cwiseAbs().maxCoeff(), 0.0);
}

TEST(BodyContact, SlabNodesOnASlidingBoxsBottomEdgesAreNoContactsWithItsSideOnFaces) {
  // A box (0.1 m cells) on a slab (0.1 m cells) with its front and back faces through rows of the
  // slab's top nodes (x = -1.1 and -1.3): those nodes lie on the faces' bottom edges, within the
  // skin of the faces and side-on to them. Taken as contacts, they stopped a 3 m/s slide in a
  // step (3 → 0.8 m/s) and made the box hop at 1.1 m/s (once the box's friction settled it there:
  // it had crept off the rows before). The box's bottom holds them.
  const auto surface_body = [](const TetMesh& m, const Vec3& offset) {
    VecX x(3 * m.nodes.cols());
    for (Index i = 0; i < m.nodes.cols(); ++i) node(x, i) = m.nodes.col(i) + offset;
    return std::pair{x, m.boundary};
  };
  auto slab_mesh = make_box_mesh_cells(Vec3(4, 0.2, 1), {40, 2, 10});
  auto box_mesh = make_box_mesh_cells(Vec3::Constant(0.2), {2, 2, 2});
  ASSERT_TRUE(slab_mesh && box_mesh);
  auto [xb, tb] = surface_body(*slab_mesh, Vec3::Zero());            // top at y = 0.1
  auto [xa, ta] = surface_body(*box_mesh, Vec3(-1.2, 0.2, 0));       // bottom at 0.1, front at x = -1.1
  auto slab = SphereTree::build(xb, tb), box = SphereTree::build(xa, ta);
  ASSERT_TRUE(slab && box);
  VecX va = VecX::Zero(xa.size()), vb = VecX::Zero(xb.size());
  for (Index i = 0; i < va.size() / 3; ++i) va[3 * i] = 3;
  const VecX ma = VecX::Ones(va.size() / 3), mb = VecX::Ones(vb.size() / 3);
  std::vector<char> none;
  ContactBody A{&xa, &va, &va, &ma, &none, &*box}, B{&xb, &vb, &vb, &mb, &none, &*slab};
  prepare_contact_body(A);
  prepare_contact_body(B);
  const BodyContactSettings settings;
  const Real h = 1.0 / 60;
  std::vector<BodyContact> out;
  find_body_contacts(0, A, settings.skin + 3 * h, 1, B, settings.skin, h, settings, out);
  for (const BodyContact& c : out) {
    const Vec3 p = c.body_a == 1 ? Vec3(node(xb, c.node)) : Vec3(node(xa, c.node));
    EXPECT_LT(std::abs(c.normal.x()), 0.5) << "node " << c.node << " of body " << c.body_a << " at " << p.transpose()
                                           << " against a face side-on to it";
  }
  EXPECT_FALSE(out.empty());  // the bodies do touch, bottom on top
}

TEST(BodyContact, ANodeJustAboveAThinBodyTouchesItsNearFaceAndNeverItsFarOne) {
  // A 4 × 0.2 × 1 m slab of 12 triangles, its bottom listed before its top or after it, and a
  // small tet whose lowest node is just above the top: lying behind the bottom face (within its
  // leaf's reach) is no contact with it, whatever the order the faces are met in.
  VecX xb(24);
  const auto corner = [](int i, int j, int k) { return 4 * i + 2 * j + k; };
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) node(xb, corner(i, j, k)) = Vec3(i ? 2 : -2, j ? 0.1 : -0.1, k ? 0.5 : -0.5);
  const auto quad = [&](std::vector<Tri>& t, int a, int b, int c, int d) {
    t.push_back({a, b, c});
    t.push_back({a, c, d});
  };
  for (const bool bottom_first : {true, false}) {
    std::vector<Tri> tris;
    const auto top = [&] { quad(tris, corner(0, 1, 0), corner(1, 1, 0), corner(1, 1, 1), corner(0, 1, 1)); };
    const auto bottom = [&] { quad(tris, corner(0, 0, 0), corner(1, 0, 0), corner(1, 0, 1), corner(0, 0, 1)); };
    if (bottom_first) bottom(); else top();
    if (bottom_first) top(); else bottom();
    quad(tris, corner(0, 0, 0), corner(1, 0, 0), corner(1, 1, 0), corner(0, 1, 0));
    quad(tris, corner(0, 0, 1), corner(1, 0, 1), corner(1, 1, 1), corner(0, 1, 1));
    quad(tris, corner(0, 0, 0), corner(0, 1, 0), corner(0, 1, 1), corner(0, 0, 1));
    quad(tris, corner(1, 0, 0), corner(1, 1, 0), corner(1, 1, 1), corner(1, 0, 1));
    auto slab = SphereTree::build(xb, outward(xb, tris));
    ASSERT_TRUE(slab);
    ASSERT_TRUE(slab->closed());
    struct Case {
      Real height, speed;  // of the tet's lowest node above the top face, m; its velocity along y, m/s
      bool touches;
    };
    for (const Case& k : {Case{5e-5, 0, true}, Case{2e-3, -0.5, true}, Case{2e-4, 0, false}, Case{0.05, 0, false}}) {
      const Real y = 0.1 + k.height;
      VecX xa(12);
      xa << 0.3, y, 0.1, 0.31, y + 0.01, 0.1, 0.3, y + 0.01, 0.11, 0.29, y + 0.01, 0.09;
      auto tet = SphereTree::build(xa, outward(xa, {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}}));
      ASSERT_TRUE(tet);
      VecX va = VecX::Zero(12), vb = VecX::Zero(24), ma = VecX::Ones(4), mb = VecX::Ones(8);
      for (Index i = 0; i < 4; ++i) va[3 * i + 1] = k.speed;
      std::vector<char> none;
      ContactBody A{&xa, &va, &va, &ma, &none, &*tet}, B{&xb, &vb, &vb, &mb, &none, &*slab};
      prepare_contact_body(A);
      prepare_contact_body(B);
      const BodyContactSettings settings;
      const Real h = 1.0 / 60;
      std::vector<BodyContact> out;
      find_body_contacts(0, A, settings.skin + h * std::abs(k.speed), 1, B, settings.skin, h, settings, out);
      bool lowest = false;
      for (const BodyContact& c : out) {
        if (c.body_a != 0) continue;
        EXPECT_GT(c.normal.y(), 0.99) << "node " << c.node << " at " << k.height << " m, bottom first " << bottom_first;
        EXPECT_GE(c.gap, 0) << "node " << c.node << " at " << k.height << " m";
        lowest = lowest || c.node == 0;
      }
      EXPECT_EQ(lowest, k.touches) << k.height << " m, " << k.speed << " m/s, bottom first " << bottom_first;
    }
  }
}

TEST(BodyContact, SettingsAreValidated) {
  BodyContactSettings s;
  EXPECT_TRUE(validate(s));
  s.friction = -1;
  EXPECT_FALSE(validate(s));
  s = {};
  s.iterations = 0;
  EXPECT_FALSE(validate(s));
  WorldSettings w;
  w.body_contact.restitution = 2;
  EXPECT_EQ(validate(w).error().field, "body_contact.restitution");
}

TEST(BodyContact, BroadPhaseFindsExactlyTheOverlappingPairs) {
  std::vector<Sphere> roots{{Vec3(0, 0, 0), 1}, {Vec3(1.5, 0, 0), 1}, {Vec3(5, 0, 0), 1}, {Vec3(0, 1.9, 0), 1}};
  const auto pairs = broad_phase(roots, {0, 0, 0, 0});
  const std::vector<std::pair<Index, Index>> expect{{0, 1}, {0, 3}};
  EXPECT_EQ(pairs, expect);
  const auto grown = broad_phase(roots, {0, 0, 1.6, 0});
  EXPECT_EQ(grown.size(), 3u);  // 1–2 now overlap
}

TEST(BodyContact, BroadPhaseAgreesWithEveryPairTested) {
  // Random spheres of mixed sizes in a slab (a pile's shape: wide in x and z), with margins, ties
  // in x and spheres that meet nothing: the sweep's pairs are exactly the brute-force ones, sorted.
  std::mt19937 rng(7);
  std::uniform_real_distribution<Real> u(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 1 + trial * 25;
    std::vector<Sphere> roots(n);
    std::vector<Real> margins(n);
    for (int i = 0; i < n; ++i) {
      roots[i] = {Vec3(4 * u(rng), 0.5 * u(rng), 4 * u(rng)), 0.05 + 0.3 * u(rng) * u(rng)};
      if (i % 7 == 3) roots[i].center.x() = roots[0].center.x();  // ties in the sweep's key
      if (i % 11 == 5) roots[i] = {Vec3::Zero(), -1e30};          // a body without a tree
      margins[i] = 0.05 * u(rng);
    }
    std::vector<std::pair<Index, Index>> expect;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) {
        const Real r = roots[i].radius + margins[i] + roots[j].radius + margins[j];
        if (r > 0 && (roots[i].center - roots[j].center).norm() <= r) expect.push_back({i, j});
      }
    EXPECT_EQ(broad_phase(roots, margins), expect) << n << " spheres";
  }
}

// Contacts that share no node cannot affect each other, and the node-level pass resolves each
// group of contacts joined by shared nodes on its own, the groups in parallel: forty groups (a
// body's three nodes falling onto another body's triangle, each at its own speed, slant and
// depth) resolved together on two threads give, bit for bit, what each group gives alone, and
// every contact ends no longer approaching than its target.
TEST(BodyContact, GroupsOfContactsSharingNoNodeAreResolvedOnTheirOwn) {
  constexpr int kGroups = 40;
  const Real h = 1.0 / 60;
  BodyContactSettings settings;
  std::mt19937 rng(11);
  std::uniform_real_distribution<Real> u(-1, 1);
  struct Bodies {
    std::vector<VecX> x, v, keep, mass;
    std::vector<std::vector<char>> fixed;
    std::vector<ContactBody> view;
  };
  Bodies start;
  std::vector<BodyContact> all;
  for (int g = 0; g < kGroups; ++g) {
    const Vec3 at(3.0 * g, 0, 0);
    VecX xa(9), va(9), xb(9), vb(9);
    for (int i = 0; i < 3; ++i) {
      xa.segment<3>(3 * i) = at + Vec3(0.2 + 0.2 * i, 0.001 * u(rng), 0.2 + 0.1 * u(rng));
      va.segment<3>(3 * i) = Vec3(3 * u(rng), -2 - 2 * u(rng), 3 * u(rng));
      vb.segment<3>(3 * i) = 0.5 * Vec3(u(rng), u(rng), u(rng));
    }
    xb << at.x(), 0, 0, at.x() + 1, 0, 0, at.x(), 0, 1;
    for (const VecX* x : {&xa, &xb}) start.x.push_back(*x);
    start.v.push_back(va), start.v.push_back(vb);
    for (int k = 0; k < 3; ++k) {
      BodyContact c;
      c.body_a = 2 * g, c.node = k, c.body_b = 2 * g + 1;
      c.triangle = {0, 1, 2};
      Vec3 w(1 + u(rng), 1 + u(rng), 1 + u(rng));
      c.weights = w / w.sum();
      c.normal = Vec3(0.3 * u(rng), 1, 0.3 * u(rng)).normalized();
      c.gap = 0.002 * u(rng);
      all.push_back(c);
    }
  }
  for (std::size_t b = 0; b < start.x.size(); ++b) {
    start.mass.push_back(VecX::Constant(3, b % 2 ? 2.0 : 1.0));
    start.fixed.emplace_back(3, 0);
  }
  // Resolves the contacts from the start state on copies of the bodies.
  const auto resolve = [&](std::vector<BodyContact> contacts, Executor* executor) {
    auto state = std::make_unique<Bodies>(start);
    state->keep = state->v;
    for (std::size_t b = 0; b < state->x.size(); ++b)
      state->view.push_back({&state->x[b], &state->v[b], &state->keep[b], &state->mass[b], &state->fixed[b], nullptr});
    resolve_body_contacts(contacts, state->view, h, settings, executor);
    return std::pair{std::move(state), contacts};
  };
  const auto threads = make_thread_pool_executor(2);
  const auto [together, contacts] = resolve(all, threads.get());
  const auto [serial, serial_contacts] = resolve(all, nullptr);
  for (std::size_t b = 0; b < start.v.size(); ++b) {
    EXPECT_EQ(together->v[b], serial->v[b]) << "body " << b;
    EXPECT_EQ(together->keep[b], serial->keep[b]) << "body " << b;
  }
  for (int g = 0; g < kGroups; ++g) {
    const auto [alone, alone_contacts] = resolve(std::vector<BodyContact>(all.begin() + 3 * g, all.begin() + 3 * g + 3), nullptr);
    for (const Index b : {2 * g, 2 * g + 1}) {
      EXPECT_EQ(together->v[b], alone->v[b]) << "group " << g << ", body " << b;
      EXPECT_EQ(together->keep[b], alone->keep[b]) << "group " << g << ", body " << b;
    }
    for (int k = 0; k < 3; ++k) {
      const BodyContact& c = contacts[3 * g + k];
      EXPECT_EQ(c.impulse, alone_contacts[k].impulse) << "group " << g << ", contact " << k;
      EXPECT_EQ(c.friction, alone_contacts[k].friction) << "group " << g << ", contact " << k;
      EXPECT_EQ(c.impulse, serial_contacts[3 * g + k].impulse) << "group " << g << ", contact " << k;
      EXPECT_GE(relative_normal_velocity(c, together->view), contact_target(c, h, settings) - 1e-9) << "group " << g << ", contact " << k;
    }
  }
}

// The node-level pass lands every contact even where friction at one contact moves the triangle
// another contact leans on along that contact's normal (curved surfaces, a pile's impacts): a node
// of a slides fast over b's triangle while a second node of a meets the same triangle on a
// slanted normal; the first contact's friction drags the triangle into the second node.
TEST(BodyContact, NoContactIsLeftApproachingAfterTheFrictionOfItsNeighbours) {
  VecX xa(6), va(6), xb(9), vb(9);
  xa << 0.1, 0, 0.1, 0.2, 0, 0.2;
  xb << 0, 0, 0, 1, 0, 0, 0, 0, 1;
  const VecX ma = VecX::Constant(2, 1.0), mb = VecX::Constant(3, 1.0);
  const std::vector<char> free_a(2, 0), free_b(3, 0);
  for (const Real slide : {1.0, 5.0, 20.0})
    for (const Real lean : {0.3, 0.6, 0.9}) {
      va << slide, -1, 0, 0, -0.1, 0;
      vb.setZero();
      VecX keep_a = va, keep_b = vb;
      std::vector<ContactBody> bodies(2);
      bodies[0] = {&xa, &va, &keep_a, &ma, &free_a, nullptr};
      bodies[1] = {&xb, &vb, &keep_b, &mb, &free_b, nullptr};
      std::vector<BodyContact> contacts(2);
      for (int k = 0; k < 2; ++k) {
        contacts[k].body_a = 0;
        contacts[k].node = k;
        contacts[k].body_b = 1;
        contacts[k].triangle = {0, 1, 2};
        contacts[k].weights = Vec3::Constant(1.0 / 3);
        contacts[k].gap = 0;
      }
      contacts[0].normal = Vec3::UnitY();
      contacts[1].normal = Vec3(lean, std::sqrt(1 - lean * lean), 0);  // the triangle's drag in +x closes it
      const BodyContactSettings settings;
      const Real h = 1.0 / 60;
      resolve_body_contacts(contacts, bodies, h, settings);
      for (const BodyContact& c : contacts) {
        EXPECT_GE(relative_normal_velocity(c, bodies), contact_target(c, h, settings) - 1e-9)
            << "slide " << slide << " m/s, lean " << lean << ", contact of node " << c.node;
        EXPECT_GE(c.impulse, 0);
      }
      // Friction still acted: the sliding node was slowed, within the cone of its contact.
      const Real slowed = slide - va[0];
      EXPECT_GT(slowed, 0) << "slide " << slide;
      EXPECT_LE(slowed, settings.friction * contacts[0].impulse / ma[0] * (1 + 1e-9) + 1e-12) << "slide " << slide;
    }
}

// A soft body's face turns within a step. A node that slides over it and lands on the face's
// start plane ends behind the face as it is at the end of the step (a 1000-ball pile: 1.3% of a
// radius); the node-level pass lands it on the turned face, with equal and opposite impulses.
TEST(BodyContact, ANodeSlidingOverATurningFaceEndsOnTheFaceAsItIsAtTheEndOfTheStep) {
  const Real h = 1.0 / 60;
  for (const Real spin : {0.0, 4.0, 8.0}) {  // rad/s about −x: the face turns by spin·h (up to 7.6°)
    VecX xa(3), va(3), xb(9), vb(9);
    xa << 0, 0.001, -1.0 / 3;
    va << 0, -1, 3;  // down onto the face at its centroid, and along it towards the rising corner
    xb << -1, 0, -1, 1, 0, -1, 0, 0, 1;
    const Vec3 centroid(0, 0, -1.0 / 3);  // the face turns about it, its far corner rising
    for (int i = 0; i < 3; ++i) vb.segment<3>(3 * i) = Vec3(-spin, 0, 0).cross(Vec3(xb.segment<3>(3 * i)) - centroid);
    const VecX ma = VecX::Constant(1, 1.0), mb = VecX::Constant(3, 1.0);
    const std::vector<char> free_a(1, 0), free_b(3, 0);
    VecX keep_a = va, keep_b = vb;
    std::vector<ContactBody> bodies(2);
    bodies[0] = {&xa, &va, &keep_a, &ma, &free_a, nullptr};
    bodies[1] = {&xb, &vb, &keep_b, &mb, &free_b, nullptr};
    const Vec3 momentum = ma[0] * va.head<3>() + vb.segment<3>(0) + vb.segment<3>(3) + vb.segment<3>(6);
    std::vector<BodyContact> contacts(1);
    BodyContact& c = contacts[0];
    c.body_a = 0, c.node = 0, c.body_b = 1;
    c.triangle = {0, 1, 2};  // wound against the contact normal, as a test may: only its turn counts
    c.weights = Vec3::Constant(1.0 / 3);  // the point below the node: an impulse there turns nothing
    c.normal = Vec3::UnitY();
    c.gap = 0.001;
    BodyContactSettings settings;
    settings.friction = 0;  // the node slides on
    resolve_body_contacts(contacts, bodies, h, settings);
    // The face and the node at the end of the step.
    const auto end = [&](const VecX& x, const VecX& v, Index i) { return Vec3(x.segment<3>(3 * i) + h * v.segment<3>(3 * i)); };
    const Vec3 e0 = end(xb, vb, 0), e1 = end(xb, vb, 1), e2 = end(xb, vb, 2);
    Vec3 n = (e1 - e0).cross(e2 - e0).normalized();
    if (n.y() < 0) n = -n;
    const Real end_gap = n.dot(end(xa, va, 0) - e0);
    EXPECT_GE(end_gap, -1e-7) << "spin " << spin;
    EXPECT_LT(end_gap, 1e-6) << "spin " << spin << ": pushed past the face";
    const Vec3 after = ma[0] * va.head<3>() + vb.segment<3>(0) + vb.segment<3>(3) + vb.segment<3>(6);
    EXPECT_LT((after - momentum).norm(), 1e-12 * momentum.norm()) << "spin " << spin;
    EXPECT_GT(c.impulse, 0);
    if (spin == 0) {  // a face that does not turn: exactly the start plane's landing
      EXPECT_NEAR(relative_normal_velocity(c, bodies), contact_target(c, h, settings), 1e-12);
    }
  }
}

}  // namespace
}  // namespace toonfem
