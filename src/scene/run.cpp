#include "toonfem/scene/run.hpp"

#include "toonfem/io/animation_export.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "toonfem/io/atomic_file.hpp"
#include "toonfem/io/interrupt.hpp"
#include "toonfem/io/mesh_io.hpp"

namespace toonfem {
namespace {

using json = nlohmann::json;

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

/// JSON has no NaN or infinity: non-finite figures are written as null.
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

std::string stats_json(const RunSummary& s) {
  const StepProfile& p = s.mean_profile;
  json j;
  j["status"] = s.status;
  if (!s.message.empty()) j["message"] = s.message;
  j["steps"] = s.steps;
  j["frames"] = s.frames;
  j["time_step"] = s.time_step;
  j["wall_time_s"] = s.wall_time_s;
  j["diagnostics_ms"] = s.diagnostics_ms;
  j["profile_ms"] = {{"external", p.external_ms},   {"control", p.control_ms}, {"factor", p.factor_ms},
                     {"rotations", p.rotations_ms}, {"forces", p.forces_ms},   {"solve", p.solve_ms},
                     {"collision", p.collision_ms}, {"integrate", p.integrate_ms}, {"total", p.total_ms}};
  // The parts of profile_ms.collision (kept apart so profile_ms stays phases and their sum).
  j["collision_ms"] = {{"refit", p.refit_ms}, {"broad", p.broad_ms}, {"narrow", p.narrow_ms}, {"response", p.response_ms}};
  // Body–body re-solve rounds per step (docs/collision.md, Response).
  j["contact"] = {{"mean_rounds", p.contact_rounds}, {"mean_contact_space_rounds", p.contact_space_rounds}};
  j["solver"] = {{"mean_iterations", s.mean_iterations},
                 {"mean_solves", s.mean_solves},
                 {"not_converged_steps", s.not_converged_steps},
                 {"direct_solves", s.direct_solves},
                 {"energy_growth_steps", s.energy_growth_steps},
                 {"substepped_steps", s.substepped_steps},
                 {"max_substeps", s.max_substeps},
                 {"factorizations", s.factorizations}};
  // Sleeping (SleepSettings): bodies at rest that were not stepped.
  j["sleep"] = {{"mean_bodies_asleep", s.mean_bodies_asleep}, {"all_asleep_steps", s.all_asleep_steps}};
  j["warnings"] = s.warnings;
  j["bodies"] = json::array();
  for (const BodyRunStats& b : s.bodies)
    j["bodies"].push_back({{"name", b.name},
                           {"nodes", b.nodes},
                           {"tets", b.tets},
                           {"finite", b.finite},
                           {"min_volume_ratio", number(b.min_volume_ratio)},
                           {"max_penetration", number(b.max_penetration)},
                           {"final_aabb", json::array({vec(b.aabb_min), vec(b.aabb_max)})},
                           {"worst_volume_ratio", number(b.worst_volume_ratio)},
                           {"worst_penetration", number(b.worst_penetration)}});
  return j.dump(2) + "\n";
}

}  // namespace

Result<RunSummary> run_scene(const Scene& scene_in, const RunOptions& opt, const Tetrahedralizer& tetrahedralize) {
  // A copy of the scene only where the options change it (a 1000-body scene is 0.7 MB).
  std::optional<Scene> edited;
  if (opt.duration || opt.solver) edited.emplace(scene_in);
  const Scene& scene = edited ? *edited : scene_in;
  if (opt.duration) {
    if (auto s = validate_duration(*opt.duration, scene.world.time_step, "--duration"); !s) return s.take_error();
    edited->duration = *opt.duration;
  }
  if (opt.solver)
    for (BodySpec& b : edited->bodies) b.solver.kind = *opt.solver;
  RunSummary summary;
  summary.out_dir = opt.out_dir.empty() ? (std::filesystem::path("out") / scene.name).string() : opt.out_dir;
  // Locked before the world is built: a second run on the folder is refused before it meshes.
  std::unique_ptr<io::OutputFolder> own_folder;
  if (!opt.folder) {
    auto f = io::OutputFolder::open(summary.out_dir, scene.name);
    if (!f) return f.take_error();
    own_folder = std::move(*f);
  }
  auto built = build_world(scene, tetrahedralize, make_thread_pool_executor(opt.threads));
  if (!built) return built.take_error().in_file(scene.source);
  World& world = **built;
  if (opt.factor_progress) world.set_factor_progress(opt.factor_progress);

  summary.time_step = scene.world.time_step;
  const long total_steps = std::max<long>(1, std::lround(scene.duration / scene.world.time_step));
  const Index nb = world.num_bodies();
  summary.bodies.resize(nb);
  // Refits the sphere trees to the placed bodies too, before the first penetration below.
  const std::vector<World::Overlap> overlaps = world.overlaps(1e-3);
  const std::vector<Real> start_penetration = world.penetrations();
  // The traces and final nodes are one set of files, published together at the end. A trace grows
  // in its temporary as the run goes, a few rows at a time: held in memory whole, the traces of a
  // 1000-body pile took 32 KB per body per simulated second.
  namespace fs = std::filesystem;
  const fs::path dir(summary.out_dir);
  io::FileSetWriter files;
  std::vector<std::size_t> trace_file(nb);
  // Rows not yet appended to the trace's temporary: at most kTraceFlushBytes and one row (a row is
  // under 512 bytes), in a buffer reserved once. Each append opens and closes the file, so a
  // body's rows go out a few at a time (1 KB), with 1.5 KB per body held.
  std::vector<std::string> trace_rows(nb);
  constexpr std::size_t kTraceFlushBytes = 1024;
  for (Index b = 0; b < nb; ++b) {
    auto f = files.add((dir / "trace" / (world.body(b).name() + ".csv")).string());
    if (!f) return f.take_error();
    trace_file[b] = *f;
    trace_rows[b].reserve(kTraceFlushBytes + 512);
    trace_rows[b] = "t,com_x,com_y,com_z,vel_x,vel_y,vel_z,ext_x,ext_y,ext_z,kinetic,elastic,stretch,squash,phase\n";
    BodyRunStats& st = summary.bodies[b];
    st.name = world.body(b).name();
    st.nodes = world.body(b).num_nodes();
    st.tets = world.body(b).rest().num_tets();
    st.worst_volume_ratio = world.body(b).min_volume_ratio();
    st.worst_penetration = start_penetration[b];
  }
  // Bodies the scene starts inside each other or inside obstacles: named, and pushed apart at a
  // bounded speed by the contact solver (body_contact.max_separation_speed).
  for (const World::Overlap& o : overlaps) {
    std::ostringstream w;
    w.precision(3);
    w << "body '" << world.body(o.body).name() << "' starts " << o.depth << " m inside "
      << (o.other_body >= 0 ? "body '" : "obstacle '") << o.other << "'; it is pushed out at up to "
      << scene.world.body_contact.max_separation_speed << " m/s (body_contact.max_separation_speed)";
    summary.warnings.push_back(w.str());
  }

  std::unique_ptr<io::AnimationExporter> exporter;
  if (opt.exports && !scene.output.exports.empty()) {
    auto e = io::AnimationExporter::create(world, summary.out_dir, io::export_settings(scene));
    if (!e) return e.take_error().in_file(scene.source);
    exporter = std::move(*e);
  }
  const bool frames_wanted = exporter || opt.on_frame;
  const auto output_frame = [&]() -> Status {
    if (exporter)
      if (auto s = exporter->add_frame(world); !s) return s;
    if (opt.on_frame)
      if (auto s = opt.on_frame(world, summary.frames); !s) return s;
    ++summary.frames;
    return Ok{};
  };
  // Exact frame times: frame k is the world at t = k / fps, interpolated linearly between the two
  // steps around it (positions and velocities; obstacles at their pose of t). Taking the step
  // before it instead made 24 fps from h = 1/60 judder (frames alternately 3 and 2 steps apart).
  const auto frame_time = [&] { return static_cast<Real>(summary.frames) / scene.output.fps; };
  std::vector<VecX> x_before(nb), v_before(nb);
  const auto output_frames_since = [&](Real t0) -> Status {
    const Real t1 = world.time();
    while (frame_time() <= t1 + 1e-9 * std::max<Real>(1, t1)) {
      const Real tk = frame_time();
      const Real alpha = t1 > t0 ? std::clamp((tk - t0) / (t1 - t0), Real(0), Real(1)) : Real(1);
      if (alpha >= 1) {
        if (auto s = output_frame(); !s) return s;
        continue;
      }
      std::vector<VecX> x_after(nb), v_after(nb);
      for (Index b = 0; b < nb; ++b) {
        Body& body = world.body(b);
        x_after[b] = body.x;
        v_after[b] = body.v;
        body.x = x_before[b] + alpha * (x_after[b] - x_before[b]);
        body.v = v_before[b] + alpha * (v_after[b] - v_before[b]);
      }
      world.set_time(tk);
      const Status s = output_frame();
      world.set_time(t1);
      for (Index b = 0; b < nb; ++b) {
        world.body(b).x = std::move(x_after[b]);
        world.body(b).v = std::move(v_after[b]);
      }
      if (!s) return s;
    }
    return Ok{};
  };
  if (frames_wanted)
    if (auto s = output_frame(); !s) return s.take_error();

  const auto start = std::chrono::steady_clock::now();
  StepProfile sum;
  double diagnostics_s = 0;
  for (long step = 0; step < total_steps; ++step) {
    if (io::interrupted()) return io::interrupted_error();
    const Real t_before = world.time();
    if (frames_wanted)
      for (Index b = 0; b < nb; ++b) {
        x_before[b] = world.body(b).x;
        v_before[b] = world.body(b).v;
      }
    const StepStatus status = world.step();
    if (frames_wanted)
      if (auto s = output_frames_since(t_before); !s) return s.take_error();
    sum += world.last_profile();
    ++summary.steps;
    if (status.code == StepCode::not_converged) ++summary.not_converged_steps;
    if (status.code == StepCode::energy_growth) {
      if (summary.energy_growth_steps == 0) summary.energy_growth_message = status.message + " at t = " + std::to_string(world.time()) + " s";
      ++summary.energy_growth_steps;
    }
    summary.direct_solves += world.last_profile().direct_solves;
    summary.factorizations += world.last_profile().factorizations;
    if (world.last_profile().substeps > 1) ++summary.substepped_steps;
    summary.max_substeps = std::max(summary.max_substeps, world.last_profile().substeps);
    if (nb > 0 && world.last_profile().sleeping_bodies == nb) ++summary.all_asleep_steps;
    const auto diagnostics_start = std::chrono::steady_clock::now();
    const std::vector<Real> penetration = world.penetrations_in_contact();
    // Each body's checks and trace row touch only its own stats and trace: in parallel.
    world.executor().parallel_for(nb, [&](Index b) {
      const Body& body = world.body(b);
      BodyRunStats& st = summary.bodies[b];
      st.worst_volume_ratio = std::min(st.worst_volume_ratio, body.min_volume_ratio());
      st.worst_penetration = std::max(st.worst_penetration, penetration[b]);
      const Vec3 c = body.center_of_mass(), v = body.com_velocity(), ext = body.bounds().sizes();
      thread_local std::ostringstream row;
      row.precision(17);  // round trip: the trace is the run's exact record
      row.str("");
      row << world.time() << ',' << c.x() << ',' << c.y() << ',' << c.z() << ',' << v.x() << ',' << v.y() << ',' << v.z()
          << ',' << ext.x() << ',' << ext.y() << ',' << ext.z() << ',' << body.kinetic_energy() << ',' << body.elastic_energy()
          << ',' << (body.squash_state.phase == SquashPhase::free ? body.stretch_state.stretch : 1.0) << ','
          << body.squash_state.current << ',' << to_string(body.squash_state.phase) << '\n';
      trace_rows[b] += row.view();
    });
    for (Index b = 0; b < nb; ++b)
      if (trace_rows[b].size() >= kTraceFlushBytes) {
        if (auto s = files.append(trace_file[b], trace_rows[b]); !s) return s.take_error();
        trace_rows[b].clear();
      }
    diagnostics_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - diagnostics_start).count();
    if (opt.progress && (step % 30 == 0 || step + 1 == total_steps)) opt.progress(step + 1, total_steps);
    if (status.failed()) {
      summary.status = "failed";
      summary.message = status.message;
      summary.bodies[status.body].finite = false;
      break;
    }
  }
  summary.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.mean_profile = sum.scaled(1.0 / std::max<long>(1, summary.steps));
  summary.diagnostics_ms = 1e3 * diagnostics_s / std::max<long>(1, summary.steps);
  summary.mean_iterations = double(sum.iterations) / std::max<long>(1, summary.steps);
  summary.mean_solves = double(sum.solves) / std::max<long>(1, summary.steps);
  summary.mean_bodies_asleep = double(sum.sleeping_bodies) / std::max<long>(1, summary.steps);
  if (summary.not_converged_steps > 0)
    summary.warnings.push_back(std::to_string(summary.not_converged_steps) + " of " + std::to_string(summary.steps) +
                               " steps kept a solve that missed its tolerance (raise solver_settings.max_iterations, or "
                               "allow the direct fallback)");
  if (summary.energy_growth_steps > 0)
    summary.warnings.push_back("energy_growth: " + std::to_string(summary.energy_growth_steps) +
                               " checks found a body whose energy grew without an external source (first: " +
                               summary.energy_growth_message + ")");
  if (summary.direct_solves > 0)
    summary.warnings.push_back(std::to_string(summary.direct_solves) +
                               " solves did not converge by PCG within max_iterations and were solved directly (slow): "
                               "a stiffer material or finer mesh than the solver's settings suit");

