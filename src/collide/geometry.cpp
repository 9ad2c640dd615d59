#include "toonfem/collide/geometry.hpp"

#include <algorithm>

namespace toonfem {

TrianglePoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Voronoi regions of the vertices, then the edges, then the face (Ericson §5.1.5).
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const Real d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Vec3(1, 0, 0), TriangleFeature::vertex0};
  const Vec3 bp = p - b;
  const Real d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Vec3(0, 1, 0), TriangleFeature::vertex1};
  const Real vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const Real s = d1 / (d1 - d3);
    return {a + s * ab, Vec3(1 - s, s, 0), TriangleFeature::edge01};
  }
  const Vec3 cp = p - c;
  const Real d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Vec3(0, 0, 1), TriangleFeature::vertex2};
  const Real vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const Real s = d2 / (d2 - d6);
    return {a + s * ac, Vec3(1 - s, 0, s), TriangleFeature::edge20};
  }
  const Real va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const Real s = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b + s * (c - b), Vec3(0, 1 - s, s), TriangleFeature::edge12};
  }
  const Real denom = 1 / (va + vb + vc);
  const Real v = vb * denom, w = vc * denom;
  return {a + v * ab + w * ac, Vec3(1 - v - w, v, w), TriangleFeature::face};
}

Real closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 d = b - a;
  const Real len2 = d.squaredNorm();
  if (len2 <= 0) return 0;
  return std::clamp((p - a).dot(d) / len2, Real(0), Real(1));
}

Vec3 barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 v0 = b - a, v1 = c - a, v2 = p - a;
  const Real d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
  const Real denom = d00 * d11 - d01 * d01;
  if (!(denom > 0)) return Vec3(1, 0, 0);
  const Real v = (d11 * d20 - d01 * d21) / denom;
  const Real w = (d00 * d21 - d01 * d20) / denom;
  return Vec3(1 - v - w, v, w);
}

Vec3 triangle_normal(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const Real len = n.norm();
  return len > 0 ? Vec3(n / len) : Vec3::Zero();
}

}  // namespace toonfem
