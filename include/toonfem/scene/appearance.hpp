// How a scene looks outside the simulation: the bodies' colours and the obstacles' triangles.
// The renderer draws them and the exports (glTF materials and meshes, the Blender add-on's
// manifest) carry them, so a body is the same colour in a toonfem video and in Blender.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "toonfem/collide/obstacle.hpp"

namespace toonfem {

/// A display colour, sRGB components in [0, 1].
using Rgb = std::array<float, 3>;

/// Body i's colour: a cartoon palette by the body's order in the scene (it repeats after 8).
Rgb body_color(Index i);
/// An obstacle's colour: stone grey, bluish when it moves.
Rgb obstacle_color(bool moving);
/// sRGB → linear components (glTF's baseColorFactor and Blender's material colours are linear).
Rgb linear_from_srgb(const Rgb& srgb);

/// Triangles in the shape's own frame (place them with the obstacle's pose).
struct ShapeMesh {
  std::vector<float> positions;        ///< 3 per vertex, m
  std::vector<float> normals;          ///< 3 per vertex, unit
  std::vector<std::uint32_t> indices;  ///< 3 per triangle, counter-clockwise seen from outside
};

/// Planes: a 12 m square about the point of the plane nearest the origin; spheres and capsules:
/// 24 × 32 UV spheres (no degenerate triangles at the poles); boxes: 4 vertices per face, so
/// faces stay flat when shaded smooth; meshes: their triangles with area-weighted normals.
ShapeMesh shape_mesh(const ObstacleShape& shape);

}  // namespace toonfem
