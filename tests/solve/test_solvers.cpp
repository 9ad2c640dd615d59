// Solver invariants: rigid motions, equivariance, net force and torque, stiffness consistency,
// GRS/ERS agreement, hybrid convergence.
#include <gtest/gtest.h>

#include <random>

#include <Eigen/Eigenvalues>

#include "test_util.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {
namespace {

using test::kAllSolvers;

VecX forces(DeformableSolver& s, const VecX& x) {
  EXPECT_TRUE(s.prepare(1.0 / 60, {}));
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
    if (GetParam() != SolverKind::global) {
      EXPECT_LT(torque.norm(), 1e-8 * scale) << to_string(GetParam());
    }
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
  ASSERT_TRUE(solver->prepare(h, {}));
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
  EXPECT_TRUE(s.prepare(h, {}));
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
  ASSERT_TRUE(a->prepare(h, {}));
  ASSERT_TRUE(b->prepare(h, {}));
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

/// The velocity of a contact point's three rows (ContactPoint).
Vec3 point_velocity(const ContactPoint& p, const VecX& v) {
  Vec3 u = Vec3::Zero();
  for (int t = 0; t < 3; ++t) u += p.weights[t] * Vec3(node(v, p.nodes[t]));
  return p.basis * u;
}

/// The full matrix of a compliance packed as PackedCompliance says, over `points` points.
Eigen::MatrixXd unpacked(const std::vector<float>& W, std::size_t points) {
  Eigen::MatrixXd full(3 * points, 3 * points);
  for (std::size_t p = 0; p < points; ++p)
    for (std::size_t q = 0; q <= p; ++q) {
      const Mat3 B = Eigen::Map<const Eigen::Matrix3f>(W.data() + PackedCompliance::block(p, q)).cast<Real>();
      full.block<3, 3>(3 * p, 3 * q) = B;
      full.block<3, 3>(3 * q, 3 * p) = B.transpose();
    }
  return full;
}

/// Adds an impulse J (in the point's basis) at contact point p to the right-hand side.
void add_point_impulse(const ContactPoint& p, const Vec3& J, VecX& rhs) {
  for (int t = 0; t < 3; ++t) node(rhs, p.nodes[t]) += p.weights[t] * (p.basis.transpose() * J);
}

TEST(ContactCompliance, GlobalIsTheResponseOfItsConstrainedSolveToImpulsesAtContactPoints) {
  // A deformed, turned ball resting on two obstacle contacts (one sticking: normal and tangents)
  // with two contact points of other bodies' contacts: its node and a point of a triangle. Each
  // column of W must be what a solve with a unit impulse along that row changes, every row.
  auto rest = test::sphere_model(0.15, 107);
  auto solver = make_solver(rest, {SolverKind::global});
  std::mt19937 rng(5);
  const Mat3 Q = test::random_rotation(rng);
  const VecX x = rigidly_moved(rest->X, Q, Vec3(0, 1, 0)) + test::random_perturbation(rest->X.size(), 0.01, rng);
  ASSERT_TRUE(solver->prepare(1.0 / 60, {}));
  solver->update_rotations(x);
  VecX f;
  solver->internal_forces(x, f);
  const VecX rhs = test::random_perturbation(rest->X.size(), 0.1, rng);
  const Index n = rest->num_nodes();
  VelocityConstraints c;
  c.normals.push_back({3, Vec3::UnitY(), 0.1});
  c.normals.push_back({n / 2, Vec3::UnitY(), 0.0});
  c.normals.push_back({n / 2, Vec3::UnitX(), 0.0});
  c.normals.push_back({n / 2, Vec3::UnitZ(), 0.0});
  std::vector<ContactPoint> points(2);
  points[0].nodes = {7, 7, 7};
  points[0].weights = Vec3(1, 0, 0);
  points[0].basis = test::random_rotation(rng);
  points[1].nodes = {n - 1, n - 2, n - 3};
  points[1].weights = -Vec3(0.2, 0.3, 0.5);
  points[1].basis = test::random_rotation(rng);
  VecX v0 = VecX::Zero(rhs.size());
  solver->solve(rhs, v0, c);
  std::vector<float> W(PackedCompliance::size(2));
  ASSERT_EQ(W.size(), 27u);
  ASSERT_TRUE(solver->contact_compliance(c, points, W.data()));
  using Mat6 = Eigen::Matrix<Real, 6, 6>;
  const Mat6 Wm = unpacked(W, 2);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat6>(Wm).eigenvalues().minCoeff(), 0);
  Eigen::Matrix<Real, 6, 6> measured;
  for (int l = 0; l < 6; ++l) {
    VecX pushed = rhs;
    add_point_impulse(points[l / 3], Vec3::Unit(l % 3), pushed);
    VecX v = v0;
    solver->solve(pushed, v, c);
    for (int p = 0; p < 2; ++p) measured.block<3, 1>(3 * p, l) = point_velocity(points[p], v) - point_velocity(points[p], v0);
  }
  // To the rounding of single precision, each entry within 2⁻²⁴ of itself.
  EXPECT_LT((measured - Wm).cwiseAbs().maxCoeff(), 1e-7 * Wm.cwiseAbs().maxCoeff()) << "W\n" << Wm << "\nmeasured\n" << measured;
  // The constrained rows hold: the compliance is less than the free one along every row.
  std::vector<float> free_W(W.size());
  VelocityConstraints none;
  solver->solve(rhs, v0, none);
  ASSERT_TRUE(solver->contact_compliance(none, points, free_W.data()));
  const Mat6 free_Wm = unpacked(free_W, 2);
  for (int k = 0; k < 6; ++k) EXPECT_LE(Wm(k, k), free_Wm(k, k));
  // Rows whose Delassus factor no solve left, pins, or a solver without a kept factor: no compliance.
  VelocityConstraints moved = c;
  moved.normals[0].node = 5;
  EXPECT_FALSE(solver->contact_compliance(moved, points, W.data()));
  for (SolverKind kind : {SolverKind::element, SolverKind::hybrid, SolverKind::split}) {
    auto other = make_solver(rest, {kind});
    ASSERT_TRUE(other->prepare(1.0 / 60, {}));
    other->update_rotations(x);
    other->internal_forces(x, f);
    VecX v = VecX::Zero(rhs.size());
    other->solve(rhs, v, c);
    EXPECT_FALSE(other->contact_compliance(c, points, W.data())) << to_string(kind);
  }
  std::vector<char> fixed(n, 0);
  fixed[0] = 1;
  ASSERT_TRUE(solver->prepare(1.0 / 60, fixed));
  VelocityConstraints pinned = c;
  pinned.fixed_nodes = fixed;
  solver->solve(rhs, v0, pinned);
  EXPECT_FALSE(solver->contact_compliance(pinned, points, W.data()));
}

}  // namespace
}  // namespace toonfem
