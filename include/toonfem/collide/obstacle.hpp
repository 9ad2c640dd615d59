// Rigid obstacles (DESIGN §5): infinite plane, box, sphere, capsule and static triangle mesh, each
// static or kinematic (moved by a script: constant linear and angular velocity, or keyframes).
//
// Every shape answers one query in its own frame: the signed distance of a point with the closest
// surface point and the outward normal. Contacts are found by conservative advancement along the
// node's motion over the step, taken relative to the obstacle (the start point in the obstacle's
// pose at t, the predicted end point in its pose at t + h): the node advances by its distance to
// the surface, which can never overshoot, so a node that would cross a 5 cm wall in one step is
// stopped at the wall's face, not found inside or behind it (no tunnelling).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "toonfem/collide/contact_event.hpp"
#include "toonfem/collide/ground_plane.hpp"
#include "toonfem/collide/sphere_tree.hpp"
#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct PlaneShape {
  Vec3 normal = Vec3::UnitY();  ///< unit, out of the solid half-space (local frame)
  Real offset = 0;              ///< the plane is n·q = offset, m
};
struct BoxShape {
  Vec3 half_extents = Vec3::Constant(0.5);  ///< centred on the local origin, m
};
struct SphereShape {
  Real radius = 0.5;  ///< centred on the local origin, m
};
struct CapsuleShape {
  Vec3 a = Vec3::Zero(), b = Vec3::UnitY();  ///< axis end points (local), m
  Real radius = 0.1;                          ///< m
};

/// A static triangle mesh with its own sphere tree. The side its triangles face (counter-clockwise
/// winding) is outside, found with angle-weighted pseudo-normals (Bærentzen & Aanæs 2005): a closed
/// mesh is a solid, an open one (terrain, a ramp) a one-sided surface whose back is solid.
class TriangleMeshShape {
 public:
  static Result<std::shared_ptr<const TriangleMeshShape>> create(Matrix3X vertices, std::vector<Tri> triangles);
  const VecX& vertices() const { return x_; }
  const std::vector<Tri>& triangles() const { return tree_.triangles(); }
  const SphereTree& tree() const { return tree_; }
  bool closed() const { return tree_.closed(); }
  /// Signed distance (< 0 behind the surface), closest point and outward normal.
  struct Query {
    Real distance;
    Vec3 point, normal;
  };
  Query query(const Vec3& q) const;

 private:
  VecX x_;
  SphereTree tree_;
};

using ObstacleShape = std::variant<PlaneShape, BoxShape, SphereShape, CapsuleShape, std::shared_ptr<const TriangleMeshShape>>;

/// A rigid placement p = R q + t.
struct Pose {
  Mat3 rotation = Mat3::Identity();
  Vec3 position = Vec3::Zero();
  Vec3 apply(const Vec3& q) const { return rotation * q + position; }
  Vec3 inverse(const Vec3& p) const { return rotation.transpose() * (p - position); }
};

struct Keyframe {
  Real t = 0;  ///< s
  Vec3 position = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();
};

/// Scripted motion. With keyframes (sorted by t) the pose is interpolated (linear position,
/// slerp rotation) and held before the first and after the last; otherwise the pose moves with
/// constant linear velocity and angular velocity about its position.
struct Motion {
  Vec3 velocity = Vec3::Zero();          ///< m/s
  Vec3 angular_velocity = Vec3::Zero();  ///< rad/s
  std::vector<Keyframe> keyframes;
  bool moving() const { return !keyframes.empty() || !velocity.isZero(0) || !angular_velocity.isZero(0); }
};

struct Obstacle {
  std::string name = "obstacle";
  ObstacleShape shape = PlaneShape{};
  Pose pose;                  ///< at t = 0 (keyframes replace it)
  Motion motion;
  Real friction = 0.5;        ///< Coulomb μ ≥ 0
  Real restitution = 0;       ///< per-node restitution in [0, 1]

  Pose pose_at(Real t) const;
};

Status validate(const Obstacle& obstacle);
/// The infinite ground plane as an obstacle.
Obstacle make_obstacle(const GroundPlane& plane);

/// Closest surface point of a shape to q (local frame): signed distance (< 0 inside), point, normal.
struct SurfacePoint {
  Real distance = 0;
  Vec3 point = Vec3::Zero();
  Vec3 normal = Vec3::UnitY();
};
SurfacePoint closest_surface_point(const ObstacleShape& shape, const Vec3& q);

/// A node whose motion over the step reaches the obstacle.
struct ObstacleContact {
  Index node = -1;
  Vec3 normal = Vec3::UnitY();           ///< world, unit, out of the obstacle
  Real depth = 0;                        ///< how far the predicted end lies behind the surface, m
  Real approach = 0;                     ///< normal speed towards the obstacle, relative to it, m/s
  Real landing = 0;                      ///< n·v that ends the step on the surface, m/s
  Vec3 surface_velocity = Vec3::Zero();  ///< of the obstacle at the contact point, m/s
};

/// Contact of a node at x (time t) moving with v over [t, t + h], or nothing. With touching, a node
/// within `skin` of the surface is reported even if its motion leaves it (persisting contacts).
std::optional<ObstacleContact> obstacle_contact(const Obstacle& obstacle, const Pose& now, const Pose& next,
                                                const Vec3& x, const Vec3& v, Real h, Real skin = -1);

/// How far an obstacle's surface near the sphere (centre, radius) can move from pose `now` to pose
/// `next`: the translation, plus the turn times the farthest reach of the sphere from the
/// obstacle's origin, m (the bound the contact solver and sleeping take for a step's motion).
Real surface_sweep(const Pose& now, const Pose& next, const Vec3& center, Real radius);

/// Deepest penetration of any node of x (3N) into the obstacle at time t, m (0 if none).
Real obstacle_penetration(const Obstacle& obstacle, Real t, const VecX& x);

}  // namespace toonfem
