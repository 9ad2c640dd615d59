// gmsh remeshing of a discrete surface (classifySurfaces + createGeometry, as in gmsh's tutorial
// t13) followed by a 3D Delaunay mesh; the uniform mesh size h is corrected by (count/target)^(1/3)
// until the tet count is within tolerance.
#include <gmsh.h>

#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <mutex>
#include <numbers>

#include "toonfem/mesher/tetrahedralize.hpp"

namespace toonfem::mesher {
namespace {

std::mutex gmsh_mutex;  // gmsh has one global model; serialise users in this process

struct GmshSession {
  GmshSession() {
    gmsh::initialize(0, nullptr, false);
    gmsh::option::setNumber("General.Terminal", 0);
    gmsh::option::setNumber("General.Verbosity", 1);
  }
  ~GmshSession() { gmsh::finalize(); }
};

/// Splits every triangle into four at its edge midpoints (the surface itself is unchanged).
/// gmsh's reparametrisation of a discrete surface needs enough triangles to classify; on a
/// surface of a handful of triangles (a tetrahedron, a 12-triangle cube) it never returns.
SurfaceMesh subdivide(const SurfaceMesh& s) {
  std::map<std::pair<Index, Index>, Index> midpoint;
  std::vector<Vec3> points(s.vertices.cols());
  for (Index i = 0; i < s.num_vertices(); ++i) points[i] = s.vertices.col(i);
  const auto mid = [&](Index a, Index b) {
    const auto key = std::minmax(a, b);
    auto [it, inserted] = midpoint.try_emplace({key.first, key.second}, static_cast<Index>(points.size()));
    if (inserted) points.push_back(0.5 * (points[a] + points[b]));
    return it->second;
  };
  SurfaceMesh out;
  for (const Tri& t : s.triangles) {
    const Index ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
    out.triangles.push_back({t[0], ab, ca});
    out.triangles.push_back({ab, t[1], bc});
    out.triangles.push_back({ca, bc, t[2]});
    out.triangles.push_back({ab, bc, ca});
  }
  out.vertices.resize(3, points.size());
  for (std::size_t i = 0; i < points.size(); ++i) out.vertices.col(i) = points[i];
  return out;
}

Result<TetMesh> mesh_once(const SurfaceMesh& s, Real h, Real feature_angle_deg) {
  gmsh::clear();
  gmsh::model::add("toonfem");
  const int surf = gmsh::model::addDiscreteEntity(2);
  std::vector<std::size_t> node_tags(s.num_vertices());
  std::vector<double> coords(3 * s.num_vertices());
  for (Index i = 0; i < s.num_vertices(); ++i) {
    node_tags[i] = static_cast<std::size_t>(i) + 1;
    for (int c = 0; c < 3; ++c) coords[3 * i + c] = s.vertices(c, i);
  }
  gmsh::model::mesh::addNodes(2, surf, node_tags, coords);
  std::vector<std::size_t> tri_tags(s.triangles.size()), tri_nodes(3 * s.triangles.size());
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    tri_tags[t] = t + 1;
    for (int k = 0; k < 3; ++k) tri_nodes[3 * t + k] = static_cast<std::size_t>(s.triangles[t][k]) + 1;
  }
  gmsh::model::mesh::addElementsByType(surf, 2, tri_tags, tri_nodes);
  gmsh::model::mesh::removeDuplicateNodes();
  gmsh::model::mesh::classifySurfaces(feature_angle_deg * std::numbers::pi / 180.0, true, true, std::numbers::pi);
  gmsh::model::mesh::createGeometry();
  gmsh::vectorpair surfaces;
  gmsh::model::getEntities(surfaces, 2);
  std::vector<int> tags;
  for (const auto& [dim, tag] : surfaces) tags.push_back(tag);
  const int loop = gmsh::model::geo::addSurfaceLoop(tags);
  gmsh::model::geo::addVolume({loop});
  gmsh::model::geo::synchronize();
  gmsh::option::setNumber("Mesh.MeshSizeMin", h * 0.5);
  gmsh::option::setNumber("Mesh.MeshSizeMax", h);
  gmsh::option::setNumber("Mesh.MeshSizeFromCurvature", 0);
  gmsh::option::setNumber("Mesh.MeshSizeExtendFromBoundary", 1);
  gmsh::option::setNumber("Mesh.Algorithm3D", 1);
  gmsh::option::setNumber("Mesh.Optimize", 1);
  gmsh::model::mesh::generate(3);

