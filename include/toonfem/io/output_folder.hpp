// The output folder of a run, as a transaction (DESIGN §10: "a lock file and stats.json written
// last in the output folder"):
// - `DIR/.toonfem.lock` is locked (flock) for the whole run, and holds the run's PID: a second
//   run on DIR is refused, naming that PID. The kernel drops the lock when its holder dies, even
//   by SIGKILL, so a lock is never stale; the file itself stays.
// - temporary files a killed run left (is_temp_path) are swept when the next run opens the folder;
// - what an earlier run wrote is removed, stats.json first — so a killed re-run never shows an old
//   "ok" beside new frames — then traces, final nodes, frames, the scene's video, the time-lapse
//   and exports; files toonfem does not write are left alone;
// - the run writes stats.json last (run_scene), so a stats.json means every output is complete.
#pragma once

#include <memory>
#include <string>

#include "toonfem/math/result.hpp"

namespace toonfem::io {

class OutputFolder {
 public:
  /// Creates dir, takes its lock, sweeps stale temporaries and removes an earlier run's outputs.
  /// Errors: the folder cannot be created or written (the OS's reason), or another run holds it.
  static Result<std::unique_ptr<OutputFolder>> open(const std::string& dir, const std::string& scene_name);
  /// Sweeps temporaries once more (an owner unwound by a signal may have left one), then unlocks.
  ~OutputFolder();
  OutputFolder(const OutputFolder&) = delete;
  OutputFolder& operator=(const OutputFolder&) = delete;

  const std::string& dir() const { return dir_; }
  static constexpr const char* kLockName = ".toonfem.lock";

 private:
  OutputFolder() = default;
  std::string dir_;
  int lock_fd_ = -1;
};

/// Removes the temporary files (is_temp_path) in dir and the sub-folders runs write; returns how many.
int sweep_temporaries(const std::string& dir);

}  // namespace toonfem::io
