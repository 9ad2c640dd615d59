// Atomic file writes (see atomic_file.hpp). POSIX calls rather than iostreams, so a failure
// reports the real reason (ENOSPC, EFBIG, EACCES, ENOTDIR…) instead of "cannot write".
#include "toonfem/io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>

namespace toonfem::io {
namespace fs = std::filesystem;

std::string os_error(int errno_value) { return std::strerror(errno_value); }

std::string temp_path(const std::string& target) {
  static std::atomic<unsigned long> counter{0};  // unique within the process; the PID across processes
  return target + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
}

bool is_temp_path(const std::string& path) {
  const std::string name = fs::path(path).filename().string();
  const auto at = name.rfind(".tmp");
  if (at == std::string::npos || at == 0) return false;
  // ".tmp", ".tmp<digits>" (earlier versions) or ".tmp-<pid>-<n>".
  for (std::size_t i = at + 4; i < name.size(); ++i)
    if (!(std::isdigit(static_cast<unsigned char>(name[i])) || name[i] == '-')) return false;
  return true;
}

namespace {

Status make_parent(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  if (parent.empty()) return Ok{};
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) return Error{"cannot create folder " + parent.string() + ": " + ec.message(), path};
  return Ok{};
}

/// Writes text to fd, retrying short writes; 0 or the errno of the failure.
int write_all(int fd, std::string_view contents) {
  std::size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n > 0) done += static_cast<std::size_t>(n);
    else if (n < 0 && errno != EINTR) return errno;
  }
  return 0;
}

/// Writes contents to a new file tmp; on failure the partial file is removed.
Status write_new_file(const std::string& tmp, const std::string& contents, const std::string& target) {
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return Error{"cannot write: " + os_error(errno), target};
  int error = write_all(fd, contents);
  if (::close(fd) != 0 && error == 0) error = errno;
  if (error != 0) {
    ::unlink(tmp.c_str());
    return Error{"cannot write: " + os_error(error), target};
  }
  return Ok{};
}

/// The temporaries of a set written so far: removed unless they were all moved into place.
struct Temporaries {
  std::vector<std::string> paths;
  std::size_t moved = 0;
  ~Temporaries() {
    for (std::size_t i = moved; i < paths.size(); ++i) ::unlink(paths[i].c_str());
  }
};

}  // namespace

Status write_files_atomic(const std::vector<FileContents>& files) {
  Temporaries temps;
  for (const FileContents& f : files) {
    if (auto s = make_parent(f.path); !s) return s;
    std::error_code ec;
    if (fs::is_directory(f.path, ec)) return Error{"is a directory", f.path};
    const std::string tmp = temp_path(f.path);
    if (auto s = write_new_file(tmp, f.contents, f.path); !s) return s;
    temps.paths.push_back(tmp);
  }
  for (; temps.moved < files.size(); ++temps.moved)
    if (::rename(temps.paths[temps.moved].c_str(), files[temps.moved].path.c_str()) != 0)
      return Error{"cannot move the finished file into place: " + os_error(errno), files[temps.moved].path};
  return Ok{};
}

Status write_file_atomic(const std::string& path, const std::string& contents) {
  return write_files_atomic({{path, contents}});
}

FileSetWriter::~FileSetWriter() {
  for (std::size_t i = moved_; i < temps_.size(); ++i) ::unlink(temps_[i].c_str());
}

Result<std::size_t> FileSetWriter::add(const std::string& target) {
  if (auto s = make_parent(target); !s) return s.take_error();
  std::error_code ec;
  if (fs::is_directory(target, ec)) return Error{"is a directory", target};
  std::string tmp = temp_path(target);
  if (auto s = write_new_file(tmp, std::string(), target); !s) return s.take_error();
  targets_.push_back(target);
  temps_.push_back(std::move(tmp));
  return targets_.size() - 1;
}

Status FileSetWriter::append(std::size_t file, std::string_view text) {
  const int fd = ::open(temps_[file].c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd < 0) return Error{"cannot write: " + os_error(errno), targets_[file]};
  int error = write_all(fd, text);
  if (::close(fd) != 0 && error == 0) error = errno;
  if (error != 0) return Error{"cannot write: " + os_error(error), targets_[file]};
  return Ok{};
}

Status FileSetWriter::commit() {
  for (; moved_ < temps_.size(); ++moved_)
    if (::rename(temps_[moved_].c_str(), targets_[moved_].c_str()) != 0)
      return Error{"cannot move the finished file into place: " + os_error(errno), targets_[moved_]};
  return Ok{};
}

}  // namespace toonfem::io
