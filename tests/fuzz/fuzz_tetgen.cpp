// libFuzzer target: TetGen .node + .ele, as one input: the .node text, a line "@ele", the .ele text
// (no TetGen file holds that line). The reader recomputes the boundary, so .face is not read.
#include <cstddef>
#include <cstdint>
#include <string>

#include "toonfem/io/mesh_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string separator = "\n@ele\n";
  const std::size_t at = text.find(separator);
  std::string node = text.substr(0, at), ele = at == std::string::npos ? std::string() : text.substr(at + separator.size());
  auto mesh = toonfem::io::parse_tetgen(std::move(node), std::move(ele), "fuzz");
  if (!mesh) (void)mesh.error().message();
  return 0;
}
