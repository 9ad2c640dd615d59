// libFuzzer target: legacy VTK ASCII unstructured grids.
#include <cstddef>
#include <cstdint>
#include <string>

#include "toonfem/io/mesh_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto mesh = toonfem::io::parse_vtk(std::string(reinterpret_cast<const char*>(data), size), "fuzz.vtk");
  if (!mesh) (void)mesh.error().message();
  return 0;
}