  std::vector<std::size_t> elem_tags, elem_nodes, all_tags;
  gmsh::model::mesh::getElementsByType(4, elem_tags, elem_nodes);
  if (elem_tags.empty()) return Error{"gmsh produced no tetrahedra (is the surface closed and free of self-intersections?)"};
  std::vector<double> all_coords, param;
  gmsh::model::mesh::getNodes(all_tags, all_coords, param, -1, -1, true, false);
  std::size_t max_tag = 0;
  for (std::size_t t : all_tags) max_tag = std::max(max_tag, t);
  std::vector<Index> index(max_tag + 1, -1);
  Matrix3X nodes(3, all_tags.size());
  for (std::size_t i = 0; i < all_tags.size(); ++i) {
    index[all_tags[i]] = static_cast<Index>(i);
    nodes.col(i) = Vec3(all_coords[3 * i], all_coords[3 * i + 1], all_coords[3 * i + 2]);
  }
  std::vector<Tet> tets(elem_tags.size());
  for (std::size_t e = 0; e < elem_tags.size(); ++e)
    for (int k = 0; k < 4; ++k) tets[e][k] = index[elem_nodes[4 * e + k]];
  auto mesh = make_tet_mesh(std::move(nodes), std::move(tets));
  if (!mesh) return mesh;
  return remove_unreferenced_nodes(*mesh);
}

}  // namespace

namespace {

Result<TetMesh> mesh_to_target(const SurfaceMesh& input, const TetrahedralizeOptions& opt, TetrahedralizeReport* report) {
  std::lock_guard lock(gmsh_mutex);
  GmshSession session;
  const Real volume = std::abs(enclosed_volume(input));
  // Delaunay meshes of size h hold about 6√2·V/h³ · 0.7 tets; the loop corrects the estimate.
  Real h = std::cbrt(0.7 * 6 * std::numbers::sqrt2 * volume / opt.target_tets);
  Result<TetMesh> best = Error{"no mesh"};
  Real best_err = 1e300;
  TetrahedralizeReport rep;
  for (int attempt = 1; attempt <= opt.max_attempts; ++attempt) {
    Result<TetMesh> mesh = Error{"gmsh failed"};
    try {
      mesh = mesh_once(input, h, opt.feature_angle_deg);
    } catch (...) {
      std::string last;
      gmsh::logger::getLastError(last);
      return Error{"gmsh failed: " + (last.empty() ? std::string("unknown error") : last)};
    }
    if (!mesh) return mesh;
    const Real count = mesh->num_tets();
    const Real err = std::abs(count / opt.target_tets - 1);
    rep.attempts = attempt;
    if (err < best_err) {
      best_err = err;
      best = std::move(mesh);
      rep.mesh_size = h;
    }
    if (err <= opt.tolerance) break;
    h *= std::cbrt(count / opt.target_tets);
  }
  rep.within_tolerance = best_err <= opt.tolerance;
  if (report) *report = rep;
  return best;
}

// The child's answer on the pipe: 'E' + message, or 'M' + report + nodes + tets (native layout).
template <class T>
void put(std::string& out, const T& v) { out.append(reinterpret_cast<const char*>(&v), sizeof v); }
template <class T>
bool get(const std::string& in, std::size_t& at, T& v) {
  if (at + sizeof v > in.size()) return false;
  std::memcpy(&v, in.data() + at, sizeof v);
  at += sizeof v;
  return true;
}

std::string serialise(const Result<TetMesh>& mesh, const TetrahedralizeReport& rep) {
  std::string out;
  if (!mesh) {
    out = "E" + mesh.error().reason;
    return out;
  }
  out = "M";
  put(out, rep);
  put(out, static_cast<std::int64_t>(mesh->num_nodes()));
  put(out, static_cast<std::int64_t>(mesh->num_tets()));
  out.append(reinterpret_cast<const char*>(mesh->nodes.data()), sizeof(Real) * mesh->nodes.size());
  out.append(reinterpret_cast<const char*>(mesh->tets.data()), sizeof(Tet) * mesh->tets.size());
  return out;
}

Result<TetMesh> deserialise(const std::string& in, TetrahedralizeReport* report) {
  if (in[0] == 'E') return Error{in.substr(1)};
  std::size_t at = 1;
  TetrahedralizeReport rep;
  std::int64_t nodes = 0, tets = 0;
  if (in[0] != 'M' || !get(in, at, rep) || !get(in, at, nodes) || !get(in, at, tets) ||
      in.size() != at + sizeof(Real) * 3 * nodes + sizeof(Tet) * tets)
    return Error{"the gmsh process returned a truncated mesh"};
  Matrix3X X(3, nodes);
  std::memcpy(X.data(), in.data() + at, sizeof(Real) * 3 * nodes);
  std::vector<Tet> t(tets);
  std::memcpy(t.data(), in.data() + at + sizeof(Real) * 3 * nodes, sizeof(Tet) * tets);
  if (report) *report = rep;
  return make_tet_mesh(std::move(X), std::move(t));
}

/// The child: dies with the parent, meshes, writes its answer on the pipe and exits.
[[noreturn]] void run_child(const SurfaceMesh& input, const TetrahedralizeOptions& opt, int out, pid_t parent) {
  ::setpgid(0, 0);  // a group of its own: a Ctrl-C reaches the parent, which stops the group
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) ::_exit(1);  // the parent died before prctl took effect
  TetrahedralizeReport rep;
  Result<TetMesh> mesh = Error{"gmsh failed"};
  try {
    mesh = mesh_to_target(input, opt, &rep);
  } catch (...) {
    mesh = Error{"gmsh failed with an exception"};
  }
  const std::string bytes = serialise(mesh, rep);
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(out, bytes.data() + done, bytes.size() - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::_exit(0);
}

enum class ChildEnd { finished, timed_out, cancelled };

/// Reads the child's answer until it closes the pipe, the time is up or the caller cancels.
ChildEnd read_child(int in, const TetrahedralizeOptions& opt, std::string& bytes) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(opt.timeout_s);
  for (;;) {
    if (opt.cancelled && opt.cancelled()) return ChildEnd::cancelled;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) return ChildEnd::timed_out;
    pollfd p{in, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::min<long long>(left, 200))) <= 0) continue;  // timeout or EINTR
    char buf[65536];
    const ssize_t n = ::read(in, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return ChildEnd::finished;  // EOF: the child is done
    bytes.append(buf, static_cast<std::size_t>(n));
  }
}

}  // namespace

