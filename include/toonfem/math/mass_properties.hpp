// Mass properties of a set of point masses (a body's lumped nodes): centre of mass and inertia
// tensor, used by the momentum corrections and the squash's held spin.
#pragma once

#include "toonfem/math/types.hpp"

namespace toonfem {

/// Σ mᵢ xᵢ / Σ mᵢ for node masses mass (N) at positions x (3N).
Vec3 mass_center(const VecX& mass, const VecX& x);

/// Σ mᵢ (|rᵢ|² I − rᵢ rᵢᵀ), rᵢ = xᵢ − c.
Mat3 inertia_about(const VecX& mass, const VecX& x, const Vec3& c);

/// The spin ω with I ω = L: by the closed-form inverse where I is well conditioned, else the
/// least-squares solution (point masses on a line).
Vec3 spin_of(const Mat3& inertia, const Vec3& L);

/// The rigid motion of point masses that carries their linear and angular momentum: the centre of
/// mass, its velocity, and the spin ω with I ω = L about the centre (I the inertia there).
struct RigidMotion {
  Vec3 center = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 spin = Vec3::Zero();
  Mat3 inertia = Mat3::Zero();  ///< about center
  /// The rigid velocity at point p.
  Vec3 at(const Vec3& p) const { return velocity + spin.cross(p - center); }
  /// The rotation the spin turns through in time t, exp(t [ω]×).
  Mat3 turn(Real t) const;
};

/// The rigid motion of node masses mass at positions x with velocities v.
RigidMotion rigid_motion(const VecX& mass, const VecX& x, const VecX& v);
/// The same from node momenta p (pᵢ = mᵢ vᵢ, or any impulse per node).
RigidMotion rigid_motion_of_momenta(const VecX& mass, const VecX& x, const VecX& p);

}  // namespace toonfem
