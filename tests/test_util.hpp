// Shared helpers for tests: deterministic random states, small meshes, a world with one body.
#pragma once

#include <random>

#include "toonfem/fem/rest_model.hpp"
#include "toonfem/mesh/primitives.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem::test {

inline std::shared_ptr<const RestModel> rest_model(Result<TetMesh> mesh, Material m = {}) {
  auto r = RestModel::create(std::move(mesh.value()), m);
  return r.value();
}

inline std::shared_ptr<const RestModel> sphere_model(Real radius = 0.5, Index tets = 384, Material m = {}) {
  return rest_model(make_sphere_mesh(radius, tets), m);
}

inline Mat3 random_rotation(std::mt19937& rng) {
  std::normal_distribution<Real> n;
  Quat q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return q.toRotationMatrix();
}

inline VecX random_perturbation(Eigen::Index size, Real amplitude, std::mt19937& rng) {
  std::uniform_real_distribution<Real> u(-amplitude, amplitude);
  VecX d(size);
  for (Eigen::Index i = 0; i < size; ++i) d[i] = u(rng);
  return d;
}

inline constexpr SolverKind kAllSolvers[] = {SolverKind::element, SolverKind::global, SolverKind::hybrid, SolverKind::split};

}  // namespace toonfem::test
