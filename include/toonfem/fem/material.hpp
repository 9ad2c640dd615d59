// Isotropic linear elastic material with Rayleigh damping (DESIGN §1).
#pragma once

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct Material {
  Real young_modulus = 1e5;       ///< E, Pa (> 0)
  Real poisson_ratio = 0.3;       ///< ν, dimensionless, 0 ≤ ν < 0.5 (≤ 0.49 recommended)
  Real density = 1000;            ///< ρ, kg/m³ (> 0)
  Real mass_damping = 0.0;        ///< Rayleigh α_M, 1/s (≥ 0): D = α_M M + β_K K
  Real stiffness_damping = 0.01;  ///< Rayleigh β_K, s (≥ 0)

  bool operator==(const Material&) const = default;
};

/// Checks every field; the error names the field ("young_modulus", ...) and the rule broken.
Status validate(const Material& m);

/// (2) The 6×6 isotropic elasticity matrix for Voigt order [xx, yy, zz, xy, yz, zx] with
/// engineering shear strains (γ = 2ε).
Mat6 isotropic_elasticity(Real young_modulus, Real poisson_ratio);

}  // namespace toonfem
