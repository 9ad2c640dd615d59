#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem {

Mat3 tet_shape_matrix(const Vec3& x1, const Vec3& x2, const Vec3& x3, const Vec3& x4) {
  Mat3 D;
  D.col(0) = x1 - x4;
  D.col(1) = x2 - x4;
  D.col(2) = x3 - x4;
  return D;
}

Eigen::Matrix<Real, 3, 4> tet_shape_gradients(const Mat3& Dm_inv) {
  Eigen::Matrix<Real, 3, 4> G;
  G.leftCols<3>() = Dm_inv.transpose();  // ∂/∂X of (Ds Dm⁻¹) picks rows of Dm⁻¹
  G.col(3) = -G.leftCols<3>().rowwise().sum();
  return G;
}

Mat6x12 tet_strain_displacement(const Mat3& Dm_inv) {
  const Eigen::Matrix<Real, 3, 4> G = tet_shape_gradients(Dm_inv);
  Mat6x12 B = Mat6x12::Zero();
  for (int a = 0; a < 4; ++a) {
    const Real bx = G(0, a), by = G(1, a), bz = G(2, a);
    const int c = 3 * a;
    B(0, c + 0) = bx;                    // xx
    B(1, c + 1) = by;                    // yy
    B(2, c + 2) = bz;                    // zz
    B(3, c + 0) = by; B(3, c + 1) = bx;  // xy
    B(4, c + 1) = bz; B(4, c + 2) = by;  // yz
    B(5, c + 0) = bz; B(5, c + 2) = bx;  // zx
  }
  return B;
}

Mat12 tet_stiffness(const Mat6x12& B, const Mat6& E, Real volume) {
  return volume * B.transpose() * E * B;  // (4)
}

Vec6 strain_to_voigt(const Mat3& e) {
  Vec6 v;
  v << e(0, 0), e(1, 1), e(2, 2), e(0, 1) + e(1, 0), e(1, 2) + e(2, 1), e(2, 0) + e(0, 2);
  return v;
}

Vec6 linear_strain_voigt(const Mat3& F) {
  return strain_to_voigt(0.5 * (F + F.transpose()) - Mat3::Identity());  // (1)
}

Vec12 tet_corotational_force(const Mat3& R, const Mat12& Ke, const Vec12& x, const Vec12& X) {
  Vec12 u;
  for (int a = 0; a < 4; ++a) u.segment<3>(3 * a) = R.transpose() * x.segment<3>(3 * a) - X.segment<3>(3 * a);
  const Vec12 k = Ke * u;
  Vec12 f;
  for (int a = 0; a < 4; ++a) f.segment<3>(3 * a) = -R * k.segment<3>(3 * a);  // (3)
  return f;
}

void tet_rotated_stiffness(const Mat3& R, const Mat12& Ke, Mat12& out) {
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b)
      out.block<3, 3>(3 * a, 3 * b).noalias() = R * Ke.block<3, 3>(3 * a, 3 * b) * R.transpose();  // (7)
}

Real tet_corotational_energy(const Mat3& R, const Mat12& Ke, const Vec12& x, const Vec12& X) {
  Vec12 u;
  for (int a = 0; a < 4; ++a) u.segment<3>(3 * a) = R.transpose() * x.segment<3>(3 * a) - X.segment<3>(3 * a);
  return 0.5 * u.dot(Ke * u);
}

}  // namespace toonfem
