// What a World looks like: each body's render surface (embedded, or the tet boundary) with
// per-frame normals, each obstacle tessellated at its current pose, and the ground plane.
#pragma once

#include <vector>

#include "toonfem/render/renderer.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem::render {

/// A cartoon palette; body i gets palette_color(i).
Color palette_color(Index i);

/// The drawable surface of a body at positions x (its render surface if it has one).
DrawMesh body_mesh(const Body& body, const VecX& x);

/// The obstacle tessellated at its pose (planes: a large quad; not drawn for the ground).
DrawMesh obstacle_mesh(const Obstacle& obstacle, const Pose& pose);

/// The whole world: bodies, obstacles, the lowest upward plane as the ground.
Frame world_frame(const World& world, const Camera& camera);

}  // namespace toonfem::render
