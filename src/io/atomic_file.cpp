#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "toonfem/io/mesh_io.hpp"

namespace toonfem::io {

Status write_file_atomic(const std::string& path, const std::string& contents) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path target(path);
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  if (ec) return Error{"cannot create directory: " + ec.message(), path};
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Error{"cannot write file", path};
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) {
      out.close();
      fs::remove(tmp, ec);
      return Error{"writing failed (disk full?)", path};
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    return Error{"cannot rename temporary file into place: " + ec.message(), path};
  }
  return Ok{};
}

}  // namespace toonfem::io
