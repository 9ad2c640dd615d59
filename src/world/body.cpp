#include "toonfem/world/body.hpp"

#include "toonfem/math/mass_properties.hpp"

#include <limits>

namespace toonfem {

Body::Body(std::string name, std::shared_ptr<const RestModel> rest, const SolverSettings& solver)
    : name_(std::move(name)), rest_(std::move(rest)) {
  x = rest_->X;
  v = VecX::Zero(x.size());
  user_force = VecX::Zero(x.size());
  fixed.assign(rest_->num_nodes(), 0);
  set_solver(solver);
}

void Body::set_solver(const SolverSettings& settings) {
  solver_settings_ = settings;
  solver_ = make_solver(rest_, settings);
}

void Body::place(const Mat3& R, const Vec3& t) {
  for (Index i = 0; i < num_nodes(); ++i) node(x, i) = R * node(rest_->X, i) + t;
  solver_->reset_rotations(R);
}

void Body::set_rigid_velocity(const Vec3& linear, const Vec3& angular) {
  const Vec3 c = center_of_mass();
  for (Index i = 0; i < num_nodes(); ++i) node(v, i) = linear + angular.cross(node(x, i) - c);
}

Vec3 Body::center_of_mass() const { return mass_center(rest_->mass, x); }

Vec3 Body::linear_momentum() const {
  Vec3 p = Vec3::Zero();
  for (Index i = 0; i < num_nodes(); ++i) p += rest_->mass[i] * node(v, i);
  return p;
}

Vec3 Body::com_velocity() const { return linear_momentum() / rest_->total_mass; }

Vec3 Body::angular_momentum() const {
  Vec3 L = Vec3::Zero();
  for (Index i = 0; i < num_nodes(); ++i) L += rest_->mass[i] * Vec3(node(x, i)).cross(node(v, i));
  return L;
}

Real Body::kinetic_energy() const {
  Real k = 0;
  for (Index i = 0; i < num_nodes(); ++i) k += 0.5 * rest_->mass[i] * node(v, i).squaredNorm();
  return k;
}

Real Body::gravity_potential(const Vec3& g) const {
  Real u = 0;
  for (Index i = 0; i < num_nodes(); ++i) u -= rest_->mass[i] * g.dot(node(x, i));
  return u;
}

Eigen::AlignedBox<Real, 3> Body::bounds() const {
  const Eigen::Map<const Matrix3X> X(x.data(), 3, num_nodes());
  return Eigen::AlignedBox<Real, 3>(X.rowwise().minCoeff(), X.rowwise().maxCoeff());
}

Real Body::min_volume_ratio() const {
  Real ratio = std::numeric_limits<Real>::infinity();
  for (Index e = 0; e < rest_->num_tets(); ++e) {
    const Tet& t = rest_->mesh.tets[e];
    const Real V = signed_volume(node(x, t[0]), node(x, t[1]), node(x, t[2]), node(x, t[3]));
    ratio = std::min(ratio, V / rest_->volume[e]);
  }
  return ratio;
}

Matrix3X Body::surface_positions(const VecX& at) const {
  if (render_surface) return embedded_positions(*render_surface, rest_->mesh, at);
  return Eigen::Map<const Matrix3X>(at.data(), 3, at.size() / 3);
}

const std::vector<Tri>& Body::surface_triangles() const {
  return render_surface ? render_surface->triangles : rest_->mesh.boundary;
}

}  // namespace toonfem
