// Deformation control (DESIGN §3): zero control is plain FEM to the bit, affine and displacement-
// field control reach their shapes, control forces add no net force (and no net torque once the
// momentum correction has run).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "test_util.hpp"
#include "toonfem/control/deformation_control.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

class Control : public ::testing::TestWithParam<SolverKind> {};

TEST_P(Control, ZeroControlStrainIsBitIdenticalToPlainFem) {
  const auto run = [&](bool with_zero_control) {
    World world;
    world.add_plane(GroundPlane{});
    Body& body = world.add_body("ball", test::sphere_model(0.4, 320), SolverSettings{GetParam()});
    body.place(Mat3::Identity(), Vec3(0, 1, 0));
    body.set_rigid_velocity(Vec3(1, 0, 0), Vec3(0, 0, 2));
    if (with_zero_control) body.control_strain.assign(body.rest().num_tets(), Vec6::Zero());
    for (int n = 0; n < 90; ++n) world.step();
    return body.x;
  };
  EXPECT_EQ(run(false), run(true));
}

/// Least-squares affine map from the rest shape to x (mass-weighted, about the centres of mass).
Mat3 fitted_affine(const RestModel& rest, const VecX& x) {
  Vec3 c = Vec3::Zero();
  for (Index i = 0; i < rest.num_nodes(); ++i) c += rest.mass[i] * node(x, i);
  c /= rest.total_mass;
  Mat3 Apq = Mat3::Zero(), Aqq = Mat3::Zero();
  for (Index i = 0; i < rest.num_nodes(); ++i) {
    const Vec3 p = node(x, i) - c, q = node(rest.X, i) - rest.rest_com;
    Apq += rest.mass[i] * p * q.transpose();
    Aqq += rest.mass[i] * q * q.transpose();
  }
  return Apq * Aqq.inverse();
}

TEST_P(Control, AffineControlSettlesAtTheControlledShape) {
  std::mt19937 rng(31);
  const Mat3 Q = test::random_rotation(rng);
  const Mat3 T = Q * Vec3(1.3, 0.85, 0.95).asDiagonal() * Q.transpose();  // a stretch, in the rest frame
  Material m;
  m.mass_damping = 2.0;  // settle quickly
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("ball", test::sphere_model(0.5, 320, m), SolverSettings{GetParam()});
  body.set_rigid_velocity(Vec3(0.2, 0, 0), Vec3(0, 0.5, 0));
  body.control_strain = {control_strain_from_affine(T)};
  for (int n = 0; n < 900; ++n) ASSERT_FALSE(world.step().failed());
  Mat3 R, U;
  polar_decomposition(fitted_affine(body.rest(), body.x), R, U);
  Mat3 R_t, U_t;
  polar_decomposition(T, R_t, U_t);
  EXPECT_LT((U - U_t).norm(), 0.02 * (U_t - Mat3::Identity()).norm()) << "U =\n" << U << "\ntarget\n" << U_t;
}

TEST_P(Control, DisplacementFieldControlReachesItsTargetNodes) {
  // A tapered, gently bent bar: x̂ = X + W(X), smooth, so the per-element targets are compatible.
  auto rest = test::rest_model(make_box_mesh_cells(Vec3(1.0, 0.2, 0.2), {10, 2, 2}), Material{1e5, 0.3, 1000, 2.0, 0.01});
  VecX target = rest->X;
  for (Index i = 0; i < rest->num_nodes(); ++i) {
    const Vec3 X = node(rest->X, i);
    const Real s = X.x() + 0.5;  // 0 … 1 along the bar
    node(target, i) = Vec3(X.x() * 1.1, X.y() * (1 - 0.3 * s) + 0.08 * s * s, X.z() * (1 - 0.3 * s));
  }
  World world(WorldSettings{Vec3::Zero(), 1.0 / 60});
  Body& body = world.add_body("bar", rest, SolverSettings{GetParam()});
  body.control_strain = control_strain_from_targets(*rest, target);
  for (int n = 0; n < 900; ++n) ASSERT_FALSE(world.step().failed());
  // Align the targets to the result rigidly (Kabsch), then compare node by node.
  const auto centroid = [&](const VecX& v) {
    Vec3 c = Vec3::Zero();
    for (Index i = 0; i < rest->num_nodes(); ++i) c += node(v, i);
    return Vec3(c / rest->num_nodes());
  };
  const Vec3 cx = centroid(body.x), ct = centroid(target);
  Mat3 H = Mat3::Zero();
  for (Index i = 0; i < rest->num_nodes(); ++i) H += (node(body.x, i) - cx) * (node(target, i) - ct).transpose();
  Mat3 R, S;
  polar_decomposition(H, R, S);
  Real err = 0, disp = 0;
  for (Index i = 0; i < rest->num_nodes(); ++i) {
    err += (Vec3(node(body.x, i) - cx) - R * Vec3(node(target, i) - ct)).squaredNorm();
    disp += (node(target, i) - node(rest->X, i)).squaredNorm();
  }
  const Real relative = std::sqrt(err / disp);
  std::printf("%s: displacement-field control, RMS error / RMS displacement = %.4f\n",
              std::string(to_string(GetParam())).c_str(), relative);
  // Per-element rotations reach the targets exactly; GRS, one rotation for the whole body,
  // approximates the gentle bend (1.4% here).
  EXPECT_LT(relative, 0.02);
}

TEST_P(Control, ControlForcesHaveNoNetForceAndTheCorrectionRemovesTheirTorque) {
  auto rest = test::sphere_model(0.5, 320);
  std::mt19937 rng(32);
  auto solver = make_solver(rest, SolverSettings{GetParam()});
  const VecX x = rest->X + test::random_perturbation(rest->X.size(), 0.05, rng);
  ASSERT_TRUE(solver->prepare(1.0 / 60, {}));
  solver->update_rotations(x);
  std::vector<Vec6> xi(rest->num_tets());
  for (Vec6& e : xi) e = Vec6(test::random_perturbation(6, 0.3, rng));
  VecX f = VecX::Zero(x.size());
  add_control_forces(*rest, *solver, xi, f);
  Vec3 net = Vec3::Zero();
  for (Index i = 0; i < rest->num_nodes(); ++i) net += node(f, i);
  EXPECT_LT(net.norm(), 1e-10 * f.norm());
  remove_net_torque(rest->mass, x, f);
  Vec3 c = Vec3::Zero(), torque = Vec3::Zero();
  net.setZero();
  for (Index i = 0; i < rest->num_nodes(); ++i) c += rest->mass[i] * node(x, i);
  c /= rest->total_mass;
  for (Index i = 0; i < rest->num_nodes(); ++i) {
    net += node(f, i);
    torque += Vec3(node(x, i) - c).cross(Vec3(node(f, i)));
  }
  EXPECT_LT(net.norm(), 1e-10 * f.norm());
  EXPECT_LT(torque.norm(), 1e-10 * f.norm());
}

INSTANTIATE_TEST_SUITE_P(Solvers, Control, ::testing::ValuesIn(kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

}  // namespace
}  // namespace toonfem
