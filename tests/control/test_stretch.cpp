// Velocity-driven stretch, (17)–(19), for every solver.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <numbers>

#include "test_util.hpp"
#include "toonfem/control/stretch.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

TEST(Stretch, FactorIsOneBelowTheThresholdMonotoneAndApproachesTheMaximum) {
  SquashStretchSettings p;  // sm 1.6, sc 0.25, α 0.5
  EXPECT_EQ(stretch_factor(p, 0.0), 1.0);
  EXPECT_EQ(stretch_factor(p, 0.5), 1.0);
  Real previous = 1;
  for (Real v = 0.6; v < 200; v *= 1.3) {
    const Real s = stretch_factor(p, v);
    EXPECT_GT(s, previous);
    EXPECT_LT(s, p.max_stretch);
    previous = s;
  }
  EXPECT_NEAR(stretch_factor(p, 1e7), p.max_stretch, 1e-6);
}

TEST(Stretch, MatrixPreservesVolumeAndStretchesAlongTheDirection) {
  const Vec3 d = Vec3(1, 2, -0.5).normalized();
  const Mat3 S = stretch_matrix(d, 1.45);
  EXPECT_NEAR(S.determinant(), 1.0, 1e-12);
  EXPECT_LT((S * d - 1.45 * d).norm(), 1e-12);
  const Vec3 across = d.cross(Vec3::UnitZ()).normalized();
  EXPECT_LT((S * across - across / std::sqrt(1.45)).norm(), 1e-12);
  EXPECT_LT((S - S.transpose()).norm(), 1e-12);
}

class StretchSolvers : public ::testing::TestWithParam<SolverKind> {};

TEST_P(StretchSolvers, FreeFlightSettlesStretchedAlongTheVelocityAtConstantVolume) {
  Material m;
  m.stiffness_damping = 0.05;
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  auto rest = test::sphere_model(0.5, 320, m);
  Body& body = world.add_body("ball", rest, SolverSettings{GetParam()});
  const Vec3 velocity(3, 1, -2);
  body.set_rigid_velocity(velocity, Vec3::Zero());
  body.squash_stretch = SquashStretchSettings{};
  for (int n = 0; n < 600; ++n) ASSERT_FALSE(world.step().failed());
  // Principal axes of the fitted affine map.
  Vec3 c = Vec3::Zero();
  for (Index i = 0; i < rest->num_nodes(); ++i) c += rest->mass[i] * node(body.x, i);
  c /= rest->total_mass;
  Mat3 Apq = Mat3::Zero(), Aqq = Mat3::Zero();
  for (Index i = 0; i < rest->num_nodes(); ++i) {
    const Vec3 p = node(body.x, i) - c, q = node(rest->X, i) - rest->rest_com;
    Apq += rest->mass[i] * p * q.transpose();
    Aqq += rest->mass[i] * q * q.transpose();
  }
  const Mat3 A = Apq * Aqq.inverse();
  Eigen::SelfAdjointEigenSolver<Mat3> eig(A * A.transpose());  // left stretch²: world-space axes
  const Vec3 longest = eig.eigenvectors().col(2);
  const Real angle = std::acos(std::min<Real>(1, std::abs(longest.dot(velocity.normalized())))) * 180 / std::numbers::pi;
  const Real s = stretch_factor(SquashStretchSettings{}, velocity.norm());
  const Real volume = mesh_quality(rest->mesh, body.x).volume / mesh_quality(rest->mesh).volume;
  std::printf("%s: stretch %.3f (target %.3f), longest axis %.2f deg off the velocity, volume %.4f of rest\n",
              std::string(to_string(GetParam())).c_str(), std::sqrt(eig.eigenvalues()(2)), s, angle, volume);
  EXPECT_LT(angle, 5.0);
  EXPECT_NEAR(volume, 1.0, 0.03);
  EXPECT_NEAR(std::sqrt(eig.eigenvalues()(2)), s, 0.05 * (s - 1) + 0.02);
  EXPECT_NEAR(body.stretch_state.stretch, s, 1e-6);
}

TEST_P(StretchSolvers, ABodyAtRestIsNotStretched) {
  World world;
  world.add_plane(GroundPlane{});
  Body& body = world.add_body("ball", test::sphere_model(0.5, 320), SolverSettings{GetParam()});
  body.place(Mat3::Identity(), Vec3(0, 0.6, 0));
  body.squash_stretch = SquashStretchSettings{};
  for (int n = 0; n < 240; ++n) ASSERT_FALSE(world.step().failed());
  EXPECT_EQ(body.stretch_state.stretch, 1.0);
  EXPECT_TRUE(body.control_strain.empty());
}

TEST_P(StretchSolvers, MomentumOfAFreeSpinningStretchedBodyIsUnchangedOver1000Steps) {
  // Control forces have no net force and their torque is removed; the momentum correction of
  // controlled bodies removes what the linearised step would add. Tolerance: round-off over 1000
  // steps of sums over a few hundred nodes, 1e-9 of the momentum.
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("ball", test::sphere_model(0.5, 320), SolverSettings{GetParam()});
  body.set_rigid_velocity(Vec3(4, 0, 1), Vec3(0.5, 2, 1));
  body.squash_stretch = SquashStretchSettings{};
  const Vec3 p0 = body.linear_momentum(), L0 = body.angular_momentum() - body.center_of_mass().cross(p0);
  for (int n = 0; n < 1000; ++n) ASSERT_FALSE(world.step().failed());
  const Vec3 p = body.linear_momentum(), L = body.angular_momentum() - body.center_of_mass().cross(p);
  EXPECT_GT(body.stretch_state.stretch, 1.2);
  EXPECT_LT((p - p0).norm(), 1e-9 * p0.norm());
  EXPECT_LT((L - L0).norm(), 1e-9 * L0.norm()) << "L0 " << L0.transpose() << " L " << L.transpose();
}

INSTANTIATE_TEST_SUITE_P(Solvers, StretchSolvers, ::testing::ValuesIn(test::kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

}  // namespace
}  // namespace toonfem