Result<TetMesh> tetrahedralize_surface(const SurfaceMesh& s, const TetrahedralizeOptions& opt,
                                       TetrahedralizeReport* report) {
  if (s.triangles.empty()) return Error{"the surface has no triangles"};
  if (opt.target_tets < 4) return Error{"target tet count must be at least 4", "", 0, "tets"};
  if (!(opt.timeout_s > 0 && opt.timeout_s <= 86400)) return Error{"the time limit must be in (0, 86400] s", "", 0, "timeout"};
  if (const Index open = open_edge_count(s); open > 0)
    return Error{"the surface is not closed (" + std::to_string(open) +
                 " edges are used by only one triangle); a lattice cage is needed for open surfaces"};
  const Real volume = std::abs(enclosed_volume(s));
  if (!(volume > 0)) return Error{"the surface encloses no volume"};

  // Meshed in a frame where the surface is one unit across, about its centre, then scaled back:
  // gmsh's tolerances are absolute. Unscaled, a box 1e-12 m across asked for 300 tets gave 193, and
  // boxes of 1e-9 to 1e-7 m took 2–4 times as long; scaled, every size from 1e-12 to 1e9 m gives
  // the same 301 tets.
  SurfaceMesh input = s;
  const Vec3 lo = s.vertices.rowwise().minCoeff(), hi = s.vertices.rowwise().maxCoeff();
  const Vec3 centre = 0.5 * (lo + hi);
  const Real extent = (hi - lo).maxCoeff();
  if (!(extent > 0) || !std::isfinite(extent)) return Error{"the surface has no extent"};
  input.vertices = (s.vertices.colwise() - centre) / extent;
  while (input.triangles.size() < 2000) input = subdivide(input);
  const auto to_world = [&](Result<TetMesh> mesh, TetrahedralizeReport* rep) -> Result<TetMesh> {
    if (!mesh) return mesh;
    mesh->nodes = (extent * mesh->nodes).colwise() + centre;
    if (rep) rep->mesh_size *= extent;
    return mesh;
  };

  if (!opt.isolate) return to_world(mesh_to_target(input, opt, report), report);

  // In a child process: gmsh can loop forever or abort on inputs it cannot handle; the parent
  // gives it opt.timeout_s, then kills it, and returns an error instead of hanging or crashing.
  int fds[2];
  if (::pipe(fds) != 0) return Error{"cannot create a pipe for the gmsh process"};
  const pid_t parent = ::getpid();
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return Error{"cannot start the gmsh process"};
  }
  if (child == 0) {
    ::close(fds[0]);
    run_child(input, opt, fds[1], parent);
  }
  ::close(fds[1]);
  // Both sides set the group: whichever runs first, the kill below finds it.
  ::setpgid(child, child);
  std::string bytes;
  const ChildEnd end = read_child(fds[0], opt, bytes);
  ::close(fds[0]);
  if (end != ChildEnd::finished) ::kill(-child, SIGKILL);  // the whole group, should gmsh have forked
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
  }
  if (end == ChildEnd::timed_out) return Error{"gmsh did not finish within " + figure(opt.timeout_s) + " s (stopped)"};
  if (end == ChildEnd::cancelled) return Error{"stopped while gmsh was meshing"};
  if (!WIFEXITED(status) || bytes.empty()) return Error{"gmsh crashed on this surface"};
  return to_world(deserialise(bytes, report), report);
}

}  // namespace toonfem::mesher
