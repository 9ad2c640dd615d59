// libFuzzer target: surfaces through assimp and our merging and welding. The first byte picks the
// format assimp is told (OFF, OBJ, PLY, STL, glTF: the formats the docs name), the rest is the file.
// assimp itself is not instrumented: the coverage guides through our code and what assimp returns.
#include <cstddef>
#include <cstdint>
#include <string>

#include "toonfem/io/mesh_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kHints[] = {"off", "obj", "ply", "stl", "gltf"};
  const std::string hint = kHints[data[0] % 5];
  auto s = toonfem::io::parse_surface(std::string(reinterpret_cast<const char*>(data) + 1, size - 1), hint, "fuzz." + hint);
  if (!s) (void)s.error().message();
  return 0;
}
