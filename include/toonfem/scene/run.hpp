// Headless runs of a scene: step it for its duration and write the outputs of DESIGN §10
// (stats.json, trace/<body>.csv, final/<body>.node), each file written atomically, into an output
// folder opened as a transaction (io::OutputFolder: locked, swept, stats.json written last).
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "toonfem/io/output_folder.hpp"
#include "toonfem/scene/scene.hpp"

namespace toonfem {

struct RunOptions {
  std::string out_dir;                 ///< default: out/<scene name>
  std::optional<Real> duration;        ///< overrides the scene's, s
  std::optional<SolverKind> solver;    ///< overrides every body's solver
  int threads = 1;                     ///< bodies stepped in parallel (results do not depend on it)
  /// Called every so often with (steps done, steps total); for progress bars.
  std::function<void(long, long)> progress;
  /// Called at every output frame (t = k / output.fps, k = 0, 1, …) with the world and k; the
  /// world is then at t (time(), positions and velocities interpolated linearly between the two
  /// steps around t, obstacles at their pose of t); the renderer hooks in here (toonfem run renders video, PNG frames and the time-lapse still).
  /// An error stops the run and is returned.
  std::function<Status(const World&, long frame)> on_frame;
  /// Writes the exports the scene asks for (output.export) at every output frame.
  bool exports = true;
  /// Told about factorisations that take longer than a second (a large body's first step).
  FactorProgressFn factor_progress;
  /// Called once after the last step, when traces, final nodes and exports are written and before
  /// stats.json: the renderer closes the video and draws the time-lapse still here, so stats.json
  /// is the last file of a run. An error stops the run (no stats.json) and is returned.
  std::function<Status(const World&)> on_finish;
  /// The output folder, when the caller opened (and so locked) out_dir before the run, as
  /// `toonfem run` does to create its video there; otherwise run_scene opens it.
  const io::OutputFolder* folder = nullptr;
};

struct BodyRunStats {
  std::string name;
  Index nodes = 0, tets = 0;
  bool finite = true;
  Real min_volume_ratio = 1, worst_volume_ratio = 1;  ///< current/rest tet volume, at the end / over the run
  Real max_penetration = 0, worst_penetration = 0;    ///< m, at the end / over the run
  Vec3 aabb_min = Vec3::Zero(), aabb_max = Vec3::Zero();
};

struct RunSummary {
  std::string status = "ok";           ///< "ok", or "failed" when the state went non-finite
  std::string message;                 ///< why it failed
  long steps = 0;
  Real time_step = 0;
  double wall_time_s = 0;
  StepProfile mean_profile;            ///< per step
  double diagnostics_ms = 0;           ///< per step: the run's own checks and trace rows (outside the step)
  double mean_iterations = 0;          ///< PCG iterations (split: passes) per step, summed over bodies
  double mean_solves = 0;              ///< linear solves per step, summed over bodies (first solves and contact re-solves)
  long not_converged_steps = 0;        ///< steps with a solve that missed its tolerance and was kept
  long direct_solves = 0;              ///< solves PCG missed, redone by the direct fallback
  long factorizations = 0;             ///< sparse factorisations over the run
  /// Energy checks (every 10 steps) that found a body whose energy grew without an external source
  /// (StepCode::energy_growth), and the first one's message.
  long energy_growth_steps = 0;
  long substepped_steps = 0;           ///< steps in which an island of fast-colliding bodies was sub-stepped
  int max_substeps = 1;                ///< the most sub-steps any island made in one step
  double mean_bodies_asleep = 0;       ///< bodies asleep (not stepped) per step (SleepSettings)
  long all_asleep_steps = 0;           ///< steps in which every body slept
  std::string energy_growth_message;
  /// Warnings for the summary (and stats.json): unconverged solves, direct fallbacks.
  std::vector<std::string> warnings;
  std::vector<BodyRunStats> bodies;
  std::string out_dir;
  long frames = 0;                     ///< output frames (video, exports) produced
  bool failed() const { return status != "ok"; }
};

/// Runs the scene and writes its outputs. Errors are input errors (meshes, output folder, a write
/// that failed with the OS's reason) or io::interrupted_error() after SIGINT/SIGTERM (nothing
/// claimed complete: no stats.json); a simulation failure is a RunSummary with status "failed"
/// (outputs are still written).
Result<RunSummary> run_scene(const Scene& scene, const RunOptions& options, const Tetrahedralizer& tetrahedralize = {});

}  // namespace toonfem
