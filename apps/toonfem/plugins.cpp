// Finding and loading the plugins of plugins.hpp: the executable's own folder first (the build
// tree puts the plugins beside it), then the install layout's plugin folder relative to it. The
// dynamic linker keeps a loaded plugin (dlopen of the same file returns the same handle, and
// nothing calls dlclose), so every lookup after the first is cheap and no state is kept here.
#include "plugins.hpp"

#include <dlfcn.h>

#include <filesystem>
#include <system_error>
#include <vector>

#ifndef TOONFEM_VERSION
#error "TOONFEM_VERSION must be defined (apps/CMakeLists.txt)"
#endif
#ifndef TOONFEM_PLUGIN_RELDIR
#error "TOONFEM_PLUGIN_RELDIR must be defined (apps/CMakeLists.txt)"
#endif

namespace toonfem::app {
namespace {

namespace fs = std::filesystem;

/// The folders a plugin may be in, in the order they are tried.
std::vector<fs::path> plugin_folders() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  const fs::path here = exe.parent_path();
  return {here, (here / TOONFEM_PLUGIN_RELDIR).lexically_normal()};
}

/// dlopen and dlsym of one plugin, checked against this build. `needed_for` says in the error
/// what the plugin does ("rendering video, frames and time-lapse stills").
Result<const void*> load(const std::string& file, const char* entry, const std::string& needed_for) {
  const std::string what = "the plugin " + file + " (needed for " + needed_for + ")";
  std::string tried;
  for (const fs::path& folder : plugin_folders()) {
    const fs::path path = folder / file;
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      tried += (tried.empty() ? "" : ", ") + folder.string();
      continue;
    }
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
      const char* why = ::dlerror();
      return Error{what + " cannot be loaded: " + (why ? why : "unknown reason")};
    }
    using EntryFn = const PluginInfo* (*)();
    auto fn = reinterpret_cast<EntryFn>(::dlsym(handle, entry));
    if (!fn) return Error{what + " at " + path.string() + " has no entry function " + entry};
    const PluginInfo* info = fn();
    const PluginInfo expected;
    if (!info || info->interface_revision != expected.interface_revision || std::string(info->version) != TOONFEM_VERSION ||
        info->scene_size != expected.scene_size || info->world_size != expected.world_size ||
        info->view_args_size != expected.view_args_size || !info->plugin)
      return Error{what + " at " + path.string() + " was built from another version of toonfem (rebuild or reinstall both)"};
    return info->plugin;
  }
  return Error{what + " is not installed: not found in " + (tried.empty() ? std::string("(no folder: /proc/self/exe is unreadable)") : tried)};
}

/// load() as the plugin's interface.
template <class Plugin>
Result<const Plugin*> load_as(const std::string& file, const char* entry, const std::string& needed_for) {
  auto p = load(file, entry, needed_for);
  if (!p) return p.take_error();
  return static_cast<const Plugin*>(*p);
}

}  // namespace

Result<const MesherPlugin*> mesher_plugin() {
  return load_as<MesherPlugin>("libtoonfem_mesher_plugin.so", kMesherPluginEntry, "tetrahedralising surfaces with gmsh");
}

Result<const RenderPlugin*> render_plugin() {
  return load_as<RenderPlugin>("libtoonfem_render_plugin.so", kRenderPluginEntry, "rendering video, frames and time-lapse stills");
}

Result<const ViewerPlugin*> viewer_plugin() {
  return load_as<ViewerPlugin>("libtoonfem_viewer_plugin.so", kViewerPluginEntry, "the interactive viewer");
}

}  // namespace toonfem::app
