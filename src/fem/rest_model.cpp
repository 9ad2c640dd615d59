#include "toonfem/fem/rest_model.hpp"

#include "fem/element_lanes.hpp"
#include "solve/shared_solver_data.hpp"
#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem {

Vec12 RestModel::rest_element(Index e) const { return gather(X, mesh.tets[e]); }

Mat12 RestModel::stiffness(Index e) const {
  return tet_stiffness(tet_strain_displacement(Dm_inv[e]), isotropic_elasticity(material.young_modulus, material.poisson_ratio),
                       volume[e]);
}

Mat12x6 RestModel::control_matrix(Index e) const {
  return volume[e] * tet_strain_displacement(Dm_inv[e]).transpose() *
         isotropic_elasticity(material.young_modulus, material.poisson_ratio);
}

Result<std::shared_ptr<const RestModel>> RestModel::create(TetMesh mesh, const Material& material) {
  if (auto ok = validate(material); !ok) return Error(ok.error()).at_field("material");
  auto m = std::make_shared<RestModel>();
  m->material = material;
  m->mu = material.young_modulus / (2 * (1 + material.poisson_ratio));
  m->lambda = material.young_modulus * material.poisson_ratio / ((1 + material.poisson_ratio) * (1 - 2 * material.poisson_ratio));
  m->X = flatten(mesh.nodes);
  const Index ne = mesh.num_tets();
  m->Dm_inv.resize(ne);
  m->volume.resize(ne);
  m->mass = VecX::Zero(mesh.num_nodes());
  for (Index e = 0; e < ne; ++e) {
    const Tet& t = mesh.tets[e];
    const Mat3 Dm = tet_shape_matrix(mesh.nodes.col(t[0]), mesh.nodes.col(t[1]), mesh.nodes.col(t[2]),
                                     mesh.nodes.col(t[3]));
    const Real V = std::abs(Dm.determinant()) / 6.0;
    m->Dm_inv[e] = Dm.inverse();
    m->volume[e] = V;
    for (Index k : t) m->mass[k] += material.density * V / 4.0;
  }
  for (Index i = 0; i < mesh.num_nodes(); ++i)
    if (!(m->mass[i] > 0))
      return Error{"node " + std::to_string(i) + " is not used by any tet (it would have no mass)"};
  m->total_mass = m->mass.sum();
  for (Index i = 0; i < mesh.num_nodes(); ++i) m->rest_com += m->mass[i] * mesh.nodes.col(i);
  m->rest_com /= m->total_mass;
  m->lanes = std::make_shared<const detail::ElementLanes>(
      detail::ElementLanes::build(mesh.tets, m->Dm_inv, m->volume, mesh.num_nodes()));
  m->shared = std::make_shared<detail::SharedSolverData>();
  m->mesh = std::move(mesh);
  return std::shared_ptr<const RestModel>(std::move(m));
}

}  // namespace toonfem
