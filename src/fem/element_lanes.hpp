// Element data in lanes, and element kernels vectorised across elements.
//
// The tets of a rest model are grouped into blocks of kLanes (8: one AVX-512 register of doubles,
// two of AVX2); every per-element quantity is stored as one Eigen array per block (structure of
// arrays), so a kernel written like the scalar math — F = Ds Dm⁻¹, R = polar(F), σ = 2μ ε + λ tr ε I
// — runs on kLanes elements at once. Padding lanes of the last block repeat its last element with
// zero volume: whatever they compute is multiplied by zero.
//
// Node sums are gathers, not scatters: each node lists the (block, corner, lane) slots that touch
// it in a fixed order, so a parallel loop over nodes adds the same numbers in the same order for
// any thread count.
#pragma once

#include <algorithm>
#include <vector>
#if defined(__AVX512F__) && defined(__AVX512VL__)
#include <immintrin.h>
#endif

#include "toonfem/math/rotation.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {
struct RestModel;
}

namespace toonfem::detail {

inline constexpr int kLanes = 8;
using Lane = Eigen::Array<Real, kLanes, 1>;

/// A 3×3 matrix of lanes, row-major: m[3 r + c].
struct Mat3L {
  Lane m[9];
  Lane& operator()(int r, int c) { return m[3 * r + c]; }
  const Lane& operator()(int r, int c) const { return m[3 * r + c]; }
};
struct Vec3L {
  Lane v[3];
  Lane& operator[](int i) { return v[i]; }
  const Lane& operator[](int i) const { return v[i]; }
};
/// Unit quaternions of kLanes elements.
struct QuatL {
  Lane w, x, y, z;
};

struct ElementLanes {
  Index num_tets = 0, num_blocks = 0;
  std::vector<Index> nodes;     ///< nodes[(4 b + a) kLanes + l]: corner a of lane l of block b
  std::vector<Lane> Dm_inv;     ///< Dm_inv[9 b + 3 r + c]
  std::vector<Lane> volume;     ///< per block; 0 in padding lanes
  /// Node gathers: the slots s = (4 b + a) kLanes + l of node i are incidence[incidence_ptr[i] ..).
  std::vector<Index> incidence_ptr, incidence;

  static ElementLanes build(const std::vector<Tet>& tets, const std::vector<Mat3>& Dm_inv, const std::vector<Real>& volume,
                            Index num_nodes);
  Index tet(Index block, int lane) const { return block * kLanes + lane; }
  bool valid(Index block, int lane) const { return tet(block, lane) < num_tets; }
};

// ---- kernels on one block ---------------------------------------------------------------------

/// The four corners' values of a 3N vector (positions, velocities), as lanes: P[a][c].
inline void gather_corners(const ElementLanes& L, Index b, const Real* x, Vec3L P[4]) {
  const Index* nd = &L.nodes[static_cast<std::size_t>(4 * b) * kLanes];
#if defined(__AVX512F__) && defined(__AVX512VL__)
  if constexpr (kLanes == 8) {
    // Each lane's node as one masked 4-wide load (x, y, z, 0), then an 8 × 3 transpose.
    const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13), hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    for (int a = 0; a < 4; ++a) {
      const Index* n = nd + a * kLanes;
      const auto row = [&](int l) { return _mm256_maskz_loadu_pd(0x7, x + 3 * static_cast<std::size_t>(n[l])); };
      __m512d w[4];
      for (int j = 0; j < 4; ++j) w[j] = _mm512_insertf64x4(_mm512_castpd256_pd512(row(j)), row(j + 4), 1);
      const __m512d t0 = _mm512_unpacklo_pd(w[0], w[1]), t1 = _mm512_unpackhi_pd(w[0], w[1]);
      const __m512d t2 = _mm512_unpacklo_pd(w[2], w[3]), t3 = _mm512_unpackhi_pd(w[2], w[3]);
      _mm512_storeu_pd(P[a][0].data(), _mm512_permutex2var_pd(t0, lo, t2));
      _mm512_storeu_pd(P[a][1].data(), _mm512_permutex2var_pd(t1, lo, t3));
      _mm512_storeu_pd(P[a][2].data(), _mm512_permutex2var_pd(t0, hi, t2));
    }
    return;
  }
#endif
  for (int a = 0; a < 4; ++a)
    for (int l = 0; l < kLanes; ++l) {
      const Real* p = x + 3 * static_cast<std::size_t>(nd[a * kLanes + l]);
      P[a][0][l] = p[0];
      P[a][1][l] = p[1];
      P[a][2][l] = p[2];
    }
}

