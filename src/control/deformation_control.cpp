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
  for (Index e = 0; e < rest.num_tets(); ++e) {
    const Tet& t = rest.mesh.tets[e];
    const Mat3 R = solver.element_rotation(e);
    const Vec12 local = rest.control[e] * xi[uniform ? 0 : e];  // (15) σc = E ξc, times V Beᵀ
    for (int a = 0; a < 4; ++a) node(f, t[a]) += R * local.segment<3>(3 * a);  // (16) fc = R V Bᵀ σc
  }
}

void remove_net_torque(const VecX& mass, const VecX& x, VecX& f) {
  const Index n = static_cast<Index>(mass.size());
  const Vec3 c = mass_center(mass, x);
  Vec3 tau = Vec3::Zero();
  for (Index i = 0; i < n; ++i) tau += Vec3(node(x, i) - c).cross(Vec3(node(f, i)));
  const Vec3 omega = inertia_about(mass, x, c).completeOrthogonalDecomposition().solve(tau);
  for (Index i = 0; i < n; ++i) node(f, i) -= mass[i] * omega.cross(Vec3(node(x, i) - c));
}

}  // namespace toonfem
