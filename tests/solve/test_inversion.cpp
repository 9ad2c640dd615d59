// Inversion recovery in every solver (issue 11; Irving, Teran, Fedkiw 2004): an element's rotation
// is the reflection-corrected polar rotation when it is inverted, so its elastic force pushes it
// back to positive volume. A ball crushed flat through itself (every tet inverted) recovers within
// a second; bodies dropped with a time step of a whole second end with no inverted tet.
#include <gtest/gtest.h>

#include <cstdio>

#include "test_util.hpp"
#include "toonfem/io/mesh_io.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {
namespace {

Real max_volume_ratio(const Body& body) {
  Real worst = -1e30;
  for (Index e = 0; e < body.rest().num_tets(); ++e) {
    const Tet& t = body.rest().mesh.tets[e];
    worst = std::max(worst, signed_volume(node(body.x, t[0]), node(body.x, t[1]), node(body.x, t[2]), node(body.x, t[3])) /
                                body.rest().volume[e]);
  }
  return worst;
}

class Inversion : public ::testing::TestWithParam<SolverKind> {};

// One tet mirrored in x and flattened in z, F = diag(−1, 1, 0.3), its rotation warm-started at the
// identity: a stationary point of tr(Rᵀ F) (a saddle, tr = 0.3) where the fixed-point iteration
// has no gradient to leave by. With R = I the strain is diag(−2, 0, −0.7) and the force makes the
// volume more negative; the reflection-corrected rotation (π about y, tr = 1.7) pushes it back.
TEST_P(Inversion, AnInvertedTetAtASaddleOfItsRotationGetsTheReflectionCorrectedRotationAndAForceThatRestoresItsVolume) {
  Matrix3X X(3, 4);
  X << 0, 1, 0, 0.2,  //
      0, 0, 1, 0.3,   //
      0, 0, 0, 1;
  auto rest = test::rest_model(make_tet_mesh(X, {Tet{0, 1, 2, 3}}));
  Body body("tet", rest, SolverSettings{GetParam()});
  const Mat3 F = Vec3(-1, 1, 0.3).asDiagonal();
  for (Index i = 0; i < 4; ++i) node(body.x, i) = F * X.col(i);
  ASSERT_TRUE(body.solver().prepare(1.0 / 60, body.fixed));
  body.solver().reset_rotations(Mat3::Identity());
  body.solver().update_rotations(body.x, body.v);
  VecX f;
  body.solver().internal_forces(body.x, f);  // (split: its local step, where its rotations are fitted)
  // The rotation is the one of the polar decomposition with the reflection in the smallest
  // singular value (for the global solver: of its shape-matching matrix, here F times an SPD one).
  const Vec3 c = body.center_of_mass();
  Mat3 A = Mat3::Zero();
  for (Index i = 0; i < 4; ++i) A += rest->mass[i] * (node(body.x, i) - c) * (node(rest->X, i) - rest->rest_com).transpose();
  const Mat3 target_of = GetParam() == SolverKind::global ? A : F;
  Mat3 R_itf, S;
  polar_decomposition(target_of, R_itf, S);
  const Mat3 R = body.solver().element_rotation(0);
  EXPECT_NEAR((R - R_itf).norm(), 0, 1e-6) << "R\n" << R << "\nexpected\n" << R_itf;
  EXPECT_NEAR(R.determinant(), 1, 1e-12);
  if (GetParam() == SolverKind::split) return;  // its internal_forces() are the local step's targets, not f
  // dV/dt under the force: Σₐ ∂V/∂xₐ · fₐ > 0.
  const auto p = [&](int a) { return Vec3(node(body.x, a)); };
  const Vec3 g1 = (p(2) - p(0)).cross(p(3) - p(0)) / 6, g2 = (p(3) - p(0)).cross(p(1) - p(0)) / 6,
             g3 = (p(1) - p(0)).cross(p(2) - p(0)) / 6;
  const Real dV = g1.dot(Vec3(node(f, 1))) + g2.dot(Vec3(node(f, 2))) + g3.dot(Vec3(node(f, 3))) -
                  (g1 + g2 + g3).dot(Vec3(node(f, 0)));
  std::printf("%s: volume ratio %.2f, dV/dt per unit mobility under the elastic force %.3g\n",
              std::string(to_string(GetParam())).c_str(), body.min_volume_ratio(), dV);
  EXPECT_GT(dV, 0) << "the elastic force makes the inverted tet more inverted";
}

TEST_P(Inversion, ABallCrushedFlatThroughItselfRecoversToPositiveVolumeWithinOneSecond) {
  // Crushed to a tenth of its height and through itself (y → −0.1 y about the centre), and
  // mirrored in x and flattened to 0.3 in z (every element at a saddle of its warm-started
  // rotation, where the unrotated force first makes it more inverted).
  for (const Vec3& crush : {Vec3(1, -0.1, 1), Vec3(-1, 1, 0.3)}) {
    World world(WorldSettings{.gravity = Vec3::Zero(), .time_step = 1.0 / 60});
    Body& ball = world.add_body("ball", test::sphere_model(0.5, 720), SolverSettings{GetParam()});
    ball.place(Mat3::Identity(), Vec3(0, 2, 0));
    const Vec3 c = ball.center_of_mass();
    for (Index i = 0; i < ball.num_nodes(); ++i)
      node(ball.x, i) = c + crush.asDiagonal() * Vec3(node(ball.x, i) - c);
    ASSERT_LT(max_volume_ratio(ball), 0) << "every tet starts inverted";
    Real recovered_at = -1;
    for (int n = 1; n <= 60; ++n) {
      EXPECT_FALSE(world.step().failed());
      if (recovered_at < 0 && ball.min_volume_ratio() > 0) recovered_at = n * world.settings().time_step;
    }
    const Vec3 size = ball.bounds().sizes();
    std::printf("%s, crushed by diag(%g, %g, %g): every tet positive after %.3f s; at 1 s smallest volume ratio %.3f, size %.3f %.3f %.3f\n",
                std::string(to_string(GetParam())).c_str(), crush.x(), crush.y(), crush.z(), recovered_at, ball.min_volume_ratio(),
                size.x(), size.y(), size.z());
    EXPECT_GT(recovered_at, 0) << "still inverted after 1 s";
    EXPECT_GT(ball.min_volume_ratio(), 0);
    EXPECT_TRUE(ball.finite());
  }
}

/// A head-like body: an ellipsoid with a nose, about 1100 tets.
std::shared_ptr<const RestModel> head_model(const Material& m) {
  TetMesh mesh = make_sphere_mesh(0.5, 1100).value();
  for (Index i = 0; i < mesh.num_nodes(); ++i) {
    Vec3 p = mesh.nodes.col(i);
    const Real d = (p - Vec3(0, 0, 0.5)).norm();
    if (d < 0.2) p.z() += 0.15 * (1 - d / 0.2);  // the nose
    mesh.nodes.col(i) = Vec3(0.85 * p.x(), 1.1 * p.y(), 0.95 * p.z());
  }
  return test::rest_model(std::move(mesh), m);
}

struct BodyCase {
  const char* name;
  SolverKind kind;
};

class InversionAtOneSecond : public ::testing::TestWithParam<BodyCase> {};

TEST_P(InversionAtOneSecond, ABodyDroppedWithATimeStepOfOneSecondEndsWithNoInvertedTet) {
  const auto [name, kind] = GetParam();
  Material m;
  m.young_modulus = 1e5;
  std::shared_ptr<const RestModel> rest;
  if (std::string(name) == "head") rest = head_model(m);
  else if (std::string(name) == "ball") rest = test::sphere_model(0.5, 1000, m);
  else {
    TetMesh bunny = io::read_tet_mesh(std::string(TOONFEM_SOURCE_DIR) + "/scenes/meshes/bunny_1100.msh").value();
    bunny.nodes *= 0.1;  // as scenes/bunny.json places it
    rest = test::rest_model(std::move(bunny), m);
  }
  World world(WorldSettings{.time_step = 1.0});
  GroundPlane ground;
  ground.name = "ground";
  world.add_plane(ground);
  Body& body = world.add_body(name, rest, SolverSettings{kind});
  body.place(Mat3::Identity(), Vec3::Zero());
  const Real lowest = body.bounds().min().y();
  body.place(Mat3::Identity(), Vec3(0, 0.8 - lowest, 0));  // its lowest point 0.8 m above the ground
  body.set_rigid_velocity(Vec3::Zero(), Vec3(0, 2, 3));
  Real worst = 1;
  int last_inverted = 0;  // the last step (1 to 10) that ended with an inverted tet, 0 for none
  for (int n = 0; n < 10; ++n) {
    EXPECT_FALSE(world.step().failed());
    worst = std::min(worst, body.min_volume_ratio());
    if (body.min_volume_ratio() < -1e-5) last_inverted = n + 1;
  }
  // Flat: within 1e-5 of its rest volume of zero, either sign (a tet pressed flat on the ground
  // whose nodes the step's exact turn of the body lifted by a tenth of a millimetre). Inverted:
  // more negative than that.
  constexpr Real kFlat = 1e-5;
  Index inverted = 0, flat = 0;
  for (Index e = 0; e < body.rest().num_tets(); ++e) {
    const Tet& t = body.rest().mesh.tets[e];
    const Real V = signed_volume(node(body.x, t[0]), node(body.x, t[1]), node(body.x, t[2]), node(body.x, t[3]));
    const Real ratio = V / body.rest().volume[e];
    inverted += ratio < -kFlat;
    flat += std::abs(ratio) <= kFlat;
  }
  std::printf("%s, %s, h = 1 s: smallest volume ratio %.3g at the end (worst %.3g during the run, inverted tets until step %d of 10), "
              "%d inverted, %d flat tets, lowest point %.3f m\n",
              name, std::string(to_string(kind)).c_str(), body.min_volume_ratio(), worst, last_inverted, int(inverted), int(flat),
              body.bounds().min().y());
  EXPECT_TRUE(body.finite());
  // Recovered within the first half of the run, not just by its end: split makes one local–global
  // pass per solve in contact, and on another trajectory (a change to friction's stop test) the
  // bunny kept tets inverted for 15 steps until bodies with inverted tets made passes of their own.
  EXPECT_LE(last_inverted, 5) << "tets still inverted after 5 s";
  EXPECT_EQ(inverted, 0) << "an inverted tet at the end";
  EXPECT_GE(body.min_volume_ratio(), -kFlat);
}

std::vector<BodyCase> body_cases() {
  std::vector<BodyCase> c;
  for (const char* b : {"head", "bunny", "ball"})
    for (SolverKind k : test::kAllSolvers) c.push_back({b, k});
  return c;
}

INSTANTIATE_TEST_SUITE_P(Solvers, Inversion, ::testing::ValuesIn(test::kAllSolvers),
                         [](const auto& info) { return std::string(to_string(info.param)); });
INSTANTIATE_TEST_SUITE_P(Bodies, InversionAtOneSecond, ::testing::ValuesIn(body_cases()),
                         [](const auto& info) { return std::string(info.param.name) + "_" + std::string(to_string(info.param.kind)); });

}  // namespace
}  // namespace toonfem
