#include <gtest/gtest.h>

#include <random>

#include "test_util.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem {
namespace {

TEST(Rotation, ExtractsPolarRotationOfRandomMatrices) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<Real> u(-1, 1);
  for (int trial = 0; trial < 200; ++trial) {
    Mat3 A;
    for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = u(rng);
    if (A.determinant() < 0.05) continue;
    Mat3 R, S;
    polar_decomposition(A, R, S);
    Quat q = Quat::Identity();
    extract_rotation(A, q, {100, 1e-14});
    EXPECT_LT((q.toRotationMatrix() - R).norm(), 1e-8) << "trial " << trial;
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_LT((R * S - A).norm(), 1e-12);
    EXPECT_LT((S - S.transpose()).norm(), 1e-12);
  }
}

TEST(Rotation, NeverReturnsAReflectionForInvertedOrFlatMatrices) {
  std::mt19937 rng(2);
  for (int trial = 0; trial < 100; ++trial) {
    const Mat3 Q = test::random_rotation(rng);
    Mat3 A = Q * Vec3(1.0, 0.5, trial % 2 ? -0.3 : 0.0).asDiagonal();  // inverted or flat
    Quat q = Quat::Identity();
    extract_rotation(A, q);
    const Mat3 R = q.toRotationMatrix();
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_TRUE(R.allFinite());
  }
}

TEST(Rotation, WarmStartConvergesInFewIterations) {
  std::mt19937 rng(3);
  const Mat3 R0 = test::random_rotation(rng);
  const Mat3 A = Eigen::AngleAxis<Real>(0.01, Vec3::UnitZ()).toRotationMatrix() * R0 * Vec3(1.1, 0.9, 1.0).asDiagonal();
  Quat warm(R0), cold = Quat::Identity();
  const int warm_iterations = extract_rotation(A, warm, {100, 1e-10});
  const int cold_iterations = extract_rotation(A, cold, {100, 1e-10});
  EXPECT_LT(warm_iterations, cold_iterations);
  EXPECT_LT(warm_iterations, 30);
  EXPECT_LT((warm.toRotationMatrix() - cold.toRotationMatrix()).norm(), 1e-8);
}

TEST(Rotation, EulerAnglesComposeAboutFixedAxes) {
  const Mat3 R = rotation_from_euler_deg(Vec3(0, 0, 90));
  EXPECT_LT((R * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-12);
}

TEST(RigidMotion, RecoversTheCentreVelocityAndSpinOfARigidFieldFarFromTheOrigin) {
  // v = v₀ + ω × (x − c) over a real ball's nodes, 1 km from the origin: the one-pass moments
  // about a node give back c (the mass centre), v₀ and ω, and the inertia about c, to round-off
  // at the ball's scale.
  auto rest = test::sphere_model(0.3, 300);
  VecX x = rest->X;
  const Vec3 shift(1000, -2000, 500);
  for (Index i = 0; i < rest->num_nodes(); ++i) node(x, i) += shift;
  const Vec3 c = mass_center(rest->mass, x);
  const Vec3 v0(1, -2, 0.5), w(3, 1, -2);
  VecX v(x.size());
  for (Index i = 0; i < rest->num_nodes(); ++i) node(v, i) = v0 + w.cross(Vec3(node(x, i)) - c);
  const RigidMotion m = rigid_motion(rest->mass, x, v);
  EXPECT_LT((m.center - c).norm(), 1e-9);
  EXPECT_LT((m.velocity - v0).norm(), 1e-9);
  EXPECT_LT((m.spin - w).norm(), 1e-8);
  const Mat3 I = inertia_about(rest->mass, x, c);
  EXPECT_LT((m.inertia - I).norm(), 1e-9 * I.norm());
  // The same from momenta.
  VecX p = v;
  for (Index i = 0; i < rest->num_nodes(); ++i) node(p, i) *= rest->mass[i];
  const RigidMotion q = rigid_motion_of_momenta(rest->mass, x, p);
  EXPECT_LT((q.spin - w).norm(), 1e-8);
}

}  // namespace
}  // namespace toonfem
