// libFuzzer target: Gmsh .msh ASCII of version TOONFEM_MSH_VERSION ("2.2" or "4.1", one target
// each): the input follows a $MeshFormat header of that version, so each version's section
// readers get the whole time (an input's own header, as in the seeds, is read as a second section).
#include <cstddef>
#include <cstdint>
#include <string>

#include "toonfem/io/mesh_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string text = "$MeshFormat\n" TOONFEM_MSH_VERSION " 0 8\n$EndMeshFormat\n";
  text.append(reinterpret_cast<const char*>(data), size);
  auto mesh = toonfem::io::parse_msh(std::move(text), "fuzz.msh");
  if (!mesh) (void)mesh.error().message();
  return 0;
}
