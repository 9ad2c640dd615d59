#include "toonfem/control/deformation_control.hpp"

#include <Eigen/Dense>

#include "toonfem/fem/tet_kernels.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/solve/solver.hpp"

namespace toonfem {
namespace {
Vec6 strain_of_stretch(const Mat3& U) { return strain_to_voigt(0.5 * (U + U.transpose()) - Mat3::Identity()); }
}  // namespace

Vec6 control_strain_from_affine(const Mat3& T) {
  Mat3 R, U;
  polar_decomposition(T, R, U);  // (10) T = R U
  return strain_of_stretch(U);
}

std::vector<Vec6> control_strain_from_targets(const RestModel& rest, const VecX& targets) {
  std::vector<Vec6> xi(rest.num_tets());
  for (Index e = 0; e < rest.num_tets(); ++e) {
    const Tet& t = rest.mesh.tets[e];
    // (11)(12) Me = [d1, d2, d3], di = x̂i − x̂4; (13) Fe = Me(n) Me(0)⁻¹ with Me(0)⁻¹ = Dm⁻¹
    const Mat3 Me = tet_shape_matrix(node(targets, t[0]), node(targets, t[1]), node(targets, t[2]), node(targets, t[3]));
    Mat3 R, U;
    polar_decomposition(Me * rest.Dm_inv[e], R, U);
    xi[e] = strain_of_stretch(U);  // (14)
  }
  return xi;
}

Vec6 control_strain_from_world_stretch(const Mat3& S, const Mat3& R) { return strain_of_stretch(R.transpose() * S * R); }

void add_control_forces(const RestModel& rest, const DeformableSolver& solver, const std::vector<Vec6>& xi, VecX& f) {
  if (xi.empty()) return;
  const bool uniform = xi.size() == 1;
  const Real mu = rest.mu, lambda = rest.lambda;
  for (Index e = 0; e < rest.num_tets(); ++e) {
    const Vec6& x = xi[uniform ? 0 : e];
    if (x.isZero(0)) continue;
    // (15) σc = E ξc (ξc in Voigt form with engineering shears), (16) fc = R V Bᵀ σc: at corner a,
    // V R σc gₐ with gₐ the shape-function gradient (rows of Dm⁻¹, g₄ = −g₁ − g₂ − g₃).
    const Real tr = x[0] + x[1] + x[2];
    Mat3 sigma;
    sigma << 2 * mu * x[0] + lambda * tr, mu * x[3], mu * x[5],  //
        mu * x[3], 2 * mu * x[1] + lambda * tr, mu * x[4],       //
        mu * x[5], mu * x[4], 2 * mu * x[2] + lambda * tr;
    const Mat3 P = rest.volume[e] * solver.element_rotation(e) * sigma;
    const Mat3 PD = P * rest.Dm_inv[e].transpose();  // column a: V R σc gₐ for a < 3
    const Tet& t = rest.mesh.tets[e];
    for (int a = 0; a < 3; ++a) node(f, t[a]) += PD.col(a);
    node(f, t[3]) -= PD.rowwise().sum();
  }
}

void remove_net_torque(const VecX& mass, const VecX& x, VecX& f) {
  const Index n = static_cast<Index>(mass.size());
  const Vec3 c = mass_center(mass, x);
  Vec3 tau = Vec3::Zero();
  for (Index i = 0; i < n; ++i) tau += Vec3(node(x, i) - c).cross(Vec3(node(f, i)));
  const Vec3 omega = spin_of(inertia_about(mass, x, c), tau);
  for (Index i = 0; i < n; ++i) node(f, i) -= mass[i] * omega.cross(Vec3(node(x, i) - c));
}

}  // namespace toonfem
