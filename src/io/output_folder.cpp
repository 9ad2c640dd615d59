#include "toonfem/io/output_folder.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <functional>
#include <thread>

#include "toonfem/io/atomic_file.hpp"

namespace toonfem::io {
namespace {

namespace fs = std::filesystem;

/// The sub-folders runs write (run_scene, RunOutput, AnimationExporter), and the folder itself.
const char* const kOutputFolders[] = {"", "trace", "final", "frames", "exports", "exports/obj", "exports/vtk"};

bool has_extension(const fs::path& p, std::initializer_list<const char*> exts) {
  for (const char* e : exts)
    if (p.extension() == e) return true;
  return false;
}

/// Removes the regular files of dir/sub that match; stops at the first failure.
Status remove_matching(const fs::path& dir, const std::function<bool(const fs::path&)>& match, int* count = nullptr) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Ok{};
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec) || !match(it->path())) continue;
    if (!fs::remove(it->path(), ec) && ec) return Error{"cannot remove an earlier run's file: " + ec.message(), it->path().string()};
    if (count) ++*count;
  }
  if (ec) return Error{"cannot list the output folder: " + ec.message(), dir.string()};
  return Ok{};
}

/// Everything an earlier run wrote here, stats.json first (see the header).
Status remove_previous_outputs(const fs::path& dir, const std::string& scene) {
  std::error_code ec;
  if (!fs::remove(dir / "stats.json", ec) && ec)
    return Error{"cannot remove the earlier run's stats.json: " + ec.message(), (dir / "stats.json").string()};
  const auto named = [&](std::initializer_list<std::string> names) {
    return [names](const fs::path& p) {
      for (const std::string& n : names)
        if (p.filename() == n) return true;
      return false;
    };
  };
  const auto with = [](std::initializer_list<const char*> exts) {
    return [exts](const fs::path& p) { return has_extension(p, exts); };
  };
  const auto frame = [](const fs::path& p) { return p.extension() == ".png" && p.filename().string().rfind("frame_", 0) == 0; };
  for (const Status& s : {remove_matching(dir, named({scene + ".mp4", "timelapse.png"})),
                          remove_matching(dir / "trace", with({".csv"})), remove_matching(dir / "final", with({".node"})),
                          remove_matching(dir / "frames", frame), remove_matching(dir / "exports", with({".pc2", ".obj", ".glb"})),
                          remove_matching(dir / "exports" / "obj", with({".obj"})),
                          remove_matching(dir / "exports" / "vtk", with({".vtk"}))})
    if (!s) return s;
  return Ok{};
}

/// The PID the holder wrote into the lock file; it writes it just after locking, so wait a moment.
std::string holder_pid(int fd) {
  for (int attempt = 0; attempt < 50; ++attempt) {
    char buf[32] = {};
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    if (n > 0) {
      std::string pid(buf, static_cast<std::size_t>(n));
      while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
      return pid;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return "unknown";
}

/// Locks dir/.toonfem.lock and writes our PID into it; returns the open descriptor.
Result<int> lock(const fs::path& dir) {
  const std::string path = (dir / OutputFolder::kLockName).string();
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return Error{"cannot write into the output folder: " + os_error(errno), dir.string()};
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    const std::string pid = error == EWOULDBLOCK ? holder_pid(fd) : std::string();
    ::close(fd);
    if (error == EWOULDBLOCK)
      return Error{"the output folder is in use by another toonfem run (PID " + pid +
                   "); wait for it to finish or choose another --out", dir.string()};
    return Error{"cannot lock the output folder: " + os_error(error), path};
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    const int error = errno;
    ::close(fd);
    return Error{"cannot write the lock file: " + os_error(error), path};
  }
  return fd;
}

}  // namespace

int sweep_temporaries(const std::string& dir) {
  int count = 0;
  for (const char* sub : kOutputFolders)
    (void)remove_matching(fs::path(dir) / sub, [](const fs::path& p) { return is_temp_path(p.string()); }, &count);
  return count;
}

Result<std::unique_ptr<OutputFolder>> OutputFolder::open(const std::string& dir, const std::string& scene_name) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Error{"cannot create the output folder: " + ec.message(), dir};
  if (!fs::is_directory(dir, ec)) return Error{"the output folder is a file, not a folder", dir};
  auto fd = lock(dir);
  if (!fd) return fd.take_error();
  std::unique_ptr<OutputFolder> folder(new OutputFolder());
  folder->dir_ = dir;
  folder->lock_fd_ = *fd;
  // Under the lock no other run writes here, so every temporary is a killed run's.
  sweep_temporaries(dir);
  if (auto s = remove_previous_outputs(dir, scene_name); !s) return s.take_error();
  return folder;
}

OutputFolder::~OutputFolder() {
  sweep_temporaries(dir_);
  ::close(lock_fd_);  // releases the lock
}

}  // namespace toonfem::io
