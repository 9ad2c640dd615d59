// Small geometric queries the collision code is built from: closest points on triangles and
// segments, barycentric coordinates. Ericson, "Real-Time Collision Detection" (2005), ch. 5.
#pragma once

#include "toonfem/math/types.hpp"

namespace toonfem {

/// Which feature of a triangle a closest point lies on (for pseudo-normals).
enum class TriangleFeature { face, edge01, edge12, edge20, vertex0, vertex1, vertex2 };

struct TrianglePoint {
  Vec3 point;            ///< closest point, m
  Vec3 weights;          ///< barycentric coordinates of point (sum 1, each ≥ 0)
  TriangleFeature feature = TriangleFeature::face;
};

/// The point of triangle (a, b, c) closest to p.
TrianglePoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

/// Parameter s in [0, 1] of the point of segment [a, b] closest to p.
Real closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b);

/// Barycentric coordinates of p projected into the plane of (a, b, c) (may be negative).
Vec3 barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

/// Unit normal of the triangle (a, b, c) with counter-clockwise winding (zero if degenerate).
Vec3 triangle_normal(const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace toonfem
