// Scene files (JSON; the schema is DESIGN §10 and docs/scene-format.md). load_scene() checks
// every key: unknown keys and bad values are errors naming the key path, e.g.
// "scenes/drop.json: bodies[0].material.poisson_ratio: Poisson ratio must be in [0, 0.5) (got 0.7)".
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "toonfem/collide/ground_plane.hpp"
#include "toonfem/control/squash.hpp"
#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/fem/material.hpp"
#include "toonfem/mesh/surface_mesh.hpp"
#include "toonfem/scene/render_style.hpp"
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

/// A keyed pose of a body's goals: a tet mesh file with the body's node count, or an affine scale.
struct GoalSpec {
  Real time = 0;                 ///< s
  std::string mesh;              ///< resolved against the scene's folder
  std::optional<Vec3> scale;     ///< diag(scale) about the rest centre of mass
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
  SquashTiming squash_timing;            ///< squash_stretch's compress_time, hold_time, release_time (s)
  bool squashable = false;  ///< every other squash-and-stretch body squashes on it
  std::vector<GoalSpec> goals;           ///< keyed poses (control/goal_shapes.hpp); empty: none
  Real goal_strength = 1;                ///< in [0, 1]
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
  RenderStyle style;                 ///< `style`: smears and speed lines (render_style.hpp), off by default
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

/// Sanity bounds on scene values (docs/scene-format.md, "Limits"): a typo such as 1e300 is an
/// error naming the key before anything runs, instead of a run whose state overflows.
inline constexpr Real kMaxSceneNumber = 1e15;    ///< |any number| in a scene
inline constexpr Real kMaxCoordinate = 1e5;      ///< m: each coordinate of positions, centres, ends, targets, boxes
inline constexpr Real kMaxSpeed = 1e4;           ///< m/s: |velocity| of a body or a moving obstacle
inline constexpr Real kMaxAngularSpeed = 1e4;    ///< rad/s
inline constexpr Real kMaxAcceleration = 1e4;    ///< m/s²: |gravity|
inline constexpr Real kMinSize = 1e-6, kMaxSize = 1e4;  ///< m: radii and box sizes; also the range of `scale`
inline constexpr Real kMaxYoungModulus = 1e13;   ///< Pa (diamond: 1.2e12)
inline constexpr Real kMaxDensity = 1e5;         ///< kg/m³ (osmium: 2.3e4)
/// kg/m³ (air: 1.2; aerogel: 1–2): below it the mass matrix vanishes against the stiffness and the
/// step's system cannot be factored (1e-12 kg/m³ failed as "not positive definite").
inline constexpr Real kMinDensity = 1e-2;
inline constexpr Real kMaxDamping = 1e4;         ///< 1/s (mass) and s (stiffness)
inline constexpr long kMaxSteps = 100'000'000;   ///< duration / time_step
inline constexpr std::size_t kMaxNameLength = 64;

/// Names of the scene, bodies and obstacles become file and folder names: 1 to 64 characters
/// of letters, digits, '_', '-' and '.', not starting with '.' (so no ".", "..", hidden files or
/// path separators). The error quotes at most a short excerpt of the name.
Status validate_name(const std::string& name);
/// The run's length: positive, finite and at most kMaxSteps steps of time_step. `field` names
/// where it came from ("duration", or "--duration" for the command line's override).
Status validate_duration(Real duration, Real time_step, const std::string& field = "duration");
/// A short, printable excerpt of user text for messages: at most `max` characters, control
/// characters replaced, with the full length said when it was cut.
std::string excerpt(std::string_view text, std::size_t max = 40);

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

/// Carries a world's state over to one rebuilt from (a changed copy of) its scene: the clock, and
/// for every body of the same name and node count its positions, velocities, user forces, drag,
/// control strain and squash-and-stretch settings and state; element rotations are restarted from
/// each body's shape-matching rotation. The viewer's "apply material" uses it.
void transfer_state(const World& from, World& to);

}  // namespace toonfem
