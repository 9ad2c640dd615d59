// Element kernels against independent derivations.
#include <gtest/gtest.h>

#include <random>

#include "test_util.hpp"
#include "toonfem/fem/material.hpp"
#include "toonfem/fem/tet_kernels.hpp"
#include "toonfem/math/rotation.hpp"

namespace toonfem {
namespace {

struct OneTet {
  Vec12 X;
  Mat3 Dm_inv;
  Real V;
  Mat6 E = isotropic_elasticity(1e5, 0.3);
  Mat12 Ke;
};

OneTet make_tet(std::mt19937& rng) {
  OneTet t;
  std::uniform_real_distribution<Real> u(-0.3, 0.3);
  t.X << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  for (int i = 0; i < 12; ++i) t.X[i] += u(rng);
  const Mat3 Dm = tet_shape_matrix(t.X.segment<3>(0), t.X.segment<3>(3), t.X.segment<3>(6), t.X.segment<3>(9));
  t.Dm_inv = Dm.inverse();
  t.V = std::abs(Dm.determinant()) / 6;
  t.Ke = tet_stiffness(tet_strain_displacement(t.Dm_inv), t.E, t.V);
  return t;
}

/// Linear-elastic strain energy V · ½ ξᵀ E ξ from the deformation gradient, not from B.
Real strain_energy(const OneTet& t, const Vec12& x) {
  const Mat3 Ds = tet_shape_matrix(x.segment<3>(0), x.segment<3>(3), x.segment<3>(6), x.segment<3>(9));
  const Vec6 xi = linear_strain_voigt(Ds * t.Dm_inv);
  return t.V * 0.5 * xi.dot(t.E * xi);
}

TEST(TetKernels, StiffnessIsTheHessianOfStrainEnergy) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    const OneTet t = make_tet(rng);
    const Real h = 1e-4;
    Mat12 H;
    for (int i = 0; i < 12; ++i)
      for (int j = 0; j < 12; ++j) {
        Vec12 pp = t.X, pm = t.X, mp = t.X, mm = t.X;
        pp[i] += h; pp[j] += h;
        pm[i] += h; pm[j] -= h;
        mp[i] -= h; mp[j] += h;
        mm[i] -= h; mm[j] -= h;
        H(i, j) = (strain_energy(t, pp) - strain_energy(t, pm) - strain_energy(t, mp) + strain_energy(t, mm)) / (4 * h * h);
      }
    EXPECT_LT((H - t.Ke).norm(), 1e-5 * t.Ke.norm()) << "trial " << trial;
    EXPECT_LT((t.Ke - t.Ke.transpose()).norm(), 1e-9 * t.Ke.norm());
  }
}

TEST(TetKernels, StiffnessAnnihilatesTranslationsAndInfinitesimalRotations) {
  std::mt19937 rng(8);
  const OneTet t = make_tet(rng);
  for (int axis = 0; axis < 3; ++axis) {
    Vec12 translation = Vec12::Zero(), rotation;
    Vec3 w = Vec3::Zero();
    w[axis] = 1;
    for (int a = 0; a < 4; ++a) {
      translation[3 * a + axis] = 1;
      rotation.segment<3>(3 * a) = w.cross(Vec3(t.X.segment<3>(3 * a)));
    }
    EXPECT_LT((t.Ke * translation).norm(), 1e-8 * t.Ke.norm());
    EXPECT_LT((t.Ke * rotation).norm(), 1e-8 * t.Ke.norm());
  }
}

TEST(TetKernels, CorotationalForceIsZeroUnderRigidMotionAndEquivariant) {
  std::mt19937 rng(9);
  const OneTet t = make_tet(rng);
  const Mat3 Q = test::random_rotation(rng);
  const Vec3 shift(0.3, -2, 5);
  Vec12 x_rigid, x_def = t.X + test::random_perturbation(12, 0.05, rng), x_moved;
  for (int a = 0; a < 4; ++a) {
    x_rigid.segment<3>(3 * a) = Q * t.X.segment<3>(3 * a) + shift;
    x_moved.segment<3>(3 * a) = Q * x_def.segment<3>(3 * a) + shift;
  }
  const auto force = [&](const Vec12& x) {
    const Mat3 Ds = tet_shape_matrix(x.segment<3>(0), x.segment<3>(3), x.segment<3>(6), x.segment<3>(9));
    Quat q = Quat::Identity();
    extract_rotation(Ds * t.Dm_inv, q, {100, 1e-14});
    return tet_corotational_force(q.toRotationMatrix(), t.Ke, x, t.X);
  };
  EXPECT_LT(force(x_rigid).norm(), 1e-8 * t.Ke.norm());
  const Vec12 f = force(x_def), f_moved = force(x_moved);
  for (int a = 0; a < 4; ++a) EXPECT_LT((f_moved.segment<3>(3 * a) - Q * f.segment<3>(3 * a)).norm(), 1e-7 * f.norm());
}

TEST(Material, ValidationNamesTheField) {
  Material m;
  m.poisson_ratio = 0.5;
  EXPECT_EQ(validate(m).error().field, "poisson_ratio");
  m = {};
  m.young_modulus = -1;
  EXPECT_EQ(validate(m).error().field, "young_modulus");
  m = {};
  m.density = 0;
  EXPECT_EQ(validate(m).error().field, "density");
  m = {};
  m.stiffness_damping = -0.1;
  EXPECT_EQ(validate(m).error().field, "stiffness_damping");
  m = {};
  m.mass_damping = std::numeric_limits<Real>::quiet_NaN();
  EXPECT_EQ(validate(m).error().field, "mass_damping");
  EXPECT_TRUE(validate(Material{}).ok());
}

TEST(Material, UniaxialStressGivesYoungsModulus) {
  const Real E = 2e5, nu = 0.25;
  const Mat6 C = isotropic_elasticity(E, nu);
  // Strain of uniaxial stress σxx = 1: εxx = 1/E, εyy = εzz = −ν/E.
  Vec6 strain;
  strain << 1 / E, -nu / E, -nu / E, 0, 0, 0;
  const Vec6 stress = C * strain;
  EXPECT_NEAR(stress[0], 1.0, 1e-12);
  EXPECT_NEAR(stress[1], 0.0, 1e-12);
  EXPECT_NEAR(stress[2], 0.0, 1e-12);
}

}  // namespace
}  // namespace toonfem
