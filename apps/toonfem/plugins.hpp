// The heavy, optional parts of the command line as plugins the tool loads on first use, so that a
// command that does not need them never maps their libraries: `toonfem run --no-render` of a scene
// of primitives needs neither gmsh (and FLTK) nor OpenGL/EGL, libav*, GLFW or Dear ImGui.
//
//   libtoonfem_mesher_plugin.so   surfaces to tets with gmsh (toonfem mesh, scenes naming a surface);
//                                 it links libgmsh, which is GPL (README, Licence)
//   libtoonfem_render_plugin.so   the frames, MP4 and time-lapse still of `toonfem run`
//   libtoonfem_viewer_plugin.so   `toonfem view` (GLFW window, Dear ImGui panels, the renderer)
//
// A plugin is found next to the executable (the build tree) or in the install layout's
// <libdir>/toonfem beside <bindir>; a missing or unloadable plugin is an error naming the plugin,
// what needs it and why it failed. Each plugin exports one C function returning a PluginInfo; the
// tool refuses a plugin of another interface revision or build (a plugin left from another
// checkout would otherwise read the tool's structs with another layout). Plugins link their own
// copies of toonfem::core and toonfem::io; the executable exports its symbols, so the dynamic
// linker binds the plugin's calls into them to the executable's (one interrupt flag, one of each).
#pragma once

#include <memory>
#include <string>

#include "commands.hpp"
#include "toonfem/mesher/tetrahedralize.hpp"
#include "toonfem/scene/scene.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem::app {

/// Bumped whenever a class below, or what it passes, changes.
constexpr int kPluginInterface = 1;

/// Renders a run as it goes: render::RunOutput behind a virtual interface.
class RunRenderer {
 public:
  virtual ~RunRenderer() = default;
  /// Renders output frame k of the world.
  virtual Status on_frame(const World& world, long k) = 0;
  /// Closes the video and writes the time-lapse still.
  virtual Status finish(const World& world) = 0;
  virtual std::string video_codec() const = 0;
};

class MesherPlugin {
 public:
  virtual Result<TetMesh> tetrahedralize(const SurfaceMesh& surface, const mesher::TetrahedralizeOptions& options,
                                         mesher::TetrahedralizeReport* report) const = 0;

 protected:
  ~MesherPlugin() = default;
};

class RenderPlugin {
 public:
  /// What the scene's output asks for (video, frames, time-lapse), into out_dir; total_frames: how
  /// many on_frame calls the run will make.
  virtual Result<std::unique_ptr<RunRenderer>> create_run_renderer(const Scene& scene, const std::string& out_dir,
                                                                   long total_frames) const = 0;

 protected:
  ~RenderPlugin() = default;
};

class ViewerPlugin {
 public:
  /// `toonfem view`; tetrahedralize meshes the surfaces a scene names. Returns the exit code.
  virtual int view(const ViewArgs& args, const Tetrahedralizer& tetrahedralize) const = 0;

 protected:
  ~ViewerPlugin() = default;
};

/// What a plugin's entry function returns. The sizes are a cheap check that plugin and tool were
/// built from the same headers.
struct PluginInfo {
  int interface_revision = kPluginInterface;
  const char* version = "";  ///< the project version the plugin was built as
  std::size_t scene_size = sizeof(Scene), world_size = sizeof(World), view_args_size = sizeof(ViewArgs);
  const void* plugin = nullptr;  ///< a MesherPlugin, RenderPlugin or ViewerPlugin, per entry function
};

/// The entry functions, one per plugin (extern "C", so dlsym finds them by these names):
/// TOONFEM_DEFINE_PLUGIN(toonfem_render_plugin, Renderer) exports one returning this build's
/// PluginInfo for a Renderer made on the first call.
#define TOONFEM_PLUGIN_ENTRY extern "C" __attribute__((visibility("default"))) const toonfem::app::PluginInfo*
#define TOONFEM_DEFINE_PLUGIN(entry, Type)                                                                   \
  TOONFEM_PLUGIN_ENTRY entry() {                                                                             \
    static const Type plugin;                                                                                \
    static const toonfem::app::PluginInfo info{.version = TOONFEM_VERSION, .plugin = &plugin};               \
    return &info;                                                                                            \
  }
constexpr const char* kMesherPluginEntry = "toonfem_mesher_plugin";
constexpr const char* kRenderPluginEntry = "toonfem_render_plugin";
constexpr const char* kViewerPluginEntry = "toonfem_viewer_plugin";

/// Loads (once per process: the dynamic linker keeps it) and returns the plugin, or an error naming
/// the plugin file, what needed it and why it could not be used.
Result<const MesherPlugin*> mesher_plugin();
Result<const RenderPlugin*> render_plugin();
Result<const ViewerPlugin*> viewer_plugin();

}  // namespace toonfem::app