/// F = Ds Dm⁻¹ with Ds = [x1 − x4, x2 − x4, x3 − x4] (also the velocity gradient of velocities).
inline Mat3L deformation_gradient(const ElementLanes& L, Index b, const Vec3L P[4]) {
  const Lane* D = &L.Dm_inv[9 * static_cast<std::size_t>(b)];
  Mat3L F;
  for (int r = 0; r < 3; ++r) {
    const Lane d0 = P[0][r] - P[3][r], d1 = P[1][r] - P[3][r], d2 = P[2][r] - P[3][r];
    for (int c = 0; c < 3; ++c) F(r, c) = d0 * D[c] + d1 * D[3 + c] + d2 * D[6 + c];
  }
  return F;
}

/// Shape-function gradient gₐ of corner a (rows of Dm⁻¹; g₄ = −g₁ − g₂ − g₃).
inline Vec3L shape_gradient(const ElementLanes& L, Index b, int a) {
  const Lane* D = &L.Dm_inv[9 * static_cast<std::size_t>(b)];
  Vec3L g;
  for (int c = 0; c < 3; ++c) g[c] = a < 3 ? D[3 * a + c] : Lane(-(D[c] + D[3 + c] + D[6 + c]));
  return g;
}

inline Mat3L rotation_matrix(const QuatL& q) {
  const Lane xx = q.x * q.x, yy = q.y * q.y, zz = q.z * q.z, xy = q.x * q.y, xz = q.x * q.z, yz = q.y * q.z;
  const Lane wx = q.w * q.x, wy = q.w * q.y, wz = q.w * q.z;
  Mat3L R;
  R(0, 0) = 1 - 2 * (yy + zz); R(0, 1) = 2 * (xy - wz);     R(0, 2) = 2 * (xz + wy);
  R(1, 0) = 2 * (xy + wz);     R(1, 1) = 1 - 2 * (xx + zz); R(1, 2) = 2 * (yz - wx);
  R(2, 0) = 2 * (xz - wy);     R(2, 1) = 2 * (yz + wx);     R(2, 2) = 1 - 2 * (xx + yy);
  return R;
}


/// q in every lane.
inline QuatL quat_lanes(const Quat& q) {
  QuatL l;
  l.w = q.w();
  l.x = q.x();
  l.y = q.y();
  l.z = q.z();
  return l;
}

/// Element e's rotation out of per-block lanes.
inline Mat3 lane_matrix(const std::vector<Mat3L>& R, Index e) {
  const Index b = e / kLanes, l = e % kLanes;
  Mat3 out;
  for (int k = 0; k < 9; ++k) out(k / 3, k % 3) = R[b].m[k][l];
  return out;
}

/// Every element's rotation (quaternion and matrix) set to R.
inline void reset_lane_rotations(std::vector<QuatL>& q, std::vector<Mat3L>& matrices, const Mat3& R) {
  std::fill(q.begin(), q.end(), quat_lanes(Quat(R)));
  for (std::size_t b = 0; b < q.size(); ++b) matrices[b] = rotation_matrix(q[b]);
}

