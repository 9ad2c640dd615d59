// Mass properties of a set of point masses (a body's lumped nodes): centre of mass and inertia
// tensor, used by the momentum corrections and the squash's held spin.
#pragma once

#include "toonfem/math/types.hpp"

namespace toonfem {

/// Σ mᵢ xᵢ / Σ mᵢ for node masses mass (N) at positions x (3N).
Vec3 mass_center(const VecX& mass, const VecX& x);

/// Σ mᵢ (|rᵢ|² I − rᵢ rᵢᵀ), rᵢ = xᵢ − c.
Mat3 inertia_about(const VecX& mass, const VecX& x, const Vec3& c);

}  // namespace toonfem
