#include "toonfem/io/animation_export.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {
namespace {

namespace fs = std::filesystem;

std::string numbered(const std::string& name, long frame, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "_%05ld%s", frame, ext);
  return name + buf;
}

template <class T>
void put(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

std::string obj_text(const std::vector<float>& p, const std::vector<Tri>& tris) {
  std::string s = "# toonfem\n";
  char line[96];
  for (std::size_t i = 0; i < p.size(); i += 3) {
    std::snprintf(line, sizeof line, "v %.7g %.7g %.7g\n", p[i], p[i + 1], p[i + 2]);
    s += line;
  }
  for (const Tri& t : tris) {
    std::snprintf(line, sizeof line, "f %d %d %d\n", t[0] + 1, t[1] + 1, t[2] + 1);
    s += line;
  }
  return s;
}

/// glTF 2.0 binary: one mesh per body, frames as morph targets, a STEP weights animation.
std::string glb(const std::string& scene, const std::vector<std::vector<float>>* const* samples_of,
                const std::vector<std::string>& names, const std::vector<const std::vector<Tri>*>& tris, int fps) {
  using json = nlohmann::json;
  std::string bin;
  json accessors = json::array(), views = json::array();
  const auto align = [&] {
    while (bin.size() % 4) bin.push_back('\0');
  };
  const auto add_view = [&](const std::string& data, int target) {
    align();
    json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", data.size()}};
    if (target) v["target"] = target;
    bin += data;
    views.push_back(v);
    return static_cast<int>(views.size() - 1);
  };
  const auto add_vec3 = [&](const std::vector<float>& v) {
    std::string data(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
    float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
    for (std::size_t i = 0; i < v.size(); ++i) lo[i % 3] = std::min(lo[i % 3], v[i]), hi[i % 3] = std::max(hi[i % 3], v[i]);
    const int view = add_view(data, 34962);
    accessors.push_back({{"bufferView", view}, {"componentType", 5126}, {"count", v.size() / 3}, {"type", "VEC3"},
                         {"min", {lo[0], lo[1], lo[2]}}, {"max", {hi[0], hi[1], hi[2]}}});
    return static_cast<int>(accessors.size() - 1);
  };
  const auto add_scalars = [&](const std::vector<float>& v, bool minmax) {
    const int view = add_view(std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)), 0);
    json a = {{"bufferView", view}, {"componentType", 5126}, {"count", v.size()}, {"type", "SCALAR"}};
    if (minmax && !v.empty()) a["min"] = {*std::min_element(v.begin(), v.end())}, a["max"] = {*std::max_element(v.begin(), v.end())};
    accessors.push_back(a);
    return static_cast<int>(accessors.size() - 1);
  };
  json nodes = json::array(), meshes = json::array(), channels = json::array(), samplers = json::array();
  int time_accessor = -1;
  for (std::size_t b = 0; b < names.size(); ++b) {
    const auto& frames = *samples_of[b];
    const std::vector<float>& base = frames.front();
    std::string idx;
    for (const Tri& t : *tris[b])
      for (Index v : t) put(idx, static_cast<std::uint32_t>(v));
    const int view = add_view(idx, 34963);
    accessors.push_back({{"bufferView", view}, {"componentType", 5125}, {"count", 3 * tris[b]->size()}, {"type", "SCALAR"}});
    const int indices = static_cast<int>(accessors.size() - 1);
    json prim = {{"attributes", {{"POSITION", add_vec3(base)}}}, {"indices", indices}, {"mode", 4}};
    json targets = json::array();
    for (std::size_t f = 1; f < frames.size(); ++f) {
      std::vector<float> delta(base.size());
      for (std::size_t i = 0; i < base.size(); ++i) delta[i] = frames[f][i] - base[i];
      targets.push_back({{"POSITION", add_vec3(delta)}});
    }
    json mesh = {{"name", names[b]}};
    if (!targets.empty()) {
      prim["targets"] = targets;
      mesh["weights"] = std::vector<float>(targets.size(), 0.0f);
    }
    mesh["primitives"] = json::array({prim});
    meshes.push_back(mesh);
    nodes.push_back({{"name", names[b]}, {"mesh", b}});
    if (frames.size() < 2) continue;
    if (time_accessor < 0) {
      std::vector<float> t(frames.size());
      for (std::size_t f = 0; f < t.size(); ++f) t[f] = static_cast<float>(f) / fps;
      time_accessor = add_scalars(t, true);
    }
    const std::size_t nt = frames.size() - 1;
    std::vector<float> w(frames.size() * nt, 0.0f);
    for (std::size_t f = 1; f < frames.size(); ++f) w[f * nt + (f - 1)] = 1;
    samplers.push_back({{"input", time_accessor}, {"output", add_scalars(w, false)}, {"interpolation", "STEP"}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", b}, {"path", "weights"}}}});
  }
  align();
  std::vector<int> roots(names.size());
  for (std::size_t b = 0; b < roots.size(); ++b) roots[b] = static_cast<int>(b);
  json j = {{"asset", {{"version", "2.0"}, {"generator", "toonfem"}}},
            {"scene", 0},
            {"scenes", json::array({{{"name", scene}, {"nodes", roots}}})},
            {"nodes", nodes},
            {"meshes", meshes},
            {"buffers", json::array({{{"byteLength", bin.size()}}})},
            {"bufferViews", views},
            {"accessors", accessors}};
  if (!channels.empty()) j["animations"] = json::array({{{"name", "simulation"}, {"channels", channels}, {"samplers", samplers}}});
  std::string text = j.dump();
  while (text.size() % 4) text.push_back(' ');
  std::string out;
  put(out, std::uint32_t{0x46546C67});  // "glTF"
  put(out, std::uint32_t{2});
  put(out, static_cast<std::uint32_t>(12 + 8 + text.size() + 8 + bin.size()));
  put(out, static_cast<std::uint32_t>(text.size()));
  put(out, std::uint32_t{0x4E4F534A});  // JSON
  out += text;
  put(out, static_cast<std::uint32_t>(bin.size()));
  put(out, std::uint32_t{0x004E4942});  // BIN
  out += bin;
  return out;
}

}  // namespace

bool AnimationExporter::has(const char* f) const { return std::find(formats_.begin(), formats_.end(), f) != formats_.end(); }

Result<std::unique_ptr<AnimationExporter>> AnimationExporter::create(const World& world, const std::string& out_dir,
                                                                    const std::string& scene_name,
                                                                    std::vector<std::string> formats, int fps) {
  for (const std::string& f : formats)
    if (f != "obj" && f != "pc2" && f != "gltf" && f != "vtk") return Error{"unknown export format '" + f + "'", "", 0, "output.export"};
  if (fps < 1) return Error{"fps must be at least 1", "", 0, "output.fps"};
  std::unique_ptr<AnimationExporter> e(new AnimationExporter());
  e->dir_ = (fs::path(out_dir) / "exports").string();
  e->scene_ = scene_name;
  e->formats_ = std::move(formats);
  e->fps_ = fps;
  for (Index b = 0; b < world.num_bodies(); ++b) e->tracks_.push_back({world.body(b).name(), world.body(b).surface_triangles(), {}});
  return e;
}

Status AnimationExporter::add_frame(const World& world) {
  for (Index b = 0; b < world.num_bodies(); ++b) {
    const Body& body = world.body(b);
    const Matrix3X p = body.surface_positions();
    std::vector<float> sample(p.size());
    for (Index i = 0; i < p.size(); ++i) sample[i] = static_cast<float>(p.data()[i]);
    BodyTrack& track = tracks_[b];
    if (has("obj"))
      if (auto s = write_file_atomic((fs::path(dir_) / "obj" / numbered(track.name, frames_, ".obj")).string(),
                                     obj_text(sample, track.triangles));
          !s)
        return s;
    if (has("vtk"))
      if (auto s = write_vtk(body.rest().mesh, (fs::path(dir_) / "vtk" / numbered(track.name, frames_, ".vtk")).string(), &body.x); !s)
        return s;
    if (has("pc2") || has("gltf")) track.samples.push_back(std::move(sample));
  }
  ++frames_;
  return Ok{};
}

Status AnimationExporter::finish() {
  if (frames_ == 0) return Ok{};
  if (has("pc2"))
    for (const BodyTrack& t : tracks_) {
      // POINTCACHE2: 12-byte signature, version 1, points, start frame, sample rate, samples; floats.
      std::string out("POINTCACHE2\0", 12);
      put(out, std::int32_t{1});
      put(out, static_cast<std::int32_t>(t.samples.front().size() / 3));
      put(out, 0.0f);
      put(out, 1.0f);
      put(out, static_cast<std::int32_t>(t.samples.size()));
      for (const auto& s : t.samples) out.append(reinterpret_cast<const char*>(s.data()), s.size() * sizeof(float));
      if (auto s = write_file_atomic((fs::path(dir_) / (t.name + ".pc2")).string(), out); !s) return s;
      if (auto s = write_file_atomic((fs::path(dir_) / (t.name + "_rest.obj")).string(), obj_text(t.samples.front(), t.triangles)); !s)
        return s;
    }
  if (has("gltf")) {
    std::vector<const std::vector<std::vector<float>>*> samples;
    std::vector<std::string> names;
    std::vector<const std::vector<Tri>*> tris;
    for (const BodyTrack& t : tracks_) {
      samples.push_back(&t.samples);
      names.push_back(t.name);
      tris.push_back(&t.triangles);
    }
    if (auto s = write_file_atomic((fs::path(dir_) / (scene_ + ".glb")).string(), glb(scene_, samples.data(), names, tris, fps_)); !s)
      return s;
  }
  return Ok{};
}

}  // namespace toonfem::io
