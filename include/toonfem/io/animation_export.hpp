// The motion of a run in formats other tools read, one sample per output frame (DESIGN §8),
// under out_dir/exports/:
//   obj  — obj/<body>_<frame>.obj (+ obj/<body>.mtl), one OBJ per body and frame;
//   pc2  — <body>.pc2 (Blender's Mesh Cache modifier, "POINTCACHE2") + <body>_rest.obj (+ .mtl),
//          and obstacles/<obstacle>.obj (in the obstacle's own frame; poses in toonfem.json);
//   gltf — <scene>.glb, glTF 2.0 binary: a mesh per body with normals whose morph targets are the
//          frames (a STEP weights channel), a material per body (its render colour), the
//          obstacles as meshes (moving ones keyframed), the camera, and the frame rate and range
//          in scenes[0].extras.toonfem;
//   vtk  — vtk/<body>_<frame>.vtu (VTK XML, appended raw binary: point data velocity, cell data
//          volume_ratio, stretch, squash, squash_phase) and <scene>.pvd with every frame's time.
// Bodies export the vertices their surface's triangles use, in ascending order: a body without a
// render surface exports its tet boundary's nodes only, so OBJ, PC2 and glTF hold the same
// vertices in the same order (Blender's Mesh Cache matches what its OBJ importers keep).
// toonfem.json describes the export (frame rate and range, bodies, colours, obstacles, camera)
// for the Blender add-on. Every file is written through a temporary file and a rename.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/scene/scene.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem::io {

struct BodyTrack;
struct ObstacleTrack;

/// What an export carries besides the motion.
struct ExportSettings {
  std::string scene_name = "scene";
  std::vector<std::string> formats;  ///< any of "obj", "pc2", "gltf", "vtk"
  int fps = 30;                      ///< output frames per second; frame k is at t = k / fps
  CameraSpec camera;
  double aspect = 16.0 / 9;          ///< the camera's width / height
  Real duration = 0;                 ///< s, the scene's (for the manifest)
  Real time_step = 0;                ///< s
};

/// The export settings of a scene: its name, output.export, output.fps, camera and size.
ExportSettings export_settings(const Scene& scene);

/// The names accepted in output.export and --export.
bool is_export_format(const std::string& name);

class AnimationExporter {
 public:
  static Result<std::unique_ptr<AnimationExporter>> create(const World& world, const std::string& out_dir,
                                                           const ExportSettings& settings);
  /// formats: any of "obj", "pc2", "gltf", "vtk"; files go under out_dir/exports/.
  static Result<std::unique_ptr<AnimationExporter>> create(const World& world, const std::string& out_dir,
                                                           const std::string& scene_name, std::vector<std::string> formats,
                                                           int fps);
  ~AnimationExporter();
  /// Samples every body's surface (and tets for VTK) and every obstacle's pose now.
  Status add_frame(const World& world);
  /// Writes what is written at the end (PC2, glTF, the .pvd, toonfem.json).
  Status finish();
  long frames() const { return frames_; }
  /// Body b's exported vertices: indices into its surface_positions(), ascending.
  const std::vector<Index>& exported_vertices(Index b) const;

 private:
  AnimationExporter() = default;
  std::string dir_;
  ExportSettings settings_;
  long frames_ = 0;
  bool has(const char* f) const;
  std::vector<BodyTrack> bodies_;
  std::vector<ObstacleTrack> obstacles_;
  std::vector<double> times_;  // simulated time of each frame, s
};

}  // namespace toonfem::io
