#include "toonfem/render/scene_geometry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "toonfem/scene/appearance.hpp"

namespace toonfem::render {
namespace {

void append(DrawMesh& m, const Vec3& p, const Vec3& n) {
  m.positions.insert(m.positions.end(), {float(p.x()), float(p.y()), float(p.z())});
  m.normals.insert(m.normals.end(), {float(n.x()), float(n.y()), float(n.z())});
}

DrawMesh from_arrays(const Matrix3X& p, const std::vector<Tri>& tris) {
  const Matrix3X n = vertex_normals(p, tris);
  DrawMesh m;
  m.positions.reserve(3 * p.cols());
  m.normals.reserve(3 * p.cols());
  for (Index i = 0; i < p.cols(); ++i) append(m, p.col(i), n.col(i));
  m.indices.reserve(3 * tris.size());
  for (const Tri& t : tris) m.indices.insert(m.indices.end(), {std::uint32_t(t[0]), std::uint32_t(t[1]), std::uint32_t(t[2])});
  return m;
}

}  // namespace

Color palette_color(Index i) { return body_color(i); }

DrawMesh body_mesh(const Body& body, const VecX& x) { return from_arrays(body.surface_positions(x), body.surface_triangles()); }

DrawMesh obstacle_mesh(const Obstacle& o, const Pose& pose) {
  const ShapeMesh local = shape_mesh(o.shape);
  DrawMesh m;
  m.positions.reserve(local.positions.size());
  m.normals.reserve(local.normals.size());
  for (std::size_t i = 0; i < local.positions.size(); i += 3)
    append(m, pose.apply(Vec3(local.positions[i], local.positions[i + 1], local.positions[i + 2])),
           pose.rotation * Vec3(local.normals[i], local.normals[i + 1], local.normals[i + 2]));
  m.indices = local.indices;
  m.color = obstacle_color(o.motion.moving());
  return m;
}

Frame world_frame(const World& world, const Camera& camera) { return world_frame(world, camera, RenderStyle{}, 0); }

Frame world_frame(const World& world, const Camera& camera, const RenderStyle& style, Real frame_interval) {
  Frame f;
  f.camera = camera;
  // The ground: the lowest plane whose normal points up.
  Index ground = -1;
  for (Index o = 0; o < static_cast<Index>(world.obstacles().size()); ++o) {
    const Obstacle& ob = world.obstacles()[o];
    const auto* plane = std::get_if<PlaneShape>(&ob.shape);
    if (!plane || ob.motion.moving()) continue;
    const Vec3 n = ob.pose.rotation * plane->normal;
    if (n.y() < 0.9) continue;
    const Real height = ob.pose.apply(plane->offset * plane->normal).y();
    if (ground < 0 || height < f.ground->offset) {
      ground = o;
      f.ground = Ground{n, n.dot(ob.pose.apply(plane->offset * plane->normal))};
    }
  }
  for (Index b = 0; b < world.num_bodies(); ++b) {
    f.meshes.push_back(styled_body_mesh(world, b, style, frame_interval));
    if (style.speed_lines.enabled) {
      const std::vector<SpeedLine> l = body_speed_lines(world.body(b), f.meshes.back(), camera, style.speed_lines);
      f.speed_lines.insert(f.speed_lines.end(), l.begin(), l.end());
    }
  }
  for (Index o = 0; o < static_cast<Index>(world.obstacles().size()); ++o) {
    if (o == ground) continue;
    DrawMesh m = obstacle_mesh(world.obstacles()[o], world.obstacles()[o].pose_at(world.time()));
    m.shadow = !std::holds_alternative<PlaneShape>(world.obstacles()[o].shape);
    f.meshes.push_back(std::move(m));
  }
  return f;
}

Vec3 smear_offset(const Vec3& normal, const Vec3& velocity, Real smear) {
  const Real speed = velocity.norm();
  if (!(smear > 0) || !(speed > 0)) return Vec3::Zero();
  const Real trailing = std::clamp(-normal.dot(velocity) / speed, Real(0), Real(1));
  return -smear * trailing * trailing * (3 - 2 * trailing) * velocity;  // smoothstep(0, 1, trailing)
}

DrawMesh smeared_body_mesh(const Body& body, Real smear) {
  Matrix3X p = body.surface_positions(body.x);
  // The embedding is linear in the nodes (weights summing to 1), so it maps velocities as positions.
  const Matrix3X v = body.surface_positions(body.v);
  const Matrix3X n = vertex_normals(p, body.surface_triangles());
  for (Index i = 0; i < p.cols(); ++i) p.col(i) += smear_offset(n.col(i), v.col(i), smear);
  return from_arrays(p, body.surface_triangles());  // normals of the smeared shape: outlines and shading follow it
}

DrawMesh styled_body_mesh(const World& world, Index b, const RenderStyle& style, Real frame_interval) {
  const Body& body = world.body(b);
  DrawMesh m = style.smear.enabled ? smeared_body_mesh(body, style.smear.amount * frame_interval) : body_mesh(body, body.x);
  m.color = palette_color(b);
  return m;
}

std::vector<SpeedLine> body_speed_lines(const Body& body, const DrawMesh& mesh, const Camera& camera, const SpeedLineStyle& style) {
  std::vector<SpeedLine> lines;
  const Vec3 velocity = body.com_velocity();
  const Real speed = velocity.norm();
  const auto n = static_cast<Index>(mesh.positions.size() / 3);
  if (!(speed >= style.min_speed) || !(speed > 0) || n == 0) return lines;
  // The frame of the strokes: d along the motion, `across` it in the picture.
  const Vec3 d = velocity / speed, c = body.center_of_mass();
  const Vec3 u = d.cross((c - camera.position).normalized());
  if (u.norm() < 0.2) return lines;  // moving (nearly) towards or away from the camera: the strokes would be dots
  const Vec3 across = u.normalized();
  // Every vertex as drawn, in (across, along) coordinates about the centre.
  std::vector<Real> a(n), b(n);
  Real half_width = 0;
  for (Index i = 0; i < n; ++i) {
    const Vec3 p(mesh.positions[3 * i], mesh.positions[3 * i + 1], mesh.positions[3 * i + 2]);
    a[i] = (p - c).dot(across);
    b[i] = (p - c).dot(d);
    half_width = std::max(half_width, std::abs(a[i]));
  }
  const Real rear = *std::min_element(b.begin(), b.end());
  for (int k = 0; k < style.count; ++k) {
    // A fixed irregular pattern (fractional parts of multiples of the golden ratio): strokes evenly
    // spread over 80% of the width, nudged a little, the outer ones shorter.
    const Real h1 = std::fmod(0.3 + 0.618034 * k, 1.0), h2 = std::fmod(0.5 + 0.754878 * k, 1.0);
    const Real t = style.count == 1 ? 0 : -1 + (2 * k + 1 + 0.5 * (h1 - 0.5)) / style.count;
    const Real offset = 0.8 * half_width * t, band = half_width / std::max(style.count, 2);
    // The stroke starts a little behind the rearmost drawn vertex near its line.
    Real back = std::numeric_limits<Real>::infinity();
    for (Index i = 0; i < n; ++i)
      if (std::abs(a[i] - offset) <= band) back = std::min(back, b[i]);
    if (!std::isfinite(back)) back = rear;
    const Real length = style.length * speed * (0.6 + 0.4 * h2) * (1 - 0.3 * t * t);
    SpeedLine l;
    l.head = c + offset * across + (back - 0.12 * half_width) * d;
    l.tail = l.head - length * d;
    l.width = static_cast<float>(style.width);
    l.color = style.color;
    l.opacity = static_cast<float>(style.opacity);
    lines.push_back(l);
  }
  return lines;
}

}  // namespace toonfem::render
