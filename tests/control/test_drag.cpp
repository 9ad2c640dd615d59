// Dragging (issue 11): the viewer's drag is an implicit spring imposed as a velocity constraint,
// stable for any stiffness and step. A ball grabbed by a surface node and held still for 10 s at
// 1×, 10× and 1000× the viewer's stiffness (k = 400 M) stays bounded, every solver; the explicit
// spring it replaces blew the same ball up within a few steps at 1×.
#include <gtest/gtest.h>

#include <cstdio>

#include "test_util.hpp"
#include "toonfem/control/drag.hpp"

namespace toonfem {
namespace {

struct DragCase {
  SolverKind kind;
  Real factor;
};

class Drag : public ::testing::TestWithParam<DragCase> {};

TEST_P(Drag, ABallHeldStillByItsDragFor10sStaysBounded) {
  const auto [kind, factor] = GetParam();
  World world;  // the viewer's defaults: gravity, h = 1/60
  Body& ball = world.add_body("ball", test::sphere_model(0.5, 720), SolverSettings{kind});
  ball.place(Mat3::Identity(), Vec3(0, 2, 0));
  // Grabbed at its top node and held 0.3 m above it (as a mouse pulls and stops).
  Index top = 0;
  for (Index i = 0; i < ball.num_nodes(); ++i)
    if (node(ball.x, i).y() > node(ball.x, top).y()) top = i;
  NodeDrag d;
  d.node = top;
  d.target = Vec3(node(ball.x, top)) + Vec3(0.2, 0.3, 0);
  d.stiffness_per_mass = 400 * factor;
  ball.drag = d;
  const Real M = ball.rest().total_mass;
  // The energy a bounded hold may have: lifting the ball by its size, at most.
  const Real scale = M * 9.81 * 1.0;
  Real max_ke = 0, max_elastic = 0;
  for (int n = 0; n < 600; ++n) {
    const StepStatus s = world.step();
    ASSERT_FALSE(s.failed()) << s.message;
    max_ke = std::max(max_ke, ball.kinetic_energy());
    max_elastic = std::max(max_elastic, ball.elastic_energy());
  }
  const Real gap = (Vec3(node(ball.x, top)) - d.target).norm();
  std::printf("%s, %gx stiffness: kinetic energy at most %.3g J (%.3g J at the end), elastic at most %.3g J, node %.4f m from the target, "
              "%.3f of the ball below it\n",
              std::string(to_string(kind)).c_str(), factor, max_ke, ball.kinetic_energy(), max_elastic, gap,
              d.target.y() - ball.center_of_mass().y());
  EXPECT_TRUE(ball.finite());
  EXPECT_LT(max_ke, scale) << "the held ball gained energy";
  EXPECT_LT(max_elastic, scale);
  EXPECT_LT(ball.kinetic_energy(), 1e-2 * scale) << "settled";
  EXPECT_LT(gap, 0.1);  // the node is held near the target (the ball hangs from it)
  EXPECT_LT((ball.center_of_mass() - d.target).norm(), 1.0);
}

std::vector<DragCase> drag_cases() {
  std::vector<DragCase> c;
  for (SolverKind k : test::kAllSolvers)
    for (Real f : {1.0, 10.0, 1000.0}) c.push_back({k, f});
  return c;
}

INSTANTIATE_TEST_SUITE_P(Stiffness, Drag, ::testing::ValuesIn(drag_cases()), [](const auto& info) {
  return std::string(to_string(info.param.kind)) + "_" + std::to_string(static_cast<int>(info.param.factor)) + "x";
});

TEST(DragVelocity, IsTheImplicitStepOfTheSpringAndNeverOvershoots) {
  World world;
  Body& ball = world.add_body("ball", test::sphere_model(0.5, 156));
  ball.place(Mat3::Identity(), Vec3::Zero());
  NodeDrag d;
  d.node = 0;
  d.target = Vec3(node(ball.x, 0)) + Vec3(1, 0, 0);
  for (Real k : {1.0, 400.0, 4e5, 4e9}) {
    d.stiffness_per_mass = k;
    const Real h = 1.0 / 60;
    const Vec3 u = drag_velocity(d, ball, h);
    EXPECT_GT(u.x(), 0);
    EXPECT_LE(h * u.x(), 1.0 + 1e-12) << "a step never passes the target";
    EXPECT_NEAR(u.y(), 0, 1e-12);
  }
}

}  // namespace
}  // namespace toonfem
