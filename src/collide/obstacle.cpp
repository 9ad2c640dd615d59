#include "toonfem/collide/obstacle.hpp"

#include <algorithm>
#include <cmath>

#include "toonfem/collide/geometry.hpp"
#include "toonfem/mesh/tet_mesh.hpp"

namespace toonfem {

const char* to_string(ContactStage s) {
  switch (s) {
    case ContactStage::begin: return "begin";
    case ContactStage::persist: return "persist";
    case ContactStage::end: return "end";
  }
  return "?";
}

// ---- triangle mesh --------------------------------------------------------------------------

Result<std::shared_ptr<const TriangleMeshShape>> TriangleMeshShape::create(Matrix3X vertices, std::vector<Tri> triangles) {
  if (triangles.empty()) return Error{"the obstacle mesh has no triangles"};
  if (!vertices.allFinite()) return Error{"the obstacle mesh has non-finite vertices"};
  auto shape = std::make_shared<TriangleMeshShape>();
  shape->x_ = flatten(vertices);
  const Index nv = static_cast<Index>(vertices.cols());
  std::vector<Tri> kept;
  for (const Tri& t : triangles) {
    for (Index v : t)
      if (v < 0 || v >= nv) return Error{"an obstacle mesh triangle uses a vertex out of range"};
    if (triangle_normal(node(shape->x_, t[0]), node(shape->x_, t[1]), node(shape->x_, t[2])).isZero(0)) continue;
    kept.push_back(t);
  }
  if (kept.empty()) return Error{"every triangle of the obstacle mesh is degenerate"};
  SphereTreeSettings settings;
  settings.leaf_size = 4;
  auto tree = SphereTree::build(shape->x_, kept, settings);
  if (!tree) return tree.take_error();
  shape->tree_ = std::move(*tree);
  return std::shared_ptr<const TriangleMeshShape>(std::move(shape));
}

TriangleMeshShape::Query TriangleMeshShape::query(const Vec3& q) const {
  // Signed by the pseudo-normal for open meshes too: the side the triangles face is outside.
  const NearestTriangle nt = tree_.nearest(x_, q, std::numeric_limits<Real>::infinity());
  const Vec3 pseudo = tree_.pseudo_normal(x_, nt.triangle, nt.feature);
  const Vec3 diff = q - nt.point;
  const Real d = diff.norm();
  const Real sign = diff.dot(pseudo) < 0 ? -1 : 1;
  return {sign * d, nt.point, d > 1e-12 ? Vec3(sign * diff / d) : pseudo};
}

// ---- poses, validation ----------------------------------------------------------------------

Pose Obstacle::pose_at(Real t) const {
  const auto& kf = motion.keyframes;
  if (!kf.empty()) {
    if (t <= kf.front().t) return {kf.front().rotation, kf.front().position};
    if (t >= kf.back().t) return {kf.back().rotation, kf.back().position};
    const auto it = std::upper_bound(kf.begin(), kf.end(), t, [](Real v, const Keyframe& k) { return v < k.t; });
    const Keyframe& b = *it;
    const Keyframe& a = *(it - 1);
    const Real s = (t - a.t) / (b.t - a.t);
    const Quat qa(a.rotation), qb(b.rotation);
    return {qa.slerp(s, qb).toRotationMatrix(), (1 - s) * a.position + s * b.position};
  }
  Pose p = pose;
  p.position += t * motion.velocity;
  const Real angle = motion.angular_velocity.norm() * t;
  if (angle > 0) p.rotation = Eigen::AngleAxis<Real>(angle, motion.angular_velocity.normalized()).toRotationMatrix() * p.rotation;
  return p;
}

namespace {
/// Finite, orthonormal to 1e-6 and proper.
bool is_rotation(const Mat3& R) {
  return R.allFinite() && (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 && R.determinant() > 0;
}
}  // namespace

Status validate(const Obstacle& o) {
  if (!(o.friction >= 0) || !std::isfinite(o.friction)) return Error{"friction must be ≥ 0", "", 0, "friction"};
  if (!(o.restitution >= 0 && o.restitution <= 1)) return Error{"restitution must be in [0, 1]", "", 0, "restitution"};
  if (!o.pose.position.allFinite() || !o.pose.rotation.allFinite()) return Error{"pose must be finite", "", 0, "position"};
  if (!is_rotation(o.pose.rotation)) return Error{"pose rotation must be a rotation (orthonormal, determinant 1)", "", 0, "rotation"};
  struct V {
    Status operator()(const PlaneShape& p) const {
      if (!p.normal.allFinite() || std::abs(p.normal.norm() - 1) > 1e-9) return Error{"plane normal must be a unit vector", "", 0, "normal"};
      if (!std::isfinite(p.offset)) return Error{"plane offset must be finite", "", 0, "offset"};
      return Ok{};
    }
    Status operator()(const BoxShape& b) const {
      if (!b.half_extents.allFinite() || !(b.half_extents.minCoeff() > 0)) return Error{"box size must be positive in every direction", "", 0, "size"};
      return Ok{};
    }
    Status operator()(const SphereShape& s) const {
      if (!(s.radius > 0) || !std::isfinite(s.radius)) return Error{"sphere radius must be positive", "", 0, "radius"};
      return Ok{};
    }
    Status operator()(const CapsuleShape& c) const {
      if (!(c.radius > 0) || !std::isfinite(c.radius)) return Error{"capsule radius must be positive", "", 0, "radius"};
      if (!c.a.allFinite() || !c.b.allFinite()) return Error{"capsule end points must be finite", "", 0, "a"};
      return Ok{};
    }
    Status operator()(const std::shared_ptr<const TriangleMeshShape>& m) const {
      if (!m) return Error{"mesh obstacle has no mesh", "", 0, "path"};
      return Ok{};
    }
  };
  if (auto s = std::visit(V{}, o.shape); !s) return s;
  for (std::size_t k = 0; k < o.motion.keyframes.size(); ++k) {
    const Keyframe& f = o.motion.keyframes[k];
    const auto field = [&] { return "motion.keyframes[" + std::to_string(k) + "]"; };  // built only for an error
    if (!std::isfinite(f.t) || !f.position.allFinite()) return Error{"keyframe must be finite", "", 0, field()};
    if (!is_rotation(f.rotation)) return Error{"keyframe rotation must be a rotation (orthonormal, determinant 1)", "", 0, field() + ".rotation"};
    if (k > 0 && !(f.t > o.motion.keyframes[k - 1].t)) return Error{"keyframe times must increase", "", 0, field() + ".t"};
  }
  if (!o.motion.velocity.allFinite() || !o.motion.angular_velocity.allFinite())
    return Error{"motion must be finite", "", 0, "motion"};
  return Ok{};
}

Obstacle make_obstacle(const GroundPlane& plane) {
  Obstacle o;
  o.name = plane.name;
  o.shape = PlaneShape{plane.normal.normalized(), plane.offset};
  o.friction = plane.friction;
  o.restitution = plane.restitution;
  return o;
}

// ---- distance queries -----------------------------------------------------------------------

SurfacePoint closest_surface_point(const ObstacleShape& shape, const Vec3& q) {
  struct V {
    const Vec3& q;
    SurfacePoint operator()(const PlaneShape& p) const {
      const Real d = p.normal.dot(q) - p.offset;
      return {d, q - d * p.normal, p.normal};
    }
    SurfacePoint operator()(const BoxShape& b) const {
      const Vec3& e = b.half_extents;
      const Vec3 c = q.cwiseMax(-e).cwiseMin(e);
      if (c != q) {
        const Vec3 diff = q - c;
        const Real d = diff.norm();
        return {d, c, diff / d};
      }
      int k = 0;
      (e - q.cwiseAbs()).minCoeff(&k);
      const Real sign = q[k] < 0 ? -1 : 1;
      SurfacePoint s{-(e[k] - std::abs(q[k])), q, Vec3::Zero()};
      s.point[k] = sign * e[k];
      s.normal[k] = sign;
      return s;
    }
    SurfacePoint operator()(const SphereShape& s) const {
      const Real len = q.norm();
      const Vec3 n = len > 1e-12 ? Vec3(q / len) : Vec3::UnitY();
      return {len - s.radius, s.radius * n, n};
    }
    SurfacePoint operator()(const CapsuleShape& c) const {
      const Vec3 axis_point = c.a + closest_on_segment(q, c.a, c.b) * (c.b - c.a);
      const Vec3 diff = q - axis_point;
      const Real len = diff.norm();
      Vec3 n;
      if (len > 1e-12) {
        n = diff / len;
      } else {  // on the axis: any direction perpendicular to it
        const Vec3 ax = (c.b - c.a).norm() > 0 ? Vec3((c.b - c.a).normalized()) : Vec3::UnitY();
        n = ax.unitOrthogonal();
      }
      return {len - c.radius, axis_point + c.radius * n, n};
    }
    SurfacePoint operator()(const std::shared_ptr<const TriangleMeshShape>& m) const {
      const auto r = m->query(q);
      return {r.distance, r.point, r.normal};
    }
  };
  return std::visit(V{q}, shape);
}

std::optional<ObstacleContact> obstacle_contact(const Obstacle& o, const Pose& now, const Pose& next, const Vec3& x,
                                                const Vec3& v, Real h, Real skin) {
  constexpr Real kTouch = 1e-6;  // m: a point this close is on the surface
  const Vec3 q0 = now.inverse(x);
  const Vec3 q1 = next.inverse(x + h * v);
  const SurfacePoint s0 = closest_surface_point(o.shape, q0);
  std::optional<SurfacePoint> hit;
  if (s0.distance <= kTouch) {
    hit = s0;  // touching or inside: push out to the closest surface point
  } else {
    // Conservative advancement along the relative motion q0 → q1.
    const Vec3 d = q1 - q0;
    const Real len = d.norm();
    Real t = 0;
    SurfacePoint s = s0;
    bool settled = len == 0;  // the advancement reached the end or a touch
    for (int it = 0; it < 64 && len > 0; ++it) {
      t += s.distance / len;
      if (t >= 1) {
        const SurfacePoint s1 = closest_surface_point(o.shape, q1);
        if (s1.distance <= kTouch) hit = s1;
        settled = true;
        break;
      }
      s = closest_surface_point(o.shape, q0 + t * d);
      if (s.distance <= kTouch) {
        hit = s;
        settled = true;
        break;
      }
    }
    // The advancement creeps up on a surface the motion grazes (each iteration closes a share of
    // the gap as small as the normal part of the motion over its length): a node sliding 33 mm
    // along a wall while closing 2.3 mm from 0.64 mm away was still 6 µm short after the 64
    // iterations, reported no contact and ended 1.7 mm inside the wall. Where it ends inside is a
    // contact, at the surface point the advancement had come within microns of.
    if (!settled && closest_surface_point(o.shape, q1).distance <= kTouch) hit = s;
    if (!hit && skin > 0 && s0.distance <= skin) hit = s0;
  }
  if (!hit) return std::nullopt;
  ObstacleContact c;
  const Vec3 target = next.apply(hit->point);
  c.normal = next.rotation * hit->normal;
  c.surface_velocity = (target - now.apply(hit->point)) / h;
  c.landing = c.normal.dot(target - x) / h;
  c.approach = c.normal.dot(c.surface_velocity - v);
  c.depth = c.normal.dot(target - (x + h * v));
  const bool touching = skin > 0 && s0.distance <= skin;
  if (c.depth <= 0 && !touching) return std::nullopt;
  return c;
}

Real surface_sweep(const Pose& now, const Pose& next, const Vec3& center, Real radius) {
  const Real turn = Eigen::AngleAxis<Real>(next.rotation * now.rotation.transpose()).angle();
  return (next.position - now.position).norm() + turn * (now.inverse(center).norm() + radius);
}

Real obstacle_penetration(const Obstacle& o, Real t, const VecX& x) {
  const Pose pose = o.pose_at(t);
  Real depth = 0;
  for (Index i = 0; i < x.size() / 3; ++i) depth = std::max(depth, -closest_surface_point(o.shape, pose.inverse(node(x, i))).distance);
  return depth;
}

}  // namespace toonfem
