// libtoonfem_mesher_plugin.so (plugins.hpp): gmsh's tetrahedraliser for the command line. This is
// the one part of the tool that links libgmsh (GPL) and, through it, FLTK and OpenCASCADE.
#include "plugins.hpp"

namespace toonfem::app {
namespace {

class GmshMesher final : public MesherPlugin {
 public:
  Result<TetMesh> tetrahedralize(const SurfaceMesh& surface, const mesher::TetrahedralizeOptions& options,
                                 mesher::TetrahedralizeReport* report) const override {
    return mesher::tetrahedralize_surface(surface, options, report);
  }
};

}  // namespace
}  // namespace toonfem::app

TOONFEM_DEFINE_PLUGIN(toonfem_mesher_plugin, toonfem::app::GmshMesher)
