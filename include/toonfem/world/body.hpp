// A deformable body: shared rest model + its own state (positions x, velocities v, fixed nodes,
// user forces) and its solver. Positions and velocities are contiguous 3N vectors.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <algorithm>
#include <optional>

#include "toonfem/control/drag.hpp"
#include "toonfem/control/follow_through.hpp"
#include "toonfem/control/goal_shapes.hpp"
#include "toonfem/control/squash.hpp"
#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/control/stretch.hpp"
#include "toonfem/fem/rest_model.hpp"
#include "toonfem/mesh/embedding.hpp"
#include "toonfem/solve/solver.hpp"

namespace toonfem {

class Body {
 public:
  /// A body at its rest shape, at rest. Places nothing: see place().
  Body(std::string name, std::shared_ptr<const RestModel> rest, const SolverSettings& solver);

  const std::string& name() const { return name_; }
  const RestModel& rest() const { return *rest_; }
  std::shared_ptr<const RestModel> rest_ptr() const { return rest_; }
  DeformableSolver& solver() { return *solver_; }
  const DeformableSolver& solver() const { return *solver_; }
  /// Replaces the solver (e.g. switching ERS ↔ GRS live); the state is kept.
  void set_solver(const SolverSettings& settings);
  const SolverSettings& solver_settings() const { return solver_settings_; }

  /// Places the rest shape rigidly, x = R X + t, and sets the rotation warm starts to R.
  void place(const Mat3& R, const Vec3& translation);
  /// Rigid velocity field v = v_lin + ω × (x − c), c the current centre of mass.
  void set_rigid_velocity(const Vec3& linear, const Vec3& angular);

  VecX x;                        ///< positions, 3N, m
  VecX v;                        ///< velocities, 3N, m/s
  VecX user_force;               ///< external forces added every step (drags, scripts), 3N, N (empty: none)
  std::vector<char> fixed;       ///< per node: 1 = pinned (velocity held at zero)
  /// Deformation control (control/deformation_control.hpp): one Voigt strain per element in its
  /// rest frame, or one for all; empty = none, and the step is exactly plain FEM.
  std::vector<Vec6> control_strain;
  /// Squash-and-stretch settings; when set, the world's controller writes control_strain every
  /// step (squash on impact, anticipation, stretch, follow-through: control/body_control.hpp).
  std::optional<SquashStretchSettings> squash_stretch;
  /// Render surface embedded in the tets (layer 3); null: the tet mesh's boundary is drawn.
  std::shared_ptr<const SurfaceEmbedding> render_surface;
  /// A drag on one node (the viewer's mouse, scripts): an implicit spring imposed as a velocity
  /// constraint of every solve (control/drag.hpp); empty: none.
  std::optional<NodeDrag> drag;
  StretchState stretch_state;
  SquashTiming squash_timing;
  SquashState squash_state;
  FollowThroughState follow_through_state;
  /// Keyed poses the control strain pulls the body towards (control/goal_shapes.hpp); while set,
  /// the world writes control_strain every step.
  GoalShapes goals;

  Index num_nodes() const { return rest_->num_nodes(); }
  /// The surface that is drawn and exported: the render surface if there is one, else the tet
  /// mesh's boundary (then positions are all nodes, unused interior ones included), at x.
  Matrix3X surface_positions(const VecX& x) const;
  Matrix3X surface_positions() const { return surface_positions(x); }
  const std::vector<Tri>& surface_triangles() const;
  Vec3 center_of_mass() const;
  Vec3 com_velocity() const;
  Vec3 linear_momentum() const;
  Vec3 angular_momentum() const;  ///< about the origin
  Real kinetic_energy() const;
  Real elastic_energy() const { return solver_->elastic_energy(x); }
  /// −Σ mᵢ g·xᵢ, J.
  Real gravity_potential(const Vec3& gravity) const;
  Eigen::AlignedBox<Real, 3> bounds() const;
  /// Smallest current/rest tet volume ratio (negative if any tet is inverted).
  Real min_volume_ratio() const;
  bool finite() const { return x.allFinite() && v.allFinite(); }
  bool has_pinned_nodes() const { return std::find(fixed.begin(), fixed.end(), 1) != fixed.end(); }

 private:
  std::string name_;
  std::shared_ptr<const RestModel> rest_;
  SolverSettings solver_settings_;
  std::unique_ptr<DeformableSolver> solver_;
};

}  // namespace toonfem
