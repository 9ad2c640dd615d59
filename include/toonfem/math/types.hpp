// Our own aliases for the Eigen types the library uses, so that the scalar type is one decision.
// Positions and velocities of a body are one contiguous 3N vector (node i at [3i, 3i+3)), so the
// solvers use them without copying (structure of arrays at body level).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>
#include <array>
#include <cstdint>

namespace toonfem {

using Real = double;
using Index = std::int32_t;

using Vec3 = Eigen::Matrix<Real, 3, 1>;
using Vec6 = Eigen::Matrix<Real, 6, 1>;
using Vec12 = Eigen::Matrix<Real, 12, 1>;
using Mat3 = Eigen::Matrix<Real, 3, 3>;
using Mat6 = Eigen::Matrix<Real, 6, 6>;
using Mat6x12 = Eigen::Matrix<Real, 6, 12>;
using Mat12x6 = Eigen::Matrix<Real, 12, 6>;
using Mat12 = Eigen::Matrix<Real, 12, 12>;
using Quat = Eigen::Quaternion<Real>;
using VecX = Eigen::Matrix<Real, Eigen::Dynamic, 1>;
using Matrix3X = Eigen::Matrix<Real, 3, Eigen::Dynamic>;
using SparseMatrix = Eigen::SparseMatrix<Real, Eigen::ColMajor, int>;

/// Four node indices of a linear tetrahedron, positively oriented after mesh construction:
/// det[x1-x0, x2-x0, x3-x0] > 0.
using Tet = std::array<Index, 4>;
/// Three node indices of a triangle; boundary triangles are wound counter-clockwise seen from outside.
using Tri = std::array<Index, 3>;

/// Node i of a 3N vector, as a writable 3-vector view.
inline auto node(VecX& v, Index i) { return v.segment<3>(3 * static_cast<Eigen::Index>(i)); }
inline auto node(const VecX& v, Index i) { return v.segment<3>(3 * static_cast<Eigen::Index>(i)); }

}  // namespace toonfem
