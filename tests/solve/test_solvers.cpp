// Solver invariants: rigid motions, equivariance, net force and torque, stiffness consistency,
// GRS/ERS agreement, hybrid convergence.
#include <gtest/gtest.h>

#include <random>

#include "test_util.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

VecX forces(DeformableSolver& s, const VecX& x) {
  s.prepare(1.0 / 60, {});
  s.update_rotations(x);
  VecX f;
  s.internal_forces(x, f);
  return f;
}

VecX rigidly_moved(const VecX& X, const Mat3& Q, const Vec3& t) {
  VecX x(X.size());
  for (Eigen::Index i = 0; i < X.size() / 3; ++i) x.segment<3>(3 * i) = Q * X.segment<3>(3 * i) + t;
  return x;
}

Real force_scale(const RestModel& rest) { return rest.material.young_modulus * std::cbrt(rest.volume[0]) * std::cbrt(rest.volume[0]); }

class EverySolver : public ::testing::TestWithParam<SolverKind> {};

TEST_P(EverySolver, ZeroInternalForceAtRigidlyMovedRestPose) {
  auto rest = test::sphere_model();
  std::mt19937 rng(11);
  for (int trial = 0; trial < 3; ++trial) {
    auto solver = make_solver(rest, {GetParam()});
    const VecX x = rigidly_moved(rest->X, test::random_rotation(rng), Vec3(1, -2, 3));
    solver->reset_rotations(Mat3::Identity());  // cold start: the solver must find the rotation itself
    RotationExtraction tight{100, 1e-14};
    SolverSettings settings{GetParam()};
    settings.rotation = tight;
    solver = make_solver(rest, settings);
    const VecX f = forces(*solver, x);
    EXPECT_LT(f.cwiseAbs().maxCoeff(), 1e-7 * force_scale(*rest)) << to_string(GetParam());
  }
}

TEST_P(EverySolver, InternalForcesAreRotationEquivariant) {
  auto rest = test::sphere_model();
  std::mt19937 rng(12);
  SolverSettings settings{GetParam()};
  settings.rotation = {100, 1e-14};
  const VecX x = rest->X + test::random_perturbation(rest->X.size(), 0.02, rng);
  const Mat3 Q = test::random_rotation(rng);
  auto a = make_solver(rest, settings), b = make_solver(rest, settings);
  b->reset_rotations(Q);  // warm start near the moved state, as in a simulation
  const VecX f = forces(*a, x), f_moved = forces(*b, rigidly_moved(x, Q, Vec3(0.5, 2, -1)));
  EXPECT_LT((f_moved - rigidly_moved(f, Q, Vec3::Zero())).norm(), 1e-7 * f.norm());
}

TEST_P(EverySolver, InternalForcesHaveNoNetForceAndElementRotationsNoNetTorque) {
  auto rest = test::sphere_model();
  std::mt19937 rng(13);
  SolverSettings settings{GetParam()};
  settings.rotation = {100, 1e-14};
  for (int trial = 0; trial < 3; ++trial) {
    auto solver = make_solver(rest, settings);
    const VecX x = rigidly_moved(rest->X + test::random_perturbation(rest->X.size(), 0.05, rng), test::random_rotation(rng),
                                 Vec3(0, 1, 0));
    solver->reset_rotations(Mat3::Identity());
    const VecX f = forces(*solver, x);
    Vec3 net = Vec3::Zero(), torque = Vec3::Zero();
    for (Index i = 0; i < rest->num_nodes(); ++i) {
      net += node(f, i);
      torque += Vec3(node(x, i)).cross(Vec3(node(f, i)));
    }
    const Real scale = f.norm();
    EXPECT_LT(net.norm(), 1e-10 * scale);
    // Per-element polar rotations make every element's force torque-free; one body rotation (GRS)
    // does not, and its torque is removed at the velocity level (see AngularMomentum tests).
    if (GetParam() != SolverKind::global) EXPECT_LT(torque.norm(), 1e-8 * scale) << to_string(GetParam());
  }
}

