// libFuzzer target: the scene parser (JSON through SAX, every key's rules). Paths resolve against
// a folder that does not exist, so a mesh obstacle is an error, not a read of the machine's files.
#include <cstddef>
#include <cstdint>
#include <string>

#include "toonfem/scene/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto scene = toonfem::parse_scene(text, "fuzz.json", "/nonexistent-toonfem-fuzz");
  if (!scene) (void)scene.error().message();
  return 0;
}
