#include "solve/element_rotation_system.hpp"

#include <algorithm>

#include "toonfem/parallel/executor.hpp"

namespace toonfem::detail {
namespace {

constexpr Index kBlockGrain = 32;   // element blocks (of kLanes elements) per chunk
constexpr Index kNodeGrain = 1024;  // nodes per chunk

}  // namespace

ElementRotationSystem::ElementRotationSystem(const RestModel& rest)
    : rest_(rest), lanes_(*rest.lanes), q_(lanes_.num_blocks), R_(lanes_.num_blocks) {
  reset_lane_rotations(q_, R_, Mat3::Identity());
}

void ElementRotationSystem::update_rotations(const VecX& x, const RotationExtraction& s) {
  for_chunks(ex_, lanes_.num_blocks, kBlockGrain, [&](Index begin, Index end, Index) {
    Vec3L P[4];
    for (Index b = begin; b < end; ++b) {
      gather_corners(lanes_, b, x.data(), P);
      extract_rotation(deformation_gradient(lanes_, b, P), q_[b], s.max_iterations, s.tolerance);  // F = Re Ue
      R_[b] = rotation_matrix(q_[b]);
    }
  });
}

namespace {

/// out = mass_scale M in + scale Σₑ Re σ(Reᵀ ∇in) gₐ per node: with identity = 1 and in the positions,
/// σ is the stress of the co-rotated strain Reᵀ F − I (the elastic forces for scale −1); with
/// identity = 0 and in a velocity or displacement, the stiffness Re Ke Reᵀ applied to it.
void corotated_pass(const RestModel& rest, const std::vector<Mat3L>& R, Real identity, Real mass_scale, Real scale, const VecX& in,
                    VecX& out, std::vector<Real>& corners, Executor* ex) {
  const ElementLanes& lanes = *rest.lanes;
  corners.resize(static_cast<std::size_t>(12 * kLanes) * lanes.num_blocks);
  const Real mu = rest.mu, lambda = rest.lambda;
  for_chunks(ex, lanes.num_blocks, kBlockGrain, [&](Index begin, Index end, Index) {
    Vec3L P[4];
    for (Index b = begin; b < end; ++b) {
      gather_corners(lanes, b, in.data(), P);
      const Mat3L sigma = isotropic_stress(transpose_times(R[b], deformation_gradient(lanes, b, P)), mu, lambda, identity);
      write_corner_forces(lanes, b, times(R[b], sigma), scale, corners.data());
    }
  });
  out.resize(in.size());
  for_chunks(ex, rest.num_nodes(), kNodeGrain, [&](Index begin, Index end, Index) {
    gather_corner_values(lanes, corners.data(), begin, end, out.data(), false);
    if (mass_scale != 0)
      for (Index i = begin; i < end; ++i) out.segment<3>(3 * i) += (mass_scale * rest.mass[i]) * in.segment<3>(3 * i);
  });
}

}  // namespace

void ElementRotationSystem::internal_forces(const VecX& x, VecX& f) {
  corotated_pass(rest_, R_, 1.0, 0.0, -1.0, x, f, corners_, ex_);  // (3) f = −V Re σ gₐ
}

void apply_corotated_system(const RestModel& rest, const std::vector<Mat3L>& R, Real mass_scale, Real stiffness_scale,
                            const VecX& in, VecX& out, std::vector<Real>& corners, Executor* ex) {
  corotated_pass(rest, R, 0.0, mass_scale, stiffness_scale, in, out, corners, ex);
}

void ElementRotationSystem::apply_stiffness(const VecX& in, VecX& out) const {
  apply_corotated_system(rest_, R_, 0.0, 1.0, in, out, corners_, ex_);
}

void ElementRotationSystem::apply_system(Real mass_scale, Real stiffness_scale, const VecX& in, VecX& out) const {
  apply_corotated_system(rest_, R_, mass_scale, stiffness_scale, in, out, corners_, ex_);
}

void ElementRotationSystem::inverse_diagonal_blocks(Real mass_scale, Real stiffness_scale, std::vector<Mat3>& out) const {
  // K_aa = V [(λ + μ) rₐ rₐᵀ + μ |gₐ|² I] with rₐ = Re gₐ, as 6 values (xx yy zz xy yz zx) per corner.
  corners_.resize(static_cast<std::size_t>(24 * kLanes) * lanes_.num_blocks);
  const Real mu = rest_.mu, lambda = rest_.lambda;
  for_chunks(ex_, lanes_.num_blocks, kBlockGrain, [&](Index begin, Index end, Index) {
    for (Index b = begin; b < end; ++b)
      for (int a = 0; a < 4; ++a) {
        const Vec3L g = shape_gradient(lanes_, b, a);
        const Vec3L r = times(R_[b], g);
        const Lane V = lanes_.volume[b], iso = mu * (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        const Real s = lambda + mu;
        const Lane o[6] = {V * (s * r[0] * r[0] + iso), V * (s * r[1] * r[1] + iso), V * (s * r[2] * r[2] + iso),
                           V * (s * r[0] * r[1]),       V * (s * r[1] * r[2]),       V * (s * r[2] * r[0])};
        store_corner(b, a, o, 6, corners_.data());
      }
  });
  const Index n = rest_.num_nodes();
  std::vector<Real> d(6 * static_cast<std::size_t>(n));
  out.resize(n);
  for_chunks(ex_, n, kNodeGrain, [&](Index begin, Index end, Index) {
    gather_corner_values<6>(lanes_, corners_.data(), begin, end, d.data(), false);
    for (Index i = begin; i < end; ++i) {
      const Real* k = &d[6 * static_cast<std::size_t>(i)];
      Mat3 B;
      B << k[0], k[3], k[5], k[3], k[1], k[4], k[5], k[4], k[2];
      B *= stiffness_scale;
      B.diagonal().array() += mass_scale * rest_.mass[i];
      out[i] = B.inverse();  // SPD: the mass term alone makes it invertible
    }
  });
}

void node_rotations(const RestModel& rest, const std::vector<Mat3L>& R, std::vector<Quat>& q, std::vector<Real>& corners,
                    Executor* ex) {
  const ElementLanes& lanes = *rest.lanes;
  // corners: the elements' corner values, then the nodes' sums (one buffer: no allocation per call).
  const std::size_t n_corners = static_cast<std::size_t>(36 * kLanes) * lanes.num_blocks;
  corners.resize(n_corners + 9 * static_cast<std::size_t>(rest.num_nodes()));
  for_chunks(ex, lanes.num_blocks, kBlockGrain, [&](Index begin, Index end, Index) {
    for (Index b = begin; b < end; ++b) {
      Lane VR[9];
      for (int k = 0; k < 9; ++k) VR[k] = lanes.volume[b] * R[b].m[k];
      for (int a = 0; a < 4; ++a) store_corner(b, a, VR, 9, corners.data());
    }
  });
  const Index n = rest.num_nodes();
  q.resize(n, Quat::Identity());
  Real* const sums = corners.data() + n_corners;
  for_chunks(ex, n, kNodeGrain, [&](Index begin, Index end, Index) {
    gather_corner_values<9>(lanes, corners.data(), begin, end, sums, false);
    // kLanes nodes at a time through the element kernel (Newton steps from last call's rotation);
    // a short last group repeats its last node in the spare lanes, which are not stored.
    for (Index first = begin; first < end; first += kLanes) {
      Mat3L S;
      QuatL ql;
      for (int l = 0; l < kLanes; ++l) {
        const Index i = std::min<Index>(first + l, end - 1);
        for (int k = 0; k < 9; ++k) S.m[k][l] = sums[9 * static_cast<std::size_t>(i) + k];  // row-major
        ql.w[l] = q[i].w(), ql.x[l] = q[i].x(), ql.y[l] = q[i].y(), ql.z[l] = q[i].z();
      }
      extract_rotation(S, ql, 4, 1e-6);
      for (Index i = first; i < std::min<Index>(first + kLanes, end); ++i) {
        const int l = static_cast<int>(i - first);
        q[i] = Quat(ql.w[l], ql.x[l], ql.y[l], ql.z[l]);
      }
    }
  });
}

SparseMatrix ElementRotationSystem::assemble(Real mass_scale, Real stiffness_scale) const {
  // Kab = V [λ rₐ r_bᵀ + μ r_b rₐᵀ + μ (gₐ·g_b) I], rₐ = Re gₐ: the rotated (7) element blocks.
  std::vector<Eigen::Triplet<Real, int>> t;
  t.reserve(static_cast<std::size_t>(rest_.num_tets()) * 90 + 3 * rest_.num_nodes());
  const Real mu = rest_.mu, lambda = rest_.lambda;
  for (Index e = 0; e < rest_.num_tets(); ++e) {
    const Tet& tet = rest_.mesh.tets[e];
    const Mat3 R = rotation(e);
    Eigen::Matrix<Real, 3, 4> g;
    g.leftCols<3>() = rest_.Dm_inv[e].transpose();
    g.col(3) = -g.leftCols<3>().rowwise().sum();
    const Eigen::Matrix<Real, 3, 4> r = R * g;
    const Real V = rest_.volume[e] * stiffness_scale;
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        if (tet[a] < tet[b]) continue;  // lower triangle of the node blocks
        const Mat3 K = V * (lambda * r.col(a) * r.col(b).transpose() + mu * r.col(b) * r.col(a).transpose() +
                            mu * g.col(a).dot(g.col(b)) * Mat3::Identity());
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j)
            if (tet[a] > tet[b] || i >= j) t.emplace_back(3 * tet[a] + i, 3 * tet[b] + j, K(i, j));
      }
  }
  for (Index i = 0; i < rest_.num_nodes(); ++i)
    for (int c = 0; c < 3; ++c) t.emplace_back(3 * i + c, 3 * i + c, mass_scale * rest_.mass[i]);
  SparseMatrix G(3 * rest_.num_nodes(), 3 * rest_.num_nodes());
  G.setFromTriplets(t.begin(), t.end());
  return G;
}

