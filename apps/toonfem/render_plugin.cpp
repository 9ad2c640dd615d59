// libtoonfem_render_plugin.so (plugins.hpp): what `toonfem run` renders (render::RunOutput: the
// MP4, the PNG frames, the time-lapse still), with OpenGL through EGL, libpng and libav*.
#include "plugins.hpp"
#include "toonfem/render/run_output.hpp"

namespace toonfem::app {
namespace {

class RunOutputRenderer final : public RunRenderer {
 public:
  explicit RunOutputRenderer(std::unique_ptr<render::RunOutput> output) : output_(std::move(output)) {}
  Status on_frame(const World& world, long k) override { return output_->on_frame(world, k); }
  Status finish(const World& world) override { return output_->finish(world); }
  std::string video_codec() const override { return output_->video_codec(); }

 private:
  std::unique_ptr<render::RunOutput> output_;
};

class Renderer final : public RenderPlugin {
 public:
  Result<std::unique_ptr<RunRenderer>> create_run_renderer(const Scene& scene, const std::string& out_dir,
                                                           long total_frames) const override {
    auto o = render::RunOutput::create(render::run_output_spec(scene), out_dir, scene.name, total_frames);
    if (!o) return o.take_error();
    return std::unique_ptr<RunRenderer>(std::make_unique<RunOutputRenderer>(std::move(*o)));
  }
};

}  // namespace
}  // namespace toonfem::app

TOONFEM_DEFINE_PLUGIN(toonfem_render_plugin, toonfem::app::Renderer)