TEST_P(EverySolver, StiffnessIsTheForceDerivativeAtRest) {
  // At a (rotated) rest pose the co-rotational stiffness is exactly −∂f/∂x. The split solver's
  // system matrix is its constant majoriser, not the stiffness (SplitSolver tests below).
  if (GetParam() == SolverKind::split) GTEST_SKIP() << "the split solver's matrix is A = M + h² w L by design";
  auto rest = test::sphere_model(0.5, 156);
  std::mt19937 rng(14);
  const Mat3 Q = test::random_rotation(rng);
  const VecX x = rigidly_moved(rest->X, Q, Vec3::Zero());
  SolverSettings settings{GetParam()};
  settings.rotation = {100, 1e-14};
  auto solver = make_solver(rest, settings);
  solver->reset_rotations(Q);
  const Real h = 0.01;
  solver->prepare(h, {});
  solver->update_rotations(x);
  VecX f0;
  solver->internal_forces(x, f0);
  const VecX p = test::random_perturbation(x.size(), 1.0, rng);
  VecX Gp;
  solver->apply_system(p, Gp);
  const Material& m = rest->material;
  VecX Kp = Gp;
  for (Index i = 0; i < rest->num_nodes(); ++i) node(Kp, i) -= (1 + h * m.mass_damping) * rest->mass[i] * node(p, i);
  Kp /= (h * m.stiffness_damping + h * h);
  const Real eps = 1e-6;
  auto s2 = make_solver(rest, settings);
  s2->reset_rotations(Q);
  const VecX fp = forces(*s2, x + eps * p);
  auto s3 = make_solver(rest, settings);
  s3->reset_rotations(Q);
  const VecX fm = forces(*s3, x - eps * p);
  const VecX dfdx = (fp - fm) / (2 * eps);
  EXPECT_LT((Kp + dfdx).norm(), 1e-5 * Kp.norm());
}

INSTANTIATE_TEST_SUITE_P(Solvers, EverySolver, ::testing::ValuesIn(kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });

/// One implicit step of a body from (x, v) with no external force; returns v(n+1).
VecX one_step(DeformableSolver& s, const RestModel& rest, const VecX& x, const VecX& v, Real h) {
  s.prepare(h, {});
  s.update_rotations(x);
  VecX f;
  s.internal_forces(x, f);
  VecX rhs = h * f;
  for (Index i = 0; i < rest.num_nodes(); ++i) node(rhs, i) += rest.mass[i] * node(v, i);
  VecX out = v;
  s.solve(rhs, out);
  return out;
}

TEST(Solvers, GlobalAndElementAgreeForRigidRotationWithSmallDeformation) {
  auto rest = test::sphere_model();
  std::mt19937 rng(15);
  const Mat3 Q = test::random_rotation(rng);
  const VecX x = rigidly_moved(rest->X + test::random_perturbation(rest->X.size(), 1e-4, rng), Q, Vec3(0, 2, 0));
  Body probe("probe", rest, {});
  probe.x = x;
  probe.set_rigid_velocity(Vec3(1, 0, 0), Vec3(0, 2, 1));
  SolverSettings ers{SolverKind::element}, grs{SolverKind::global};
  ers.pcg.tolerance = 1e-12;
  ers.pcg.max_iterations = 2000;
  auto a = make_solver(rest, ers), b = make_solver(rest, grs);
  a->reset_rotations(Q);
  b->reset_rotations(Q);
  const VecX va = one_step(*a, *rest, x, probe.v, 1.0 / 60), vb = one_step(*b, *rest, x, probe.v, 1.0 / 60);
  EXPECT_LT((va - vb).norm(), 2e-3 * va.norm());
  const VecX fa = forces(*a, x), fb = forces(*b, x);
  EXPECT_LT((fa - fb).norm(), 0.25 * fa.norm());  // both small; the element rotations resolve the noise
}

TEST(Solvers, HybridReachesElementAnswerInFewerIterations) {
  auto rest = test::sphere_model(0.5, 1100);
  std::mt19937 rng(16);
  const Mat3 Q = test::random_rotation(rng);
  const VecX x = rigidly_moved(rest->X + test::random_perturbation(rest->X.size(), 0.01, rng), Q, Vec3::Zero());
  const VecX v = test::random_perturbation(x.size(), 0.5, rng);
  SolverSettings ers{SolverKind::element}, hyb{SolverKind::hybrid};
  ers.pcg = hyb.pcg = {1e-10, 5000};
  auto a = make_solver(rest, ers), b = make_solver(rest, hyb);
  a->reset_rotations(Q);
  b->reset_rotations(Q);
  const Real h = 1.0 / 60;
  a->prepare(h, {});
  b->prepare(h, {});
  a->update_rotations(x);
  b->update_rotations(x);
  VecX fa, fb;
  a->internal_forces(x, fa);
  b->internal_forces(x, fb);
  EXPECT_LT((fa - fb).norm(), 1e-12 * fa.norm());
  VecX rhs = h * fa;
  for (Index i = 0; i < rest->num_nodes(); ++i) node(rhs, i) += rest->mass[i] * node(v, i);
  VecX va = VecX::Zero(x.size()), vb = VecX::Zero(x.size());
  const SolveReport ra = a->solve(rhs, va), rb = b->solve(rhs, vb);
  ASSERT_TRUE(ra.converged);
  ASSERT_TRUE(rb.converged);
  EXPECT_LT((va - vb).norm(), 1e-8 * va.norm());
  EXPECT_LT(rb.iterations, ra.iterations);
  RecordProperty("ers_iterations", ra.iterations);
  RecordProperty("hybrid_iterations", rb.iterations);
  std::printf("PCG iterations to 1e-10: element (Jacobi) %d, hybrid (GRS-preconditioned) %d\n", ra.iterations, rb.iterations);
}

}  // namespace
}  // namespace toonfem
