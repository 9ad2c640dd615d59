#include "toonfem/scene/appearance.hpp"

#include <cmath>
#include <functional>

#include "toonfem/mesh/embedding.hpp"

namespace toonfem {
namespace {

void append(ShapeMesh& m, const Vec3& p, const Vec3& n) {
  m.positions.insert(m.positions.end(), {float(p.x()), float(p.y()), float(p.z())});
  m.normals.insert(m.normals.end(), {float(n.x()), float(n.y()), float(n.z())});
}

/// A unit UV sphere whose vertex at direction n goes to place(n). The first and last rings hold
/// one triangle per segment (the other would have two corners at the pole).
ShapeMesh uv_sphere(int rings, int segments, const std::function<Vec3(const Vec3&)>& place) {
  ShapeMesh m;
  for (int r = 0; r <= rings; ++r)
    for (int s = 0; s <= segments; ++s) {
      const Real th = M_PI * r / rings, ph = 2 * M_PI * s / segments;
      const Vec3 n(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
      append(m, place(n), n);
    }
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const std::uint32_t a = r * (segments + 1) + s, b = a + segments + 1;
      if (r > 0) m.indices.insert(m.indices.end(), {a, a + 1, b});
      if (r + 1 < rings) m.indices.insert(m.indices.end(), {a + 1, b + 1, b});
    }
  return m;
}

struct Tessellate {
  ShapeMesh operator()(const PlaneShape& p) const {
    ShapeMesh m;
    const Vec3 u = p.normal.unitOrthogonal(), v = p.normal.cross(u), c = p.offset * p.normal;
    for (int k = 0; k < 4; ++k) append(m, c + 6.0 * (((k & 1) ? 1 : -1) * u + ((k & 2) ? 1 : -1) * v), p.normal);
    m.indices = {0, 1, 3, 0, 3, 2};
    return m;
  }
  ShapeMesh operator()(const BoxShape& b) const {
    ShapeMesh m;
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
          append(m, q, n);
        }
        if (sign > 0)
          m.indices.insert(m.indices.end(), {base, base + 1, base + 3, base, base + 3, base + 2});
        else
          m.indices.insert(m.indices.end(), {base, base + 3, base + 1, base, base + 2, base + 3});
      }
    return m;
  }
  ShapeMesh operator()(const SphereShape& s) const {
    return uv_sphere(24, 32, [&](const Vec3& n) { return Vec3(s.radius * n); });
  }
  ShapeMesh operator()(const CapsuleShape& c) const {
    // A sphere split at its equator, the halves moved to the two ends (the band between them is
    // the cylinder), oriented along a → b.
    const Vec3 axis = (c.b - c.a).norm() > 0 ? Vec3((c.b - c.a).normalized()) : Vec3::UnitY();
    const Mat3 R = Quat::FromTwoVectors(Vec3::UnitY(), axis).toRotationMatrix();
    ShapeMesh m = uv_sphere(24, 32, [&](const Vec3& n) { return Vec3((n.y() >= 0 ? c.b : c.a) + c.radius * (R * n)); });
    for (std::size_t i = 0; i < m.normals.size(); i += 3) {
      const Vec3 n = R * Vec3(m.normals[i], m.normals[i + 1], m.normals[i + 2]);
      m.normals[i] = float(n.x()), m.normals[i + 1] = float(n.y()), m.normals[i + 2] = float(n.z());
    }
    return m;
  }
  ShapeMesh operator()(const std::shared_ptr<const TriangleMeshShape>& mesh) const {
    const Matrix3X p = Eigen::Map<const Matrix3X>(mesh->vertices().data(), 3, mesh->vertices().size() / 3);
    const Matrix3X n = vertex_normals(p, mesh->triangles());
    ShapeMesh m;
    for (Index i = 0; i < p.cols(); ++i) append(m, p.col(i), n.col(i).norm() > 0 ? Vec3(n.col(i)) : Vec3::UnitY());
    for (const Tri& t : mesh->triangles()) m.indices.insert(m.indices.end(), {std::uint32_t(t[0]), std::uint32_t(t[1]), std::uint32_t(t[2])});
    return m;
  }
};

}  // namespace

Rgb body_color(Index i) {
  static const Rgb palette[] = {{0.95f, 0.42f, 0.36f}, {0.33f, 0.66f, 0.95f}, {0.98f, 0.78f, 0.25f},
                                {0.45f, 0.82f, 0.45f}, {0.76f, 0.52f, 0.93f}, {0.98f, 0.58f, 0.75f},
                                {0.35f, 0.85f, 0.80f}, {0.99f, 0.62f, 0.22f}};
  return palette[static_cast<std::size_t>(i) % (sizeof palette / sizeof palette[0])];
}

Rgb obstacle_color(bool moving) { return moving ? Rgb{0.55f, 0.58f, 0.66f} : Rgb{0.72f, 0.70f, 0.66f}; }

Rgb linear_from_srgb(const Rgb& c) {
  Rgb out;
  for (int k = 0; k < 3; ++k)  // the sRGB transfer function, IEC 61966-2-1
    out[k] = c[k] <= 0.04045f ? c[k] / 12.92f : std::pow((c[k] + 0.055f) / 1.055f, 2.4f);
  return out;
}

ShapeMesh shape_mesh(const ObstacleShape& shape) { return std::visit(Tessellate{}, shape); }

}  // namespace toonfem
