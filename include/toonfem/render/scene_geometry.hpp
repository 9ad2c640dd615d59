// What a World looks like: each body's render surface (embedded, or the tet boundary) with
// per-frame normals, each obstacle tessellated at its current pose, and the ground plane.
#pragma once

#include <vector>

#include "toonfem/render/renderer.hpp"
#include "toonfem/scene/render_style.hpp"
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

/// The world with a style's effects (render_style.hpp), from the bodies' velocities at the frame's
/// time: with smear, each body drawn smeared over amount × frame_interval seconds; with speed
/// lines, body_speed_lines of every body. Without effects it is world_frame(world, camera).
Frame world_frame(const World& world, const Camera& camera, const RenderStyle& style, Real frame_interval);

/// The smear's displacement of a vertex with unit normal n and velocity v over `smear` seconds:
/// −smear · w · v, w = smoothstep(0, 1, −n·v/|v|): 0 on the leading side (n·v ≥ 0, which stays
/// in place), rising to 1 at the trailing pole (n = −v/|v|), moved back by the full smear × v.
Vec3 smear_offset(const Vec3& normal, const Vec3& velocity, Real smear);

/// The body's drawn surface with every vertex moved by smear_offset (its velocity from the
/// body's v, its normal before the smear); normals are the smeared shape's, so the shading,
/// the outline and the shadow follow it. smear = 0: body_mesh(body, body.x).
DrawMesh smeared_body_mesh(const Body& body, Real smear);

/// Body b's mesh in its palette colour, smeared when the style says so.
DrawMesh styled_body_mesh(const World& world, Index b, const RenderStyle& style, Real frame_interval);

/// The speed lines behind a body whose centre of mass moves faster than style.min_speed: `count`
/// strokes across its silhouette as the camera sees it, each starting a little behind the rear of
/// the drawn mesh and reaching back along the motion by up to length × speed. Lengths and
/// spacing vary by a fixed pattern, so a body's lines are the same from frame to frame.
std::vector<SpeedLine> body_speed_lines(const Body& body, const DrawMesh& mesh, const Camera& camera,
                                        const SpeedLineStyle& style);

}  // namespace toonfem::render
