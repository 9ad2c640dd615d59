#include "toonfem/math/mass_properties.hpp"

namespace toonfem {

Vec3 mass_center(const VecX& mass, const VecX& x) {
  Vec3 c = Vec3::Zero();
  for (Eigen::Index i = 0; i < mass.size(); ++i) c += mass[i] * x.segment<3>(3 * i);
  return c / mass.sum();
}

Mat3 inertia_about(const VecX& mass, const VecX& x, const Vec3& c) {
  Mat3 I = Mat3::Zero();
  for (Eigen::Index i = 0; i < mass.size(); ++i) {
    const Vec3 r = x.segment<3>(3 * i) - c;
    I += mass[i] * (r.squaredNorm() * Mat3::Identity() - r * r.transpose());
  }
  return I;
}

}  // namespace toonfem
