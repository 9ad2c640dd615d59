#include "toonfem/render/scene_geometry.hpp"

#include <cmath>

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