/// The rotation R maximising tr(Rᵀ A) (the polar rotation where det A > 0; a proper rotation
/// whatever A, so inverted elements stay recoverable), on lanes, warm-started from q. With
/// R(θ) = exp([θ]×) R and C = A Rᵀ, tr(R(θ)ᵀ A) ≈ tr C + θ·g − ½ θᵀ H θ with g = Σᵢ rᵢ × aᵢ (columns of R
/// and A) and H = tr(C) I − sym(C). Müller et al. 2016 step with θ = g / tr C (linear convergence,
/// slow where the element is stretched unevenly); we take the Newton step θ = H⁻¹ g (quadratic: one
/// or two iterations from last step's rotation) where H is positive definite and well conditioned,
/// which holds near the maximum of any element not close to inverting, and Müller's step
/// elsewhere. exp is taken as the normalised (1, θ/2) (the same rotation to second order). A lane
/// whose update is below `tolerance` radians keeps its rotation (the deadband of
/// RotationExtraction); stops when every lane has, or after max_iterations. Inverted lanes are
/// then corrected (correct_inverted_rotations).
inline void extract_rotation_iterations(const Mat3L& A, QuatL& q, int max_iterations, Real tolerance) {
  const Real tol2 = tolerance * tolerance;
  for (int it = 0; it < max_iterations; ++it) {
    const Mat3L R = rotation_matrix(q);
    Mat3L C;  // A Rᵀ
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) C(i, j) = A(i, 0) * R(j, 0) + A(i, 1) * R(j, 1) + A(i, 2) * R(j, 2);
    const Lane gx = C(2, 1) - C(1, 2), gy = C(0, 2) - C(2, 0), gz = C(1, 0) - C(0, 1);
    const Lane tr = C(0, 0) + C(1, 1) + C(2, 2);
    const Lane h00 = tr - C(0, 0), h11 = tr - C(1, 1), h22 = tr - C(2, 2);
    const Lane h01 = -0.5 * (C(0, 1) + C(1, 0)), h02 = -0.5 * (C(0, 2) + C(2, 0)), h12 = -0.5 * (C(1, 2) + C(2, 1));
    const Lane c00 = h11 * h22 - h12 * h12, c01 = h02 * h12 - h01 * h22, c02 = h01 * h12 - h02 * h11;
    const Lane c11 = h00 * h22 - h02 * h02, c12 = h01 * h02 - h00 * h12, c22 = h00 * h11 - h01 * h01;
    const Lane det = h00 * c00 + h01 * c01 + h02 * c02;
    const auto newton = (h00 > 0) && (c22 > 0) && (det > 1e-6 * tr.abs() * tr * tr);
    const Lane inv = 1.0 / newton.select(det, tr.abs() + 1e-9);  // one division for either step
    const Lane wx = newton.select(c00 * gx + c01 * gy + c02 * gz, gx) * inv;
    const Lane wy = newton.select(c01 * gx + c11 * gy + c12 * gz, gy) * inv;
    const Lane wz = newton.select(c02 * gx + c12 * gy + c22 * gz, gz) * inv;
    const Lane step2 = wx * wx + wy * wy + wz * wz;
    const auto moving = step2 >= tol2;
    if (!moving.any()) break;
    const Lane hx = 0.5 * wx, hy = 0.5 * wy, hz = 0.5 * wz;
    Lane w = q.w - hx * q.x - hy * q.y - hz * q.z;
    Lane x = q.x + hx * q.w + hy * q.z - hz * q.y;
    Lane y = q.y - hx * q.z + hy * q.w + hz * q.x;
    Lane z = q.z + hx * q.y - hy * q.x + hz * q.w;
    const Lane s = (w * w + x * x + y * y + z * z).rsqrt();
    q.w = moving.select(w * s, q.w);
    q.x = moving.select(x * s, q.x);
    q.y = moving.select(y * s, q.y);
    q.z = moving.select(z * s, q.z);
    // Newton converges quadratically: after steps of at most √tolerance the next one would be
    // below the tolerance, so it need not be computed.
    if ((newton || !moving).all() && (moving.select(step2, Lane::Zero()) < tolerance).all()) break;
  }
}

inline Lane determinant(const Mat3L& A) {
  return A(0, 0) * (A(1, 1) * A(2, 2) - A(1, 2) * A(2, 1)) - A(0, 1) * (A(1, 0) * A(2, 2) - A(1, 2) * A(2, 0)) +
         A(0, 2) * (A(1, 0) * A(2, 1) - A(1, 1) * A(2, 0));
}

