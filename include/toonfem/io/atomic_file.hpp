// Files written whole or not at all: each through a temporary file beside its target and a
// rename. Temporary names are unique per process and per call (`<target>.tmp-<pid>-<n>`), so two
// runs never write the same temporary, and recognisable (is_temp_path), so an output folder can
// sweep what a killed run left. Errors carry the operating system's own words (errno text).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "toonfem/math/result.hpp"

namespace toonfem::io {

/// A fresh temporary name beside target: `<target>.tmp-<pid>-<counter>`.
std::string temp_path(const std::string& target);
/// True for names temp_path makes, and for the `.tmp` / `.tmp<pid>` names of earlier versions.
bool is_temp_path(const std::string& path);

/// The operating system's text for an errno value ("No space left on device").
std::string os_error(int errno_value);

struct FileContents {
  std::string path;
  std::string contents;
};

/// Writes text to path through a temporary file and a rename; creates parent directories.
Status write_file_atomic(const std::string& path, const std::string& contents);
/// Writes a set of files all or none: every temporary is written before any is renamed, and a
/// failure removes the temporaries and leaves every target as it was. (The renames themselves
/// are checked first: a target that is a directory fails the set before anything moves.)
Status write_files_atomic(const std::vector<FileContents>& files);

/// A set of files written piece by piece over a long task and published together, as
/// write_files_atomic does, without holding their contents: each file grows in a temporary beside
/// its target (opened, appended to and closed again, so a set may hold more files than a process
/// may keep open), and commit() moves them all into place. A set destroyed before commit()
/// removes its temporaries (a run that fails or is stopped leaves none behind).
class FileSetWriter {
 public:
  FileSetWriter() = default;
  FileSetWriter(const FileSetWriter&) = delete;
  FileSetWriter& operator=(const FileSetWriter&) = delete;
  ~FileSetWriter();

  /// Starts a file of the set: its parent folders are created and its temporary made, empty.
  /// Returns its index for append().
  Result<std::size_t> add(const std::string& target);
  /// Appends text to file `file`'s temporary.
  Status append(std::size_t file, std::string_view text);
  /// Moves every temporary to its target (the set is then done; the object only removes what a
  /// failed commit left).
  Status commit();

 private:
  std::vector<std::string> targets_, temps_;
  std::size_t moved_ = 0;
};

}  // namespace toonfem::io
