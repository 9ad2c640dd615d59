// The contact solver on its own (collide/contact_solver.hpp): bodies stepped by a minimal loop of
// the world's phases 1–5 written out here, so what is tested is the contact module's part.
#include <gtest/gtest.h>

#include <numeric>

#include "test_util.hpp"
#include "toonfem/collide/contact_solver.hpp"

namespace toonfem {
namespace {

/// A few bodies, obstacles and a contact solver; step() does gravity, rotations, forces, the rhs,
/// the warm start, then the contact solver's first solve and phase 6, then the positions.
struct Rig {
  Real h = 1.0 / 60;
  Vec3 gravity = Vec3(0, -9.81, 0);
  std::vector<std::unique_ptr<Body>> bodies;
  std::vector<Obstacle> obstacles;
  ContactSolver contact;
  std::unique_ptr<Executor> executor = make_serial_executor();
  Real time = 0;
  long steps = 0;

  Body& add(std::shared_ptr<const RestModel> rest, const Vec3& at, SolverKind kind = SolverKind::element) {
    bodies.push_back(std::make_unique<Body>("b" + std::to_string(bodies.size()), std::move(rest), SolverSettings{kind}));
    Body& b = *bodies.back();
    b.place(Mat3::Identity(), at);
    contact.add_body(b, SphereTreeSettings{});
    return b;
  }
  void step() {
    contact.begin_step(obstacles, time, h, steps, executor.get());
    for (Index k = 0; k < static_cast<Index>(bodies.size()); ++k) {
      Body& b = *bodies[k];
      ASSERT_TRUE(b.solver().prepare(h, b.fixed));
      b.solver().update_rotations(b.x, b.v);
      VecX f_in;
      b.solver().internal_forces(b.x, f_in);
      ContactBodyStep& c = contact.body_step(k);
      c.rhs = h * f_in;
      c.v_new = b.v;
      for (Index i = 0; i < b.num_nodes(); ++i) {
        const Real m = b.rest().mass[i];
        node(c.rhs, i) += m * Vec3(node(b.v, i)) + h * m * gravity;
        node(c.v_new, i) += h * gravity;
      }
      contact.first_solve(k);
    }
    contact.solve();
    for (Index k = 0; k < static_cast<Index>(bodies.size()); ++k) {
      bodies[k]->x += h * contact.body_step(k).v_new;
      bodies[k]->v = contact.body_step(k).v_keep;
    }
    contact.refit();
    time += h;
    ++steps;
  }
  Vec3 momentum() const {
    Vec3 p = Vec3::Zero();
    for (const auto& b : bodies) p += b->linear_momentum();
    return p;
  }
};

std::shared_ptr<const RestModel> box(Real size = 0.2, Material m = {}) {
  return test::rest_model(make_box_mesh_cells(Vec3::Constant(size), {2, 2, 2}), m);
}

TEST(ContactSolver, ANodeMovingIntoTheGroundIsStoppedOnItAndTheEventBegins) {
  Rig rig;
  rig.obstacles.push_back(make_obstacle(GroundPlane{}));
  Body& b = rig.add(box(), Vec3(0, 0.1 + 1e-3, 0));
  b.set_rigid_velocity(Vec3(0, -2, 0), Vec3::Zero());
  rig.step();
  // The bottom face lands on the plane within the step: no node ends below it.
  for (Index i = 0; i < b.num_nodes(); ++i) EXPECT_GT(b.x[3 * i + 1], -1e-9) << "node " << i;
  ASSERT_EQ(rig.contact.events().size(), 1u);
  const ContactEvent& ev = rig.contact.events()[0];
  EXPECT_EQ(ev.stage, ContactStage::begin);
  EXPECT_EQ(ev.obstacle, "ground");
  EXPECT_NEAR(ev.approach_speed, 2 + 9.81 * rig.h, 0.05);
  EXPECT_EQ(ev.nodes, 9);  // the 3 × 3 nodes of the bottom face
  EXPECT_GT(ev.impulse, 0);
  rig.step();
  ASSERT_EQ(rig.contact.events().size(), 1u);
  EXPECT_EQ(rig.contact.events()[0].stage, ContactStage::persist);
}

TEST(ContactSolver, ABoxRestsOnTheGroundWithItsWeightAsTheNormalImpulse) {
  Rig rig;
  rig.obstacles.push_back(make_obstacle(GroundPlane{}));
  Material stiff;
  stiff.young_modulus = 1e7;
  Body& b = rig.add(box(0.2, stiff), Vec3(0, 0.1, 0));
  for (int n = 0; n < 120; ++n) rig.step();
  ASSERT_EQ(rig.contact.events().size(), 1u);
  EXPECT_NEAR(rig.contact.events()[0].impulse, b.rest().total_mass * 9.81 * rig.h, 1e-3 * b.rest().total_mass * 9.81 * rig.h);
  for (Index i = 0; i < b.num_nodes(); ++i) EXPECT_LT(Vec3(node(b.v, i)).norm(), 1e-6);
}

/// A box (E = 1e7 Pa unless said) set sliding along the ground at v0 with friction μ: its centre
/// of mass's velocity at `seconds` after, and its deceleration fitted between 0.1 s and `seconds`.
struct Slide {
  Real velocity;
  Real deceleration;
};

Slide slide(Real v0, Real mu, Real seconds, std::array<Index, 3> cells, SolverKind kind = SolverKind::element, Real E = 1e7) {
  Rig rig;
  GroundPlane ground;
  ground.friction = mu;
  rig.obstacles.push_back(make_obstacle(ground));
  Material material;
  material.young_modulus = E;
  Body& b = rig.add(test::rest_model(make_box_mesh_cells(Vec3::Constant(0.2), cells), material), Vec3(0, 0.1, 0), kind);
  for (int n = 0; n < 30; ++n) rig.step();  // settle
  b.set_rigid_velocity(Vec3(v0, 0, 0), Vec3::Zero());
  const int early = static_cast<int>(std::lround(0.1 / rig.h)), steps = static_cast<int>(std::lround(seconds / rig.h));
  Real v_early = 0;
  for (int n = 1; n <= steps; ++n) {
    rig.step();
    if (n == early) v_early = b.com_velocity().x();
  }
  const Real v = b.com_velocity().x();
  return {v, (v_early - v) / (seconds - 0.1)};
}

class SlidingFriction : public ::testing::TestWithParam<SolverKind> {};

// Was a known defect until 2026-12-22: a node that started a step sticking while its body slid
// (a contact landed at the end of the last step, or a resting one when the box was set sliding)
// gripped with an impulse far outside its cone, the box tipped within the solve, the nodes behind
// pulled and were released for the step, and only one or two nodes kept any friction: the box
// braked at 0.59 μ g (2 × 2 × 2 cells, global and hybrid) step after step. A contact now starts
// sliding when its slip is more than its friction can stop within the step.
TEST_P(SlidingFriction, ABoxBrakesAtMuGAndStopsAndStays) {
  // Sliding: dv/dt = −μ g on coarse and finer meshes, soft, default and stiff.
  const Real mu = 0.3, g = 9.81;
  for (const auto cells : {std::array<Index, 3>{2, 2, 2}, std::array<Index, 3>{4, 4, 4}})
    for (const Real E : {1e5, 1e7, 1e9}) {
      const Slide s = slide(3, mu, 0.5, cells, GetParam(), E);
      EXPECT_NEAR(s.deceleration, mu * g, 0.01 * mu * g) << cells[0] << " cells, E " << E;
      EXPECT_NEAR(s.velocity, 3 - mu * g * 0.5, 0.02) << cells[0] << " cells, E " << E;
    }
  for (const Real m : {0.1, 0.5}) EXPECT_NEAR(slide(3, m, 0.5, {4, 4, 4}, GetParam()).deceleration, m * g, 0.01 * m * g) << "mu " << m;
  // Without friction nothing slows it.
  EXPECT_NEAR(slide(3, 0, 0.5, {2, 2, 2}, GetParam()).velocity, 3, 1e-6);
  // Slow enough to stop within the time: it stops and stays (sticking, no creep back). The split
  // solver's passes stop at their tolerance, which leaves a few µm/s of elastic ringing.
  const Real still = GetParam() == SolverKind::split ? 1e-5 : 1e-6;
  EXPECT_NEAR(slide(0.5, mu, 0.5, {2, 2, 2}, GetParam()).velocity, 0, still);
  EXPECT_NEAR(slide(0.5, mu, 0.5, {4, 4, 4}, GetParam()).velocity, 0, still);
}

INSTANTIATE_TEST_SUITE_P(EverySolver, SlidingFriction,
                         ::testing::Values(SolverKind::element, SolverKind::global, SolverKind::hybrid, SolverKind::split),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(ContactSolver, TwoBodiesMeetingHeadOnConserveMomentumAndDoNotPassThrough) {
  for (const Real offset : {0.0, 0.05}) {
    Rig rig;
    rig.gravity = Vec3::Zero();
    Body& a = rig.add(test::sphere_model(0.1, 300), Vec3(-0.101, 0, 0));
    Body& b = rig.add(test::sphere_model(0.1, 300), Vec3(0.101, offset, 0));
    a.set_rigid_velocity(Vec3(2, 0, 0), Vec3::Zero());
    b.set_rigid_velocity(Vec3(-2, 0, 0), Vec3::Zero());
    const Vec3 p0 = rig.momentum();
    bool touched = false;
    for (int n = 0; n < 30; ++n) {
      rig.step();
      touched |= !rig.contact.body_contacts().empty();
      EXPECT_LT((rig.momentum() - p0).norm(), 1e-9 * a.rest().total_mass * 4) << "step " << n;
    }
    EXPECT_TRUE(touched);
    // They bounced apart: a moves left, b right, their centres more than two radii apart in x.
    EXPECT_LT(a.com_velocity().x(), 0) << "offset " << offset;
    EXPECT_GT(b.com_velocity().x(), 0) << "offset " << offset;
  }
}

TEST(ContactSolver, ResultsAreBitIdenticalWithOneAndTwoThreads) {
  const auto run = [](int threads) {
    Rig rig;
    rig.executor = threads > 1 ? make_thread_pool_executor(threads) : make_serial_executor();
    rig.obstacles.push_back(make_obstacle(GroundPlane{}));
    for (int k = 0; k < 4; ++k) {
      Body& b = rig.add(box(), Vec3(0.05 * k, 0.15 + 0.25 * k, 0.03 * k));
      b.set_rigid_velocity(Vec3(0, -1, 0), Vec3(0, 0, k));
    }
    for (int n = 0; n < 60; ++n) rig.step();
    std::vector<VecX> xs;
    for (const auto& b : rig.bodies) xs.push_back(b->x);
    return xs;
  };
  const auto one = run(1), two = run(2);
  for (std::size_t k = 0; k < one.size(); ++k) EXPECT_EQ(one[k], two[k]) << "body " << k;
}

// A heap large enough that its contact-space sweeps relax it in slabs (an island of 512 contacts
// or more: the slabs in parallel, then the seams between them) gives the same result, bit for bit,
// at one, two and three threads. 144 balls stacked touching in a 6 × 4 × 6 block on the ground.
TEST(ContactSolver, AHeapRelaxedInSlabsIsBitIdenticalWithOneTwoAndThreeThreads) {
  const auto model = test::sphere_model(0.1, 96, Material{1e5, 0.3, 1000, 0.0, 0.01});
  struct Result {
    std::vector<VecX> x;
    std::size_t contacts = 0;
    bool one_island = false;
  };
  const auto run = [&](int threads) {
    Rig rig;
    rig.executor = threads > 1 ? make_thread_pool_executor(threads) : make_serial_executor();
    rig.obstacles.push_back(make_obstacle(GroundPlane{}));
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 4; ++j)
        for (int k = 0; k < 6; ++k) rig.add(model, Vec3(0.199 * i, 0.1 + 0.199 * j, 0.199 * k), SolverKind::global);
    for (int n = 0; n < 20; ++n) rig.step();
    Result r;
    for (const auto& b : rig.bodies) r.x.push_back(b->x);
    const auto& contacts = rig.contact.body_contacts();
    r.contacts = contacts.size();
    std::vector<Index> root(rig.bodies.size());
    std::iota(root.begin(), root.end(), 0);
    const auto find = [&](Index b) {
      while (root[b] != b) b = root[b] = root[root[b]];
      return b;
    };
    for (const BodyContact& c : contacts) root[find(c.body_a)] = find(c.body_b);
    r.one_island = true;
    for (std::size_t b = 0; b < rig.bodies.size(); ++b) r.one_island = r.one_island && find(static_cast<Index>(b)) == find(0);
    return r;
  };
  const Result one = run(1), two = run(2), three = run(3);
  EXPECT_GE(one.contacts, 512u);  // in slabs
  EXPECT_TRUE(one.one_island);
  for (std::size_t k = 0; k < one.x.size(); ++k) {
    EXPECT_EQ(one.x[k], two.x[k]) << "body " << k;
    EXPECT_EQ(one.x[k], three.x[k]) << "body " << k;
  }
}

}  // namespace
}  // namespace toonfem
