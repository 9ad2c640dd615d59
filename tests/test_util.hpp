// Shared helpers for tests: deterministic random states, small meshes, a world with one body.
#pragma once

#include <random>
#include <string>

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

/// Four walls 3 m high around the square |x|, |z| < half on the ground (a box to pour a pile into).
inline void add_box_walls(World& world, Real half) {
  for (int side = 0; side < 4; ++side) {
    Obstacle wall;
    wall.name = "wall" + std::to_string(side);
    const bool along_x = side < 2;
    const Real sign = side % 2 ? 1 : -1;
    wall.shape = BoxShape{along_x ? Vec3(0.05, 1.5, half + 0.1) : Vec3(half + 0.1, 1.5, 0.05)};
    wall.pose.position = along_x ? Vec3(sign * (half + 0.05), 1.5, 0) : Vec3(0, 1.5, sign * (half + 0.05));
    world.add_obstacle(wall);
  }
}

inline constexpr SolverKind kAllSolvers[] = {SolverKind::element, SolverKind::global, SolverKind::hybrid, SolverKind::split};

}  // namespace toonfem::test
