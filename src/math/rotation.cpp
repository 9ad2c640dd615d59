#include "toonfem/math/rotation.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <numbers>

namespace toonfem {

int extract_rotation(const Mat3& A, Quat& q, const RotationExtraction& settings) {
  // Müller et al. 2016, Algorithm 1: ω = Σ rᵢ × aᵢ / (|Σ rᵢ · aᵢ| + ε), q ← exp(ω) q.
  int it = 0;
  for (; it < settings.max_iterations; ++it) {
    const Mat3 R = q.toRotationMatrix();
    const Vec3 num = R.col(0).cross(A.col(0)) + R.col(1).cross(A.col(1)) + R.col(2).cross(A.col(2));
    const Real den = std::abs(R.col(0).dot(A.col(0)) + R.col(1).dot(A.col(1)) + R.col(2).dot(A.col(2)));
    const Vec3 omega = num / (den + 1.0e-9);
    const Real w = omega.norm();
    if (w < settings.tolerance) break;
    if (w < 1e-2) {
      // exp(ω) to second order: one normalisation instead of sin and cos
      const Vec3 half = 0.5 * omega;
      q = Quat(1 - 0.5 * half.squaredNorm(), half.x(), half.y(), half.z()) * q;
    } else {
      q = Quat(Eigen::AngleAxis<Real>(w, omega / w)) * q;
    }
    q.normalize();
  }
  // Inversion recovery (Irving et al. 2004): an inverted or flat A, or a warm start stuck at a
  // stationary point that is not the maximum (tr(Rᵀ A) ≤ 0), takes the reflection-corrected SVD
  // rotation, whose Rᵀ A has its negative eigenvalue along the least-stretched direction.
  if (A.determinant() <= 0 || (q.toRotationMatrix().transpose() * A).trace() <= 0) {
    Mat3 R, S;
    polar_decomposition(A, R, S);
    q = Quat(R);
  }
  return it;
}

void polar_decomposition(const Mat3& A, Mat3& R, Mat3& S) {
  Eigen::JacobiSVD<Mat3> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU();
  Mat3 V = svd.matrixV();
  Vec3 sigma = svd.singularValues();
  // Make U and V proper rotations; a reflection is moved into the smallest singular value.
  if (U.determinant() < 0) { U.col(2) *= -1; sigma(2) *= -1; }
  if (V.determinant() < 0) { V.col(2) *= -1; sigma(2) *= -1; }
  R = U * V.transpose();
  S = V * sigma.asDiagonal() * V.transpose();
}

Mat3 rotation_between(const Vec3& a, const Vec3& b) {
  return Quat::FromTwoVectors(a, b).toRotationMatrix();
}

Mat3 rotation_from_euler_deg(const Vec3& d) {
  const Real k = std::numbers::pi / 180.0;
  using AA = Eigen::AngleAxis<Real>;
  return (AA(d.z() * k, Vec3::UnitZ()) * AA(d.y() * k, Vec3::UnitY()) * AA(d.x() * k, Vec3::UnitX()))
      .toRotationMatrix();
}

}  // namespace toonfem
