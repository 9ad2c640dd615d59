#include "toonfem/render/scene_geometry.hpp"

#include <cmath>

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

/// A unit UV sphere (radius 1) as positions = normals, for spheres and capsule caps.
DrawMesh uv_sphere(int rings, int segments, const std::function<Vec3(const Vec3&)>& place) {
  DrawMesh m;
  for (int r = 0; r <= rings; ++r)
    for (int s = 0; s <= segments; ++s) {
      const Real th = M_PI * r / rings, ph = 2 * M_PI * s / segments;
      const Vec3 n(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
      append(m, place(n), n);
    }
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const std::uint32_t a = r * (segments + 1) + s, b = a + segments + 1;
      m.indices.insert(m.indices.end(), {a, a + 1, b, a + 1, b + 1, b});
    }
  return m;
}

}  // namespace

Color palette_color(Index i) {
  static const Color palette[] = {{0.95f, 0.42f, 0.36f}, {0.33f, 0.66f, 0.95f}, {0.98f, 0.78f, 0.25f},
                                  {0.45f, 0.82f, 0.45f}, {0.76f, 0.52f, 0.93f}, {0.98f, 0.58f, 0.75f},
                                  {0.35f, 0.85f, 0.80f}, {0.99f, 0.62f, 0.22f}};
  return palette[static_cast<std::size_t>(i) % (sizeof palette / sizeof palette[0])];
}

DrawMesh body_mesh(const Body& body, const VecX& x) { return from_arrays(body.surface_positions(x), body.surface_triangles()); }

DrawMesh obstacle_mesh(const Obstacle& o, const Pose& pose) {
  struct V {
    const Pose& pose;
    DrawMesh operator()(const PlaneShape& p) const {
      DrawMesh m;
      const Vec3 n = pose.rotation * p.normal, u = n.unitOrthogonal(), v = n.cross(u);
      const Vec3 c = pose.apply(p.offset * p.normal);
      for (int k = 0; k < 4; ++k) append(m, c + 6.0 * (((k & 1) ? 1 : -1) * u + ((k & 2) ? 1 : -1) * v), n);
      m.indices = {0, 1, 3, 0, 3, 2};
      return m;
    }
    DrawMesh operator()(const BoxShape& b) const {
      DrawMesh m;
      for (int axis = 0; axis < 3; ++axis)
        for (int sign : {-1, 1}) {
          Vec3 n = Vec3::Zero();
          n[axis] = sign;
          const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
          const auto base = static_cast<std::uint32_t>(m.positions.size() / 3);
          for (int k = 0; k < 4; ++k) {
            Vec3 q = Vec3::Zero();
            q[axis] = sign * b.half_extents[axis];
            q[a1] = ((k & 1) ? 1 : -1) * b.half_extents[a1];
            q[a2] = ((k & 2) ? 1 : -1) * b.half_extents[a2];
            append(m, pose.apply(q), pose.rotation * n);
          }
          if (sign > 0)
            m.indices.insert(m.indices.end(), {base, base + 1, base + 3, base, base + 3, base + 2});
          else
            m.indices.insert(m.indices.end(), {base, base + 3, base + 1, base, base + 2, base + 3});
        }
      return m;
    }
    DrawMesh operator()(const SphereShape& s) const {
      return uv_sphere(24, 32, [&](const Vec3& n) { return pose.apply(s.radius * n); });
    }
    DrawMesh operator()(const CapsuleShape& c) const {
      // A sphere split at its equator, the halves moved to the two ends (the band between them is
      // the cylinder), oriented along a → b.
      const Vec3 axis = (c.b - c.a).norm() > 0 ? Vec3((c.b - c.a).normalized()) : Vec3::UnitY();
      const Mat3 R = Eigen::Quaternion<Real>::FromTwoVectors(Vec3::UnitY(), axis).toRotationMatrix();
      DrawMesh m = uv_sphere(24, 32, [&](const Vec3& n) {
        const Vec3 end = n.y() >= 0 ? c.b : c.a;
        return pose.apply(end + c.radius * (R * n));
      });
      for (std::size_t i = 0; i < m.normals.size(); i += 3) {
        const Vec3 n = pose.rotation * R * Vec3(m.normals[i], m.normals[i + 1], m.normals[i + 2]);
        m.normals[i] = float(n.x()), m.normals[i + 1] = float(n.y()), m.normals[i + 2] = float(n.z());
      }
      return m;
    }
    DrawMesh operator()(const std::shared_ptr<const TriangleMeshShape>& mesh) const {
      Matrix3X p(3, mesh->vertices().size() / 3);
      for (Index i = 0; i < p.cols(); ++i) p.col(i) = pose.apply(node(mesh->vertices(), i));
      return from_arrays(p, mesh->triangles());
    }
  };
  DrawMesh m = std::visit(V{pose}, o.shape);
  m.color = o.motion.moving() ? Color{0.55f, 0.58f, 0.66f} : Color{0.72f, 0.70f, 0.66f};
  return m;
}

Frame world_frame(const World& world, const Camera& camera) {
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
    DrawMesh m = body_mesh(world.body(b), world.body(b).x);
    m.color = palette_color(b);
    f.meshes.push_back(std::move(m));
  }
  for (Index o = 0; o < static_cast<Index>(world.obstacles().size()); ++o) {
    if (o == ground) continue;
    DrawMesh m = obstacle_mesh(world.obstacles()[o], world.obstacles()[o].pose_at(world.time()));
    m.shadow = !std::holds_alternative<PlaneShape>(world.obstacles()[o].shape);
    f.meshes.push_back(std::move(m));
  }
  return f;
}

}  // namespace toonfem::render