Mat3 ElementRotationSystem::rotation(Index e) const { return lane_matrix(R_, e); }

void ElementRotationSystem::reset_rotations(const Mat3& R) { reset_lane_rotations(q_, R_, R); }

Real corotated_energy(const RestModel& rest, const std::vector<QuatL>& warm, const VecX& x, const RotationExtraction& s,
                      Executor* ex) {
  // ½ uᵀ Ke u = V (μ ‖ε‖² + λ/2 tr(ε)²) = ½ V σ : ε, with the rotations of x itself, so the
  // energy is a function of x alone.
  const ElementLanes& lanes = *rest.lanes;
  const Index nb = lanes.num_blocks;
  // The calling thread's storage, kept (an energy allocates nothing once it has grown); named by a
  // reference, which the loop's lambda captures: a thread_local named inside it would be the
  // executing worker's own.
  thread_local std::vector<Real> storage;
  std::vector<Real>& partial = storage;
  partial.assign(chunk_count(nb, kBlockGrain), 0.0);
  for_chunks(ex, nb, kBlockGrain, [&](Index begin, Index end, Index c) {
    Vec3L P[4];
    Lane E = Lane::Zero();
    for (Index b = begin; b < end; ++b) {
      gather_corners(lanes, b, x.data(), P);
      const Mat3L F = deformation_gradient(lanes, b, P);
      QuatL q = warm[b];
      extract_rotation(F, q, s.max_iterations, s.tolerance);
      const Mat3L H = transpose_times(rotation_matrix(q), F);
      const Mat3L sigma = isotropic_stress(H, rest.mu, rest.lambda, 1.0);
      Lane se = Lane::Zero();
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) se += sigma(r, k) * (0.5 * (H(r, k) + H(k, r)) - (r == k ? 1.0 : 0.0));
      E += 0.5 * lanes.volume[b] * se;
    }
    partial[c] = E.sum();
  });
  Real E = 0;
  for (Real p : partial) E += p;
  return E;
}

}  // namespace toonfem::detail
