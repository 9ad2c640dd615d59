// The file formats behind AnimationExporter (private): each turns sampled frames into the bytes
// of one file; the exporter decides what is sampled and where it is written.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "toonfem/collide/obstacle.hpp"
#include "toonfem/scene/appearance.hpp"
#include "toonfem/scene/scene.hpp"

namespace toonfem::io {

/// Appends the bytes of a value (little-endian on every platform we build for).
template <class T>
void put(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

/// A body as exported: the surface vertices its triangles use, one float position per frame.
struct BodyTrack {
  std::string name;
  Rgb color{};                              ///< sRGB
  std::vector<Index> vertices;              ///< indices into Body::surface_positions(), ascending
  bool tet_boundary = false;                ///< the vertices are tet nodes (no render surface)
  std::vector<Tri> triangles;               ///< over the exported vertices
  std::vector<std::vector<float>> samples;  ///< per frame: 3 floats per exported vertex
};

/// An obstacle as exported: its shape in its own frame and its pose at every frame (one pose
/// when it does not move).
struct ObstacleTrack {
  std::string name;
  Rgb color{};
  ShapeMesh mesh;
  bool moving = false;
  bool double_sided = false;  ///< planes and open meshes: seen from both sides
  std::vector<Pose> poses;
};

struct ExportedScene {
  std::string name;
  int fps = 30;
  CameraSpec camera;
  double aspect = 16.0 / 9;
  nlohmann::json extras;  ///< frame rate and range, for the Blender add-on
};

/// Wavefront OBJ of one frame; with a material name, `mtllib <material>.mtl` and `usemtl`.
std::string obj_text(const std::vector<float>& positions, const std::vector<Tri>& triangles,
                     const std::string& material = {});
/// The MTL file that gives `material` a diffuse colour (linear components, as Blender reads Kd).
std::string mtl_text(const std::string& material, const Rgb& srgb);

/// glTF 2.0 binary: a mesh per body with normals whose frames are morph targets (a STEP weights
/// channel), a material per body and obstacle, obstacles as meshes (moving ones keyframed), the
/// camera, and the extras in scenes[0].extras.toonfem.
std::string glb_file(const ExportedScene& scene, const std::vector<BodyTrack>& bodies,
                     const std::vector<ObstacleTrack>& obstacles);

/// VTK XML unstructured grid of a body's tets, appended raw binary: points, tets, point data
/// velocity, cell data volume_ratio, stretch, squash, squash_phase.
std::string vtu_file(const Body& body, double time);
/// ParaView's collection of the .vtu files: (time, part, name, file) per data set.
struct PvdEntry {
  double time;
  int part;
  std::string name, file;
};
std::string pvd_file(const std::vector<PvdEntry>& entries);

}  // namespace toonfem::io
