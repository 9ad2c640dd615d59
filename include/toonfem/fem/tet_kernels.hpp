// Element kernels of the linear tetrahedron, on fixed-size types, with the paper's symbols.
// Node order within an element is (x1, x2, x3, x4); element vectors are 12 long, node-major.
#pragma once

#include "toonfem/math/types.hpp"

namespace toonfem {

/// Ds = [x1-x4, x2-x4, x3-x4] (also Dm at rest).
Mat3 tet_shape_matrix(const Vec3& x1, const Vec3& x2, const Vec3& x3, const Vec3& x4);

/// Gradients of the four linear shape functions w.r.t. rest coordinates, as columns:
/// ∇N_i = row i of Dm⁻¹ (i < 3), ∇N_4 = −Σ.
Eigen::Matrix<Real, 3, 4> tet_shape_gradients(const Mat3& Dm_inv);

/// Be, the 6×12 strain–displacement matrix: ξ = Be u for nodal displacements u (Voigt, engineering shear).
Mat6x12 tet_strain_displacement(const Mat3& Dm_inv);

/// (4) Ke = V Beᵀ E Be.
Mat12 tet_stiffness(const Mat6x12& B, const Mat6& E, Real volume);

/// (1) Linear strain of a deformation gradient in Voigt form: ξ = ½(F + Fᵀ) − I.
Vec6 linear_strain_voigt(const Mat3& F);

/// Symmetric matrix → Voigt strain with engineering shears (2ε for off-diagonals).
Vec6 strain_to_voigt(const Mat3& eps);

/// (3) Co-rotational internal force f_e = −R Ke (Rᵀ x_e − X_e).
Vec12 tet_corotational_force(const Mat3& R, const Mat12& Ke, const Vec12& x, const Vec12& X);

/// Rotated element stiffness R Ke Rᵀ (R acting block-diagonally on the four nodes), into out.
void tet_rotated_stiffness(const Mat3& R, const Mat12& Ke, Mat12& out);

/// Strain energy ½ uᵀ Ke u of the co-rotated displacement u = Rᵀ x − X.
Real tet_corotational_energy(const Mat3& R, const Mat12& Ke, const Vec12& x, const Vec12& X);

}  // namespace toonfem
