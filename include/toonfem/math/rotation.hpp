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
  int max_iterations = 8;    ///< cap per call; warm-started from the last step it continues there
  /// Stop when the update angle is below this, radians. The rotation is thereby held until it is
  /// off by more than this: a deadband that cuts a feedback loop in which a stiff body's
  /// round-off-level deformation moves its (lagged, explicitly treated) rotations, which deform
  /// it further, seen as a slow exponential blow-up of resting bodies at E = 1e9 Pa with 1e-10.
  /// 1e-7 rad is far below anything visible; tests of exact invariants ask for less.
  Real tolerance = 1e-7;
};

/// Updates q in place so that R(q) is the rotation closest to A (polar rotation where det A > 0).
/// Where det A ≤ 0, or where the warm start sits at a stationary point that is not the maximum of
/// tr(Rᵀ A), q becomes the reflection-corrected SVD rotation of polar_decomposition (inversion
/// recovery, Irving et al. 2004). Returns the number of iterations taken.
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
