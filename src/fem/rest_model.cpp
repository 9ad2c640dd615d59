#include "toonfem/fem/rest_model.hpp"

#include "toonfem/fem/tet_kernels.hpp"

namespace toonfem {

Vec12 RestModel::rest_element(Index e) const { return gather(X, mesh.tets[e]); }

Result<std::shared_ptr<const RestModel>> RestModel::create(TetMesh mesh, const Material& material) {
  if (auto ok = validate(material); !ok) return Error(ok.error()).at_field("material");
  auto m = std::make_shared<RestModel>();
  m->material = material;
  m->X = flatten(mesh.nodes);
  const Mat6 E = isotropic_elasticity(material.young_modulus, material.poisson_ratio);
  const Index ne = mesh.num_tets();
  m->Dm_inv.resize(ne);
  m->volume.resize(ne);
  m->Ke.resize(ne);
  m->control.resize(ne);
  m->mass = VecX::Zero(mesh.num_nodes());
  for (Index e = 0; e < ne; ++e) {
    const Tet& t = mesh.tets[e];
    const Mat3 Dm = tet_shape_matrix(mesh.nodes.col(t[0]), mesh.nodes.col(t[1]), mesh.nodes.col(t[2]),
                                     mesh.nodes.col(t[3]));
    const Real V = std::abs(Dm.determinant()) / 6.0;
    m->Dm_inv[e] = Dm.inverse();
    m->volume[e] = V;
    const Mat6x12 B = tet_strain_displacement(m->Dm_inv[e]);
    m->Ke[e] = tet_stiffness(B, E, V);
    m->control[e] = V * B.transpose() * E;
    for (Index k : t) m->mass[k] += material.density * V / 4.0;
  }
  for (Index i = 0; i < mesh.num_nodes(); ++i)
    if (!(m->mass[i] > 0))
      return Error{"node " + std::to_string(i) + " is not used by any tet (it would have no mass)"};
  m->total_mass = m->mass.sum();
  for (Index i = 0; i < mesh.num_nodes(); ++i) m->rest_com += m->mass[i] * mesh.nodes.col(i);
  m->rest_com /= m->total_mass;
  m->mesh = std::move(mesh);
  return std::shared_ptr<const RestModel>(std::move(m));
}

}  // namespace toonfem
