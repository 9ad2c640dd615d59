// What `toonfem run` renders while a scene runs: the MP4, the PNG frames and the time-lapse still
// (several moments of the run overlaid in one picture, like the paper's Figure 1).
#pragma once

#include <memory>
#include <string>

#include "toonfem/render/gl_context.hpp"
#include "toonfem/render/renderer.hpp"
#include "toonfem/scene/render_style.hpp"
#include "toonfem/render/video_writer.hpp"
#include "toonfem/scene/scene.hpp"

namespace toonfem::render {

struct RunOutputSpec {
  bool video = false;      ///< out_dir/<scene>.mp4
  bool frames = false;     ///< out_dir/frames/frame_<k>.png
  int timelapse = 0;       ///< ≥ 2: out_dir/timelapse.png with that many moments overlaid
  int width = 960, height = 540, fps = 30;
  Camera camera;
  RenderStyle style;       ///< smears and speed lines over the frame interval 1 / fps; off by default
};

RunOutputSpec run_output_spec(const Scene& scene);

class RunOutput {
 public:
  /// total_frames: how many on_frame calls the run will make (for the time-lapse's spacing).
  static Result<std::unique_ptr<RunOutput>> create(const RunOutputSpec& spec, const std::string& out_dir,
                                                   const std::string& scene_name, long total_frames);
  /// Renders frame k of the world.
  Status on_frame(const World& world, long k);
  /// Closes the video and writes the time-lapse still.
  Status finish(const World& world);
  const std::string& video_codec() const;

 private:
  RunOutput() = default;
  RunOutputSpec spec_;
  std::string dir_, name_;
  long total_frames_ = 0;
  std::unique_ptr<HeadlessContext> context_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<VideoWriter> video_;
  std::vector<DrawMesh> ghosts_;  // the time-lapse's moments
  std::vector<SpeedLine> ghost_lines_;
  std::string no_codec_;
};

}  // namespace toonfem::render
