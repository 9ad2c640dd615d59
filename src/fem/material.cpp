#include "toonfem/fem/material.hpp"

#include <cmath>
#include <sstream>

namespace toonfem {
namespace {
Error bad(const char* field, const std::string& why, Real value) {
  std::ostringstream s;
  s << why << " (got " << value << ")";
  return Error{s.str(), "", 0, field};
}
}  // namespace

Status validate(const Material& m) {
  if (!(m.young_modulus > 0) || !std::isfinite(m.young_modulus))
    return bad("young_modulus", "Young's modulus must be a positive number of Pa", m.young_modulus);
  if (!(m.poisson_ratio >= 0 && m.poisson_ratio < 0.5))
    return bad("poisson_ratio", "Poisson ratio must be in [0, 0.5)", m.poisson_ratio);
  if (!(m.density > 0) || !std::isfinite(m.density))
    return bad("density", "density must be a positive number of kg/m³", m.density);
  if (!(m.mass_damping >= 0) || !std::isfinite(m.mass_damping))
    return bad("mass_damping", "mass damping must be ≥ 0 (1/s)", m.mass_damping);
  if (!(m.stiffness_damping >= 0) || !std::isfinite(m.stiffness_damping))
    return bad("stiffness_damping", "stiffness damping must be ≥ 0 (s)", m.stiffness_damping);
  return Ok{};
}

Mat6 isotropic_elasticity(Real E, Real nu) {
  const Real lambda = E * nu / ((1 + nu) * (1 - 2 * nu));
  const Real mu = E / (2 * (1 + nu));
  Mat6 C = Mat6::Zero();
  C.topLeftCorner<3, 3>().setConstant(lambda);
  C.topLeftCorner<3, 3>().diagonal().array() += 2 * mu;
  C.bottomRightCorner<3, 3>().diagonal().setConstant(mu);
  return C;
}

}  // namespace toonfem
