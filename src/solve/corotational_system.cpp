#include "solve/corotational_system.hpp"

#include <algorithm>

#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem::detail {

ElementPattern::ElementPattern(const RestModel& rest) {
  const Index n = 3 * rest.num_nodes();
  std::vector<Eigen::Triplet<Real, int>> triplets;
  triplets.reserve(rest.num_tets() * 144 + n);
  for (const Tet& t : rest.mesh.tets)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) triplets.emplace_back(3 * t[a] + r, 3 * t[b] + c, 0.0);
  for (Index i = 0; i < n; ++i) triplets.emplace_back(i, i, 0.0);
  matrix.resize(n, n);
  matrix.setFromTriplets(triplets.begin(), triplets.end());
  matrix.makeCompressed();
  matrix.coeffs().setZero();

  const auto find = [&](int row, int col) {
    const int* begin = matrix.innerIndexPtr() + matrix.outerIndexPtr()[col];
    const int* end = matrix.innerIndexPtr() + matrix.outerIndexPtr()[col + 1];
    return static_cast<int>(std::lower_bound(begin, end, row) - matrix.innerIndexPtr());
  };
  slot.resize(rest.num_tets());
  for (Index e = 0; e < rest.num_tets(); ++e) {
    const Tet& t = rest.mesh.tets[e];
    for (int i = 0; i < 12; ++i)
      for (int j = 0; j < 12; ++j) slot[e][12 * i + j] = find(3 * t[i / 3] + i % 3, 3 * t[j / 3] + j % 3);
  }
  diagonal.resize(n);
  for (Index i = 0; i < n; ++i) diagonal[i] = find(i, i);
  node_block.resize(rest.num_nodes());
  for (Index i = 0; i < rest.num_nodes(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) node_block[i][3 * r + c] = find(3 * i + r, 3 * i + c);
}

void ElementPattern::scatter(Index e, const Mat12& K, Real scale) {
  Real* values = matrix.valuePtr();
  const auto& s = slot[e];
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j) values[s[12 * i + j]] += scale * K(i, j);
}

CorotationalSystem::CorotationalSystem(const RestModel& rest)
    : rest_(rest), rotations_(rest.num_tets(), Quat::Identity()), pattern_(rest) {}

void CorotationalSystem::update_rotations(const VecX& x, const RotationExtraction& settings) {
  for (Index e = 0; e < rest_.num_tets(); ++e) {
    const Tet& t = rest_.mesh.tets[e];
    const Mat3 Ds = tet_shape_matrix(node(x, t[0]), node(x, t[1]), node(x, t[2]), node(x, t[3]));
    extract_rotation(Ds * rest_.Dm_inv[e], rotations_[e], settings);  // F = Ds Dm⁻¹ = Re Ue
  }
}

void CorotationalSystem::assemble(const VecX& x, Real h, VecX& f) {
  const Material& mat = rest_.material;
  f.setZero(x.size());
  pattern_.matrix.coeffs().setZero();
  Real* values = pattern_.matrix.valuePtr();
  const Real mass_scale = 1 + h * mat.mass_damping;            // M + h α M
  const Real stiffness_scale = h * mat.stiffness_damping + h * h;  // h β K + h² K
  for (Index i = 0; i < rest_.num_nodes(); ++i)
    for (int r = 0; r < 3; ++r) values[pattern_.diagonal[3 * i + r]] += mass_scale * rest_.mass[i];
  Mat12 RKR;
  for (Index e = 0; e < rest_.num_tets(); ++e) {
    const Tet& t = rest_.mesh.tets[e];
    const Mat3 R = rotations_[e].toRotationMatrix();
    const Vec12 fe = tet_corotational_force(R, rest_.Ke[e], gather(x, t), rest_.rest_element(e));  // (3)
    for (int a = 0; a < 4; ++a) node(f, t[a]) += fe.segment<3>(3 * a);
    tet_rotated_stiffness(R, rest_.Ke[e], RKR);  // (7)
    pattern_.scatter(e, RKR, stiffness_scale);
  }
}

void CorotationalSystem::inverse_diagonal_blocks(std::vector<Mat3>& out) const {
  out.resize(pattern_.node_block.size());
  const Real* values = pattern_.matrix.valuePtr();
  for (std::size_t i = 0; i < out.size(); ++i) {
    Mat3 B;
    for (int k = 0; k < 9; ++k) B(k / 3, k % 3) = values[pattern_.node_block[i][k]];
    out[i] = B.inverse();  // SPD: the mass term alone makes it invertible
  }
}

Real CorotationalSystem::energy(const VecX& x, const RotationExtraction& settings) const {
  // Rotations of x itself (warm-started from the stored ones), so the energy is a function of x.
  Real E = 0;
  for (Index e = 0; e < rest_.num_tets(); ++e) {
    const Tet& t = rest_.mesh.tets[e];
    const Mat3 Ds = tet_shape_matrix(node(x, t[0]), node(x, t[1]), node(x, t[2]), node(x, t[3]));
    Quat q = rotations_[e];
    extract_rotation(Ds * rest_.Dm_inv[e], q, settings);
    E += tet_corotational_energy(q.toRotationMatrix(), rest_.Ke[e], gather(x, t), rest_.rest_element(e));
  }
  return E;
}

}  // namespace toonfem::detail
