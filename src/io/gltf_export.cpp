// glTF 2.0 binary of a run (after the Khronos specification, 2.0.1): every accessor a primitive
// needs (POSITION with bounds, unit NORMAL, indices), frames as morph targets with POSITION and
// NORMAL deltas (so real-time viewers light the deformed body right) driven by a STEP weights
// channel, kinematic obstacles by LINEAR translation and rotation channels sampled at the frame
// times, materials with linear base colours. Checked by the Khronos validator in the tests.
#include <cmath>

#include "export_formats.hpp"
#include "toonfem/mesh/embedding.hpp"

namespace toonfem::io {
namespace {

using json = nlohmann::json;

/// The binary chunk and the bufferViews and accessors that point into it.
struct Buffer {
  std::string bin;
  json views = json::array(), accessors = json::array();

  int view(const void* data, std::size_t bytes, int target) {
    while (bin.size() % 4) bin.push_back('\0');
    json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target) v["target"] = target;
    bin.append(static_cast<const char*>(data), bytes);
    views.push_back(v);
    return static_cast<int>(views.size() - 1);
  }
  /// Float accessor of 1, 3 or 4 components; bounds: min and max (POSITION and times need them).
  int floats(const std::vector<float>& v, int components, int target, bool bounds) {
    static const char* types[] = {"", "SCALAR", "VEC2", "VEC3", "VEC4"};
    json a = {{"bufferView", view(v.data(), v.size() * sizeof(float), target)},
              {"componentType", 5126},
              {"count", v.size() / components},
              {"type", types[components]}};
    if (bounds && !v.empty()) {
      std::vector<float> lo(v.begin(), v.begin() + components), hi = lo;
      for (std::size_t i = 0; i < v.size(); ++i) lo[i % components] = std::min(lo[i % components], v[i]), hi[i % components] = std::max(hi[i % components], v[i]);
      a["min"] = lo, a["max"] = hi;
    }
    accessors.push_back(a);
    return static_cast<int>(accessors.size() - 1);
  }
  int indices(const std::vector<std::uint32_t>& idx) {
    accessors.push_back({{"bufferView", view(idx.data(), idx.size() * 4, 34963)},
                         {"componentType", 5125},
                         {"count", idx.size()},
                         {"type", "SCALAR"}});
    return static_cast<int>(accessors.size() - 1);
  }
};

/// Unit vertex normals of a frame (a vertex of zero-area triangles only gets +Y).
std::vector<float> frame_normals(const std::vector<float>& p, const std::vector<Tri>& tris) {
  Matrix3X x(3, p.size() / 3);
  for (std::size_t i = 0; i < p.size(); ++i) x.data()[i] = p[i];
  const Matrix3X n = vertex_normals(x, tris);
  std::vector<float> out(p.size());
  for (Index i = 0; i < n.cols(); ++i) {
    const Vec3 u = n.col(i).norm() > 0 ? Vec3(n.col(i).normalized()) : Vec3::UnitY();
    for (int k = 0; k < 3; ++k) out[3 * i + k] = static_cast<float>(u[k]);
  }
  return out;
}

std::vector<float> minus(const std::vector<float>& a, const std::vector<float>& b) {
  std::vector<float> d(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) d[i] = a[i] - b[i];
  return d;
}

json material(const std::string& name, const Rgb& srgb, bool double_sided) {
  const Rgb c = linear_from_srgb(srgb);
  json m = {{"name", name},
            {"pbrMetallicRoughness", {{"baseColorFactor", {c[0], c[1], c[2], 1.0f}}, {"metallicFactor", 0.0}, {"roughnessFactor", 0.6}}}};
  if (double_sided) m["doubleSided"] = true;
  return m;
}

/// Unit quaternion [x, y, z, w] of a rotation, on the side of `previous` (so LINEAR channels
/// interpolate the short way).
std::vector<float> quaternion(const Mat3& R, const std::vector<float>* previous = nullptr) {
  Quat q(R);
  q.normalize();
  std::vector<float> out{float(q.x()), float(q.y()), float(q.z()), float(q.w())};
  if (previous && out[0] * (*previous)[0] + out[1] * (*previous)[1] + out[2] * (*previous)[2] + out[3] * (*previous)[3] < 0)
    for (float& c : out) c = -c;
  return out;
}

/// The camera's node rotation: glTF cameras look along −Z with +Y up.
Mat3 look_at(const Vec3& eye, const Vec3& target) {
  const Vec3 f = (target - eye).normalized();
  const Vec3 up = std::abs(f.y()) > 0.999 ? Vec3::UnitZ() : Vec3::UnitY();
  const Vec3 r = f.cross(up).normalized(), u = r.cross(f);
  Mat3 R;
  R << r, u, -f;
  return R;
}

json vec(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

std::string glb_file(const ExportedScene& scene, const std::vector<BodyTrack>& bodies, const std::vector<ObstacleTrack>& obstacles) {
  Buffer buf;
  json nodes = json::array(), meshes = json::array(), materials = json::array(), channels = json::array(),
       samplers = json::array();
  const std::size_t frames = bodies.empty() ? (obstacles.empty() ? 0 : obstacles[0].poses.size()) : bodies[0].samples.size();
  int times = -1;
  if (frames >= 2) {
    std::vector<float> t(frames);
    for (std::size_t f = 0; f < frames; ++f) t[f] = static_cast<float>(static_cast<double>(f) / scene.fps);
    times = buf.floats(t, 1, 0, true);
  }
  const auto add_sampler = [&](int output, const char* interpolation, int node, const char* path) {
    samplers.push_back({{"input", times}, {"output", output}, {"interpolation", interpolation}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", node}, {"path", path}}}});
  };

  for (const BodyTrack& body : bodies) {
    std::vector<std::uint32_t> idx;
    idx.reserve(3 * body.triangles.size());
    for (const Tri& t : body.triangles) idx.insert(idx.end(), {std::uint32_t(t[0]), std::uint32_t(t[1]), std::uint32_t(t[2])});
    const std::vector<float>& base = body.samples.front();
    const std::vector<float> base_normals = frame_normals(base, body.triangles);
    materials.push_back(material(body.name, body.color, false));
    json prim = {{"attributes", {{"POSITION", buf.floats(base, 3, 34962, true)}, {"NORMAL", buf.floats(base_normals, 3, 34962, false)}}},
                 {"indices", buf.indices(idx)},
                 {"material", materials.size() - 1},
                 {"mode", 4}};
    json targets = json::array();
    for (std::size_t f = 1; f < body.samples.size(); ++f)
      targets.push_back({{"POSITION", buf.floats(minus(body.samples[f], base), 3, 34962, true)},
                         {"NORMAL", buf.floats(minus(frame_normals(body.samples[f], body.triangles), base_normals), 3, 34962, false)}});
    json mesh = {{"name", body.name}};
    if (!targets.empty()) {
      prim["targets"] = targets;
      mesh["weights"] = std::vector<float>(targets.size(), 0.0f);
    }
    mesh["primitives"] = json::array({prim});
    meshes.push_back(mesh);
    nodes.push_back({{"name", body.name}, {"mesh", meshes.size() - 1}});
    if (targets.empty()) continue;
    // Frame f shows target f − 1 alone (frame 0 is the base).
    const std::size_t nt = targets.size();
    std::vector<float> w(frames * nt, 0.0f);
    for (std::size_t f = 1; f < frames; ++f) w[f * nt + (f - 1)] = 1;
    add_sampler(buf.floats(w, 1, 0, false), "STEP", static_cast<int>(nodes.size() - 1), "weights");
  }

  for (const ObstacleTrack& o : obstacles) {
    materials.push_back(material(o.name, o.color, o.double_sided));
    json prim = {{"attributes", {{"POSITION", buf.floats(o.mesh.positions, 3, 34962, true)}, {"NORMAL", buf.floats(o.mesh.normals, 3, 34962, false)}}},
                 {"indices", buf.indices(o.mesh.indices)},
                 {"material", materials.size() - 1},
                 {"mode", 4}};
    meshes.push_back({{"name", o.name}, {"primitives", json::array({prim})}});
    const Pose& p0 = o.poses.front();
    nodes.push_back({{"name", o.name}, {"mesh", meshes.size() - 1}, {"translation", vec(p0.position)}, {"rotation", quaternion(p0.rotation)}});
    if (!o.moving || o.poses.size() < 2) continue;
    std::vector<float> translation, rotation;
    std::vector<float> q;
    for (const Pose& p : o.poses) {
      translation.insert(translation.end(), {float(p.position.x()), float(p.position.y()), float(p.position.z())});
      q = quaternion(p.rotation, q.empty() ? nullptr : &q);
      rotation.insert(rotation.end(), q.begin(), q.end());
    }
    const int node = static_cast<int>(nodes.size() - 1);
    add_sampler(buf.floats(translation, 3, 0, false), "LINEAR", node, "translation");
    add_sampler(buf.floats(rotation, 4, 0, false), "LINEAR", node, "rotation");
  }

  const json camera = {{"name", "camera"},
                       {"type", "perspective"},
                       {"perspective", {{"yfov", scene.camera.fov_deg * M_PI / 180}, {"aspectRatio", scene.aspect}, {"znear", 0.05}, {"zfar", 300.0}}}};
  nodes.push_back({{"name", "camera"},
                   {"camera", 0},
                   {"translation", vec(scene.camera.position)},
                   {"rotation", quaternion(look_at(scene.camera.position, scene.camera.target))}});

  while (buf.bin.size() % 4) buf.bin.push_back('\0');
  std::vector<int> roots(nodes.size());
  for (std::size_t n = 0; n < roots.size(); ++n) roots[n] = static_cast<int>(n);
  json j = {{"asset", {{"version", "2.0"}, {"generator", "toonfem"}}},
            {"scene", 0},
            {"scenes", json::array({{{"name", scene.name}, {"nodes", roots}, {"extras", {{"toonfem", scene.extras}}}}})},
            {"nodes", nodes},
            {"meshes", meshes},
            {"materials", materials},
            {"cameras", json::array({camera})},
            {"buffers", json::array({{{"byteLength", buf.bin.size()}}})},
            {"bufferViews", buf.views},
            {"accessors", buf.accessors}};
  if (!channels.empty()) j["animations"] = json::array({{{"name", "simulation"}, {"channels", channels}, {"samplers", samplers}}});
  std::string text = j.dump();
  while (text.size() % 4) text.push_back(' ');
  std::string out;
  put(out, std::uint32_t{0x46546C67});  // "glTF"
  put(out, std::uint32_t{2});
  put(out, static_cast<std::uint32_t>(12 + 8 + text.size() + 8 + buf.bin.size()));
  put(out, static_cast<std::uint32_t>(text.size()));
  put(out, std::uint32_t{0x4E4F534A});  // JSON
  out += text;
  put(out, static_cast<std::uint32_t>(buf.bin.size()));
  put(out, std::uint32_t{0x004E4942});  // BIN
  out += buf.bin;
  return out;
}

}  // namespace toonfem::io