  const std::vector<Real> end_penetration = world.penetrations();
  for (Index b = 0; b < nb; ++b) {
    const Body& body = world.body(b);
    BodyRunStats& st = summary.bodies[b];
    st.finite = st.finite && body.finite();
    st.min_volume_ratio = body.min_volume_ratio();
    st.max_penetration = end_penetration[b];
    st.aabb_min = body.bounds().min();
    st.aabb_max = body.bounds().max();
    if (auto s = files.append(trace_file[b], trace_rows[b]); !s) return s.take_error();
    std::string().swap(trace_rows[b]);
    auto f = files.add((dir / "final" / (st.name + ".node")).string());
    if (!f) return f.take_error();
    if (auto s = files.append(*f, io::tetgen_nodes_text(body.x)); !s) return s.take_error();
  }
  if (auto s = files.commit(); !s) return s.take_error();
  if (exporter)
    if (auto s = exporter->finish(); !s) return s.take_error();
  if (opt.on_finish)
    if (auto s = opt.on_finish(world); !s) return s.take_error();
  exporter.reset();
  built->reset();  // the world is done with: its memory is the summary's to reuse
  // Last, and only for a run that was not stopped: its presence says every output is complete.
  if (io::interrupted()) return io::interrupted_error();
  if (auto s = io::write_file_atomic((dir / "stats.json").string(), stats_json(summary)); !s) return s.take_error();
  return summary;
}

}  // namespace toonfem