/// Inversion recovery (Irving, Teran, Fedkiw 2004, "Invertible finite elements"): a lane whose A
/// is inverted or flat (det A ≤ 0), or whose warm-started rotation sits at a stationary point of
/// tr(Rᵀ A) that is not its maximum (tr(Rᵀ A) ≤ 0: the fixed-point iteration has no gradient to
/// leave a saddle by), gets the rotation of the SVD A = U Σ Vᵀ with U and V made proper by moving
/// the reflection into the smallest singular value. Rᵀ A is then symmetric with its one negative
/// eigenvalue along the direction that is least stretched, so the co-rotated stress compresses
/// nothing else and pushes the element back through zero volume along the shortest way. (A warm
/// start can leave an inverted element at a saddle whose "rest" is the inverted shape: a resting
/// head-shaped body kept a tet at −0.21 of its volume.) Scalar SVDs, only for such lanes.
inline void correct_inverted_rotations(const Mat3L& A, QuatL& q) {
  const Lane det = determinant(A);
  const Mat3L R = rotation_matrix(q);
  Lane tr = Lane::Zero();  // tr(Rᵀ A)
  for (int k = 0; k < 9; ++k) tr += R.m[k] * A.m[k];
  const auto bad = (det <= 0) || (tr <= 0);
  if (!bad.any()) return;
  for (int l = 0; l < kLanes; ++l) {
    if (!bad[l]) continue;
    Mat3 a, Rl, S;
    for (int k = 0; k < 9; ++k) a(k / 3, k % 3) = A.m[k][l];
    polar_decomposition(a, Rl, S);  // the reflection in the smallest singular value
    const Quat ql(Rl);
    q.w[l] = ql.w();
    q.x[l] = ql.x();
    q.y[l] = ql.y();
    q.z[l] = ql.z();
  }
}

/// extract_rotation_iterations, then correct_inverted_rotations: the rotation of every element
/// whatever its state, proper, and pushing inverted elements back to positive volume.
inline void extract_rotation(const Mat3L& A, QuatL& q, int max_iterations, Real tolerance) {
  extract_rotation_iterations(A, q, max_iterations, tolerance);
  correct_inverted_rotations(A, q);
}

inline Mat3L transpose_times(const Mat3L& A, const Mat3L& B) {  // Aᵀ B
  Mat3L C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = A(0, r) * B(0, c) + A(1, r) * B(1, c) + A(2, r) * B(2, c);
  return C;
}
inline Mat3L times(const Mat3L& A, const Mat3L& B) {  // A B
  Mat3L C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = A(r, 0) * B(0, c) + A(r, 1) * B(1, c) + A(r, 2) * B(2, c);
  return C;
}
inline Vec3L times(const Mat3L& A, const Vec3L& v) {
  Vec3L o;
  for (int r = 0; r < 3; ++r) o[r] = A(r, 0) * v[0] + A(r, 1) * v[1] + A(r, 2) * v[2];
  return o;
}
inline Vec3L transpose_times(const Mat3L& A, const Vec3L& v) {
  Vec3L o;
  for (int r = 0; r < 3; ++r) o[r] = A(0, r) * v[0] + A(1, r) * v[1] + A(2, r) * v[2];
  return o;
}

/// Per-corner values are stored slot-major, `width` values per slot s = (4 b + a) kLanes + l
/// (contiguous, so a node's gather reads one short run per incident element).
inline void store_corner(Index b, int a, const Lane* values, int width, Real* out) {
  Real* o = out + static_cast<std::size_t>((4 * b + a) * kLanes) * width;
#if defined(__AVX512F__) && defined(__AVX512VL__)
  if (kLanes == 8 && width == 3) {  // (kLanes is 8 wherever AVX-512 is; width is a run-time value)
    // The 8 × 3 transpose of gather_corners, backwards: three whole-vector stores.
    const __m512d x = _mm512_loadu_pd(values[0].data()), y = _mm512_loadu_pd(values[1].data()), z = _mm512_loadu_pd(values[2].data());
    const auto part = [&](__m512i xy, __mmask8 from_z, __m512i zi) {
      return _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(x, xy, y), from_z, zi, z);
    };
    _mm512_storeu_pd(o, part(_mm512_setr_epi64(0, 8, 0, 1, 9, 0, 2, 10), 0b00100100, _mm512_setr_epi64(0, 0, 0, 0, 0, 1, 0, 0)));
    _mm512_storeu_pd(o + 8, part(_mm512_setr_epi64(0, 3, 11, 0, 4, 12, 0, 5), 0b01001001, _mm512_setr_epi64(2, 0, 0, 3, 0, 0, 4, 0)));
    _mm512_storeu_pd(o + 16, part(_mm512_setr_epi64(13, 0, 6, 14, 0, 7, 15, 0), 0b10010010, _mm512_setr_epi64(0, 5, 0, 0, 6, 0, 0, 7)));
    return;
  }
#endif
  for (int l = 0; l < kLanes; ++l)
    for (int k = 0; k < width; ++k) o[l * width + k] = values[k][l];
}

