// VTK XML files for ParaView (VTK's "VTK File Formats", XML section): one UnstructuredGrid (.vtu)
// per body and frame with its data in one appended raw binary block (each array: a UInt64 byte
// count, then the values, little-endian), and a Collection (.pvd) that gives every file its time,
// so ParaView's time is the simulation's, not the file index.
#include <cstdio>

#include "export_formats.hpp"

namespace toonfem::io {
namespace {

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

/// The <DataArray> elements and the appended block they point into.
struct Appended {
  std::string xml, data;
  template <class T>
  void array(const char* type, const char* name, int components, const std::vector<T>& values, const char* extra = "") {
    char head[256];
    std::snprintf(head, sizeof head, "<DataArray type=\"%s\"%s%s%s NumberOfComponents=\"%d\"%s format=\"appended\" offset=\"%zu\"/>\n",
                  type, name[0] ? " Name=\"" : "", name, name[0] ? "\"" : "", components, extra, data.size());
    xml += head;
    put(data, static_cast<std::uint64_t>(values.size() * sizeof(T)));
    data.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  }
  std::string take_xml() { return std::exchange(xml, {}); }
};

std::vector<float> to_float(const VecX& v) { return std::vector<float>(v.data(), v.data() + v.size()); }

}  // namespace

std::string vtu_file(const Body& body, double time) {
  const RestModel& rest = body.rest();
  const Index n = body.num_nodes(), nt = rest.num_tets();
  Appended a;
  a.array("Float64", "TimeValue", 1, std::vector<double>{time}, " NumberOfTuples=\"1\"");
  const std::string field = a.take_xml();
  a.array("Float32", "velocity", 3, to_float(body.v));
  const std::string point_data = a.take_xml();
  // Per tet: its volume ratio; the body's stretch, squash and squash phase (the trace's columns;
  // phase: the SquashPhase order, 0 free, 1 compress, 2 hold, 3 release).
  std::vector<float> ratio(nt);
  for (Index e = 0; e < nt; ++e) {
    const Tet& t = rest.mesh.tets[e];
    ratio[e] = static_cast<float>(signed_volume(node(body.x, t[0]), node(body.x, t[1]), node(body.x, t[2]), node(body.x, t[3])) / rest.volume[e]);
  }
  const bool free = body.squash_state.phase == SquashPhase::free;
  a.array("Float32", "volume_ratio", 1, ratio);
  a.array("Float32", "stretch", 1, std::vector<float>(nt, static_cast<float>(free ? body.stretch_state.stretch : 1.0)));
  a.array("Float32", "squash", 1, std::vector<float>(nt, static_cast<float>(body.squash_state.current)));
  a.array("UInt8", "squash_phase", 1, std::vector<std::uint8_t>(nt, static_cast<std::uint8_t>(body.squash_state.phase)));
  const std::string cell_data = a.take_xml();
  a.array("Float32", "", 3, to_float(body.x));
  const std::string points = a.take_xml();
  std::vector<std::int32_t> connectivity, offsets;
  connectivity.reserve(4 * nt);
  for (const Tet& t : rest.mesh.tets) connectivity.insert(connectivity.end(), t.begin(), t.end());
  for (Index e = 1; e <= nt; ++e) offsets.push_back(4 * e);
  a.array("Int32", "connectivity", 1, connectivity);
  a.array("Int32", "offsets", 1, offsets);
  a.array("UInt8", "types", 1, std::vector<std::uint8_t>(nt, 10));  // VTK_TETRA
  const std::string cells = a.take_xml();

  std::string s = "<?xml version=\"1.0\"?>\n"
                  "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
                  "<UnstructuredGrid>\n<FieldData>\n" + field + "</FieldData>\n";
  s += "<Piece NumberOfPoints=\"" + std::to_string(n) + "\" NumberOfCells=\"" + std::to_string(nt) + "\">\n";
  s += "<PointData Vectors=\"velocity\">\n" + point_data + "</PointData>\n";
  s += "<CellData Scalars=\"volume_ratio\">\n" + cell_data + "</CellData>\n";
  s += "<Points>\n" + points + "</Points>\n<Cells>\n" + cells + "</Cells>\n</Piece>\n</UnstructuredGrid>\n";
  s += "<AppendedData encoding=\"raw\">\n_" + a.data + "\n</AppendedData>\n</VTKFile>\n";
  return s;
}

std::string pvd_file(const std::vector<PvdEntry>& entries) {
  std::string s = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n";
  char time[32];
  for (const PvdEntry& e : entries) {
    std::snprintf(time, sizeof time, "%.17g", e.time);
    s += "<DataSet timestep=\"" + std::string(time) + "\" group=\"\" part=\"" + std::to_string(e.part) + "\" name=\"" +
         xml_escape(e.name) + "\" file=\"" + xml_escape(e.file) + "\"/>\n";
  }
  return s + "</Collection>\n</VTKFile>\n";
}

}  // namespace toonfem::io
