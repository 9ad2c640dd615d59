"""The VTK export as ParaView reads it, through VTK 9's own XML readers (Debian's python3-vtk9;
ParaView itself is not packaged): every .vtu parses, holds the tets and the named point and cell
arrays, its points are the simulated nodes; the .pvd lists every frame of every body with its
time (parsed as XML: VTK 9.1's Python wrapping has no collection reader). The appended raw payload
is also checked by hand against the XML's offsets."""
import json
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import read_node_file, run_cli

vtk = pytest.importorskip("vtkmodules.all", reason="python3-vtk9 is not installed (scripts/setup.sh installs it)")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

SCENE = """{
  "name": "vtkcheck", "duration": 0.5, "time_step": 0.0166667,
  "bodies": [
    {"name": "ball", "primitive": {"shape": "sphere", "radius": 0.3, "tets": 320}, "position": [0, 0.5, 0],
     "squash_stretch": {"preset": "classic", "squash_with": ["ground"]}},
    {"name": "box", "primitive": {"shape": "box", "size": [0.4, 0.4, 0.4], "tets": 200}, "position": [1, 0.4, 0]}],
  "obstacles": [{"name": "ground", "type": "plane"}],
  "output": {"fps": 20}
}"""


def appended_arrays(path):
    """Name → bytes of every DataArray, read from the raw appended block by the XML's offsets."""
    data = path.read_bytes()
    head, _, rest = data.partition(b'<AppendedData encoding="raw">')
    block = rest[rest.index(b"_") + 1:]
    out = {}
    for m in re.finditer(rb'<DataArray type="(\w+)"(?: Name="(\w+)")?[^>]*offset="(\d+)"', head):
        offset = int(m.group(3))
        size = int.from_bytes(block[offset:offset + 8], "little")
        out[(m.group(2) or b"Points").decode()] = (m.group(1).decode(), block[offset + 8:offset + 8 + size])
    return out


def test_vtu_and_pvd_are_read_by_vtk(tmp_path):
    scene = tmp_path / "vtkcheck.json"
    scene.write_text(SCENE)
    out = run_cli(scene, tmp_path / "out", "--export", "vtk")
    exports = out / "exports"
    manifest = json.loads((exports / "toonfem.json").read_text())
    frames = manifest["frames"]
    assert frames == 11 and len(manifest["times"]) == frames

    # The collection: one data set per body and frame, with the frame's time.
    root = ET.parse(exports / "vtkcheck.pvd").getroot()
    assert root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    assert len(sets) == 2 * frames
    for i, ds in enumerate(sets):
        f, part = divmod(i, 2)
        assert float(ds.get("timestep")) == pytest.approx(manifest["times"][f], abs=1e-12)
        assert ds.get("part") == str(part) and ds.get("name") == ("ball", "box")[part]
        assert (exports / ds.get("file")).is_file()
    assert manifest["times"][-1] == pytest.approx(0.5, abs=1e-6)

    for name in ("ball", "box"):
        reader = vtk.vtkXMLUnstructuredGridReader()
        reader.SetFileName(str(exports / f"vtk/{name}_{frames - 1:05d}.vtu"))
        reader.Update()
        grid = reader.GetOutput()
        nodes = np.array(read_node_file(out / f"final/{name}.node"))
        assert grid.GetNumberOfPoints() == len(nodes)
        np.testing.assert_allclose(vtk_to_numpy(grid.GetPoints().GetData()), nodes, atol=1e-6)  # Float32
        assert grid.GetNumberOfCells() > 100 and all(grid.GetCellType(c) == vtk.VTK_TETRA for c in range(grid.GetNumberOfCells()))
        pd, cd = grid.GetPointData(), grid.GetCellData()
        assert vtk_to_numpy(pd.GetArray("velocity")).shape == (len(nodes), 3)
        ratio = vtk_to_numpy(cd.GetArray("volume_ratio"))
        assert ratio.shape == (grid.GetNumberOfCells(),) and 0.5 < ratio.min() <= ratio.max() < 1.5
        for array in ("stretch", "squash", "squash_phase"):
            assert cd.GetArray(array) is not None, array
        assert grid.GetFieldData().GetArray("TimeValue").GetValue(0) == pytest.approx(manifest["times"][-1])

        # The payload read by hand: sizes match the counts, points match VTK's.
        arrays = appended_arrays(exports / f"vtk/{name}_{frames - 1:05d}.vtu")
        kind, raw = arrays["Points"]
        assert kind == "Float32" and len(raw) == 12 * len(nodes)
        np.testing.assert_array_equal(np.frombuffer(raw, "<f4").reshape(-1, 3), vtk_to_numpy(grid.GetPoints().GetData()))
        assert len(arrays["connectivity"][1]) == 4 * 4 * grid.GetNumberOfCells()
        assert len(arrays["types"][1]) == grid.GetNumberOfCells()

    # The ball squashed on the ground at some frame: its phase array says so.
    phases = set()
    for f in range(frames):
        reader = vtk.vtkXMLUnstructuredGridReader()
        reader.SetFileName(str(exports / f"vtk/ball_{f:05d}.vtu"))
        reader.Update()
        phases.add(int(vtk_to_numpy(reader.GetOutput().GetCellData().GetArray("squash_phase"))[0]))
    assert phases - {0}, "the ball never left the free phase"
