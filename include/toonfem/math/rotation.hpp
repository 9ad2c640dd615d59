// Rotation extraction and polar decomposition.
//
// extract_rotation: Müller, Bender, Chentanez, Macklin 2016, "A robust method to extract the
// rotational part of deformations". It maximises tr(Rᵀ A) over rotations by fixed-point updates
// of a quaternion, warm-started from the previous step's rotation. It always returns a proper
// rotation (never a reflection), is continuous in time, and is well defined for degenerate and
// inverted A (det A ≤ 0), which is what keeps inverted elements recoverable.
#pragma once

#include "toonfem/math/types.hpp"

namespace toonfem {

struct RotationExtraction {
  int max_iterations = 20;   ///< cap on fixed-point iterations (warm-started: usually 0–3)
  Real tolerance = 1e-10;    ///< stop when the update angle is below this, radians
};

/// Updates q in place so that R(q) is the rotation closest to A (polar rotation where det A > 0).
/// Returns the number of iterations taken.
int extract_rotation(const Mat3& A, Quat& q, const RotationExtraction& settings = {});

/// Polar decomposition A = R S, R a proper rotation, S symmetric, by SVD with the sign of the
/// smallest singular value flipped for det A < 0 (Irving et al. 2004). Used where no warm start
/// exists (affine control maps, initial rotations).
void polar_decomposition(const Mat3& A, Mat3& R, Mat3& S);

/// The rotation that maps unit vector a onto unit vector b by the shortest arc.
Mat3 rotation_between(const Vec3& a, const Vec3& b);

/// Rotation matrix from XYZ Euler angles in degrees (applied as Rz * Ry * Rx).
Mat3 rotation_from_euler_deg(const Vec3& degrees);

}  // namespace toonfem
