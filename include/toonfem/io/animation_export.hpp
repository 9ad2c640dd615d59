// The motion of a run in formats other tools read, one sample per output frame (DESIGN §8):
//   obj  — exports/obj/<body>_<frame>.obj, one OBJ per body and frame;
//   pc2  — exports/<body>.pc2 (Blender's Mesh Cache modifier, "POINTCACHE2") + exports/<body>_rest.obj;
//   gltf — exports/<scene>.glb, glTF 2.0 binary: a mesh per body whose morph targets are the
//          frames, animated by a step-interpolated weights channel;
//   vtk  — exports/vtk/<body>_<frame>.vtk, the tet mesh (ParaView reads the numbered series).
// Every file is written through a temporary file and a rename.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem::io {

class AnimationExporter {
 public:
  /// formats: any of "obj", "pc2", "gltf", "vtk"; files go under out_dir/exports/.
  static Result<std::unique_ptr<AnimationExporter>> create(const World& world, const std::string& out_dir,
                                                           const std::string& scene_name, std::vector<std::string> formats,
                                                           int fps);
  /// Samples every body's surface (and tets for VTK) now.
  Status add_frame(const World& world);
  /// Writes what is written at the end (PC2, glTF).
  Status finish();
  long frames() const { return frames_; }

 private:
  AnimationExporter() = default;
  std::string dir_, scene_;
  std::vector<std::string> formats_;
  int fps_ = 30;
  long frames_ = 0;
  bool has(const char* f) const;
  struct BodyTrack {
    std::string name;
    std::vector<Tri> triangles;
    std::vector<std::vector<float>> samples;  // per frame: 3 floats per surface vertex
  };
  std::vector<BodyTrack> tracks_;
};

}  // namespace toonfem::io
