#include "toonfem/render/run_output.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "toonfem/render/scene_geometry.hpp"

namespace toonfem::render {

RunOutputSpec run_output_spec(const Scene& scene) {
  RunOutputSpec s;
  s.video = scene.output.video;
  s.frames = scene.output.frames;
  s.timelapse = scene.output.timelapse;
  s.width = scene.output.width;
  s.height = scene.output.height;
  s.fps = scene.output.fps;
  s.camera = Camera{scene.camera.position, scene.camera.target, scene.camera.fov_deg};
  s.style = scene.output.style;
  return s;
}

Result<std::unique_ptr<RunOutput>> RunOutput::create(const RunOutputSpec& spec, const std::string& out_dir,
                                                     const std::string& scene_name, long total_frames) {
  std::unique_ptr<RunOutput> o(new RunOutput());
  o->spec_ = spec;
  o->dir_ = out_dir;
  o->name_ = scene_name;
  o->total_frames_ = std::max<long>(1, total_frames);
  auto ctx = HeadlessContext::create();
  if (!ctx) return ctx.take_error();
  o->context_ = std::move(*ctx);
  auto r = Renderer::create(spec.width, spec.height);
  if (!r) return r.take_error();
  o->renderer_ = std::move(*r);
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (spec.frames) std::filesystem::create_directories(std::filesystem::path(out_dir) / "frames", ec);
  if (ec) return Error{"cannot create the output folder: " + ec.message(), out_dir};
  if (spec.video) {
    auto v = VideoWriter::open((std::filesystem::path(out_dir) / (scene_name + ".mp4")).string(), spec.width, spec.height, spec.fps);
    if (!v) return v.take_error();
    o->video_ = std::move(*v);
  }
  return o;
}

const std::string& RunOutput::video_codec() const { return video_ ? video_->codec() : no_codec_; }

Status RunOutput::on_frame(const World& world, long k) {
  if (spec_.timelapse >= 2) {
    // Moments evenly spread over the run: frames round(j (F − 1) / (n − 1)).
    for (int j = 0; j < spec_.timelapse; ++j)
      if (std::lround(static_cast<double>(j) * (total_frames_ - 1) / (spec_.timelapse - 1)) == k) {
        const Frame moment = world_frame(world, spec_.camera, spec_.style, 1.0 / spec_.fps);
        ghosts_.insert(ghosts_.end(), moment.meshes.begin(), moment.meshes.begin() + world.num_bodies());
        ghost_lines_.insert(ghost_lines_.end(), moment.speed_lines.begin(), moment.speed_lines.end());
      }
  }
  if (!spec_.video && !spec_.frames) return Ok{};
  renderer_->render(world_frame(world, spec_.camera, spec_.style, 1.0 / spec_.fps));
  const Image image = renderer_->read_pixels();
  if (video_)
    if (auto s = video_->add(image); !s) return s;
  if (spec_.frames) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05ld.png", k);
    if (auto s = write_png(image, (std::filesystem::path(dir_) / "frames" / name).string()); !s) return s;
  }
  return Ok{};
}

Status RunOutput::finish(const World& world) {
  if (video_)
    if (auto s = video_->close(); !s) return s;
  if (spec_.timelapse >= 2 && !ghosts_.empty()) {
    Frame f = world_frame(world, spec_.camera, spec_.style, 1.0 / spec_.fps);
    f.meshes.erase(f.meshes.begin(), f.meshes.begin() + world.num_bodies());  // the bodies come from the moments
    f.meshes.insert(f.meshes.end(), ghosts_.begin(), ghosts_.end());
    f.speed_lines = ghost_lines_;
    renderer_->render(f);
    if (auto s = write_png(renderer_->read_pixels(), (std::filesystem::path(dir_) / "timelapse.png").string()); !s) return s;
  }
  return Ok{};
}

}  // namespace toonfem::render