/// Node forces fₐ = sign V P gₐ of a first Piola–Kirchhoff-like tensor P (for (3): P = R σ, sign
/// −1), stored per corner (3 values per slot).
inline void write_corner_forces(const ElementLanes& L, Index b, const Mat3L& P, Real sign, Real* out) {
  const Lane V = sign * L.volume[b];
  Lane g4[3] = {Lane::Zero(), Lane::Zero(), Lane::Zero()};
  Lane f[3];
  for (int a = 0; a < 3; ++a) {
    const Vec3L g = shape_gradient(L, b, a);
    for (int c = 0; c < 3; ++c) g4[c] -= g[c];
    for (int r = 0; r < 3; ++r) f[r] = V * (P(r, 0) * g[0] + P(r, 1) * g[1] + P(r, 2) * g[2]);
    store_corner(b, a, f, 3, out);
  }
  for (int r = 0; r < 3; ++r) f[r] = V * (P(r, 0) * g4[0] + P(r, 1) * g4[1] + P(r, 2) * g4[2]);
  store_corner(b, 3, f, 3, out);
}

/// f[width i + k] = Σ over node i's slots of the per-corner values (stored as store_corner does;
/// width 3 is what write_corner_forces writes), for nodes [begin, end): a gather in a fixed order.
/// add: f += instead of f =.
template <int width>
void gather_corner_values(const ElementLanes& L, const Real* corners, Index begin, Index end, Real* f, bool add) {
  const Index* ptr = L.incidence_ptr.data();
  const Index* slots = L.incidence.data();
#if defined(__AVX512F__) && defined(__AVX512VL__)
  if constexpr (width == 3) {
    // One masked 4-wide load per slot, into two sums (one would chain every add on the last).
    const auto load = [&](Index j) { return _mm256_maskz_loadu_pd(0x7, corners + 3 * static_cast<std::size_t>(slots[j])); };
    for (Index i = begin; i < end; ++i) {
      __m256d s0 = _mm256_setzero_pd(), s1 = _mm256_setzero_pd();
      Index j = ptr[i];
      for (; j + 2 <= ptr[i + 1]; j += 2) s0 = _mm256_add_pd(s0, load(j)), s1 = _mm256_add_pd(s1, load(j + 1));
      if (j < ptr[i + 1]) s0 = _mm256_add_pd(s0, load(j));
      __m256d sum = _mm256_add_pd(s0, s1);
      Real* fi = f + 3 * static_cast<std::size_t>(i);
      if (add) sum = _mm256_add_pd(sum, _mm256_maskz_loadu_pd(0x7, fi));
      _mm256_mask_storeu_pd(fi, 0x7, sum);
    }
    return;
  }
#endif
  for (Index i = begin; i < end; ++i) {
    Real sum[width] = {};
    for (Index j = ptr[i]; j < ptr[i + 1]; ++j) {
      const Real* c = corners + static_cast<std::size_t>(slots[j]) * width;
      for (int k = 0; k < width; ++k) sum[k] += c[k];
    }
    Real* fi = f + static_cast<std::size_t>(width) * i;
    for (int k = 0; k < width; ++k) fi[k] = add ? fi[k] + sum[k] : sum[k];
  }
}
inline void gather_corner_values(const ElementLanes& L, const Real* corners, Index begin, Index end, Real* f, bool add) {
  gather_corner_values<3>(L, corners, begin, end, f, add);
}

/// (2) σ = 2μ ε + λ tr(ε) I for ε = sym(H) − shift·I: with H = RᵀF and shift 1, the co-rotated
/// strain (1) of the un-rotated displacement Rᵀx − X; with a displacement gradient and shift 0,
/// the stress of a stiffness product.
inline Mat3L isotropic_stress(const Mat3L& H, Real mu, Real lambda, Real shift) {
  const Lane tr = H(0, 0) + H(1, 1) + H(2, 2) - 3.0 * shift;
  Mat3L sigma;
  for (int r = 0; r < 3; ++r) {
    sigma(r, r) = 2 * mu * (H(r, r) - shift) + lambda * tr;
    for (int c = r + 1; c < 3; ++c) sigma(r, c) = sigma(c, r) = mu * (H(r, c) + H(c, r));
  }
  return sigma;
}

}  // namespace toonfem::detail
