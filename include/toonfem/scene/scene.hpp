// Scene files (JSON; the schema is DESIGN §10 and docs/scene-format.md). load_scene() checks
// every key: unknown keys and bad values are errors naming the key path, e.g.
// "scenes/drop.json: bodies[0].material.poisson_ratio: Poisson ratio must be in [0, 0.5) (got 0.7)".
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "toonfem/collide/ground_plane.hpp"
#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/fem/material.hpp"
#include "toonfem/mesh/surface_mesh.hpp"
#include "toonfem/solve/solver.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {

struct PrimitiveSpec {
  std::string shape = "sphere";   ///< "sphere" or "box"
  Real radius = 0.5;              ///< sphere, m
  Vec3 size = Vec3::Ones();       ///< box, m
  Index tets = 107;               ///< target element count
};

struct FixedBox {
  Vec3 min = Vec3::Zero(), max = Vec3::Zero();  ///< world coordinates after placement, m
};

struct BodySpec {
  std::string name;
  std::string mesh;                      ///< tet mesh or surface file, resolved against the scene's folder
  Index mesh_tets = 0;                   ///< for a surface file: target tets (0: 1000)
  std::optional<PrimitiveSpec> primitive;
  std::string surface;                   ///< optional render surface (used by the renderer)
  Vec3 position = Vec3::Zero();          ///< m: where the mesh origin goes
  Vec3 rotation_deg = Vec3::Zero();      ///< XYZ Euler angles, degrees
  Real scale = 1.0;                      ///< uniform, about the mesh origin
  Vec3 velocity = Vec3::Zero();          ///< m/s
  Vec3 angular_velocity = Vec3::Zero();  ///< rad/s, about the centre of mass
  Material material;
  SolverSettings solver;
  std::optional<FixedBox> fixed;
  std::optional<SquashStretchSettings> squash_stretch;
  bool squashable = false;  ///< every other squash-and-stretch body squashes on it
};

struct ObstacleSpec {
  Obstacle obstacle;
  bool squashable = false;  ///< every squash-and-stretch body squashes on it
};

struct CameraSpec {
  Vec3 position = Vec3(0, 1.5, 6);
  Vec3 target = Vec3(0, 0.5, 0);
  Real fov_deg = 40;
};

struct OutputSpec {
  bool video = false;
  int fps = 30;
  int width = 960, height = 540;
  bool frames = false;
  int timelapse = 0;                 ///< ≥ 2: a still with this many moments overlaid; 0: none
  std::vector<std::string> exports;  ///< "obj", "pc2", "gltf", "vtk"
};

struct Scene {
  std::string name = "scene";
  std::string source;               ///< the file it came from
  Real duration = 2.0;              ///< s
  WorldSettings world;              ///< gravity, time step
  std::vector<BodySpec> bodies;
  std::vector<ObstacleSpec> obstacles;
  CameraSpec camera;
  OutputSpec output;
};

/// Parses and validates a scene file.
Result<Scene> load_scene(const std::string& path);
/// Parses scene JSON text; base_dir resolves relative mesh paths; name is used in messages.
Result<Scene> parse_scene(const std::string& json_text, const std::string& name, const std::string& base_dir);

/// Turns a surface into tets (the app passes gmsh's; the MIT library has none of its own).
using Tetrahedralizer = std::function<Result<TetMesh>(const SurfaceMesh&, Index target_tets)>;

/// The tet mesh of a body spec: a primitive, a tet mesh file, or a surface tetrahedralised.
Result<TetMesh> body_mesh(const BodySpec& spec, const Tetrahedralizer& tetrahedralize);

/// Builds the world: meshes loaded once per distinct (mesh, scale, material), bodies placed,
/// velocities and fixed nodes set, obstacles added.
Result<std::unique_ptr<World>> build_world(const Scene& scene, const Tetrahedralizer& tetrahedralize = {},
                                           std::unique_ptr<Executor> executor = nullptr);

}  // namespace toonfem
