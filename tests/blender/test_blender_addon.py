"""The Blender add-on, headless in Debian's Blender: a run with a primitive body (the ball, its
tet boundary exported) and a surface-embedded body (the bunny), imported through the glb and
through OBJ + PC2 with the Mesh Cache modifier, and once through the add-on's run operator. At
the last frame Blender's vertices are the simulation's to 1e-5 m, vertex counts match, the frame
rate and range are the scene's, shading is smooth, colours are the renderer's, the obstacles
(the keyframed pusher where it ended) and the camera are there."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "python"))
from conftest import EXE, SOURCE_DIR, read_node_file, run_cli  # noqa: E402

import toonfem  # noqa: E402

SCENE = HERE / "blender_check.json"
BLENDER = shutil.which("blender")
pytestmark = pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (scripts/setup.sh installs Debian's)")


def blender(tmp_path, *args, name):
    report = tmp_path / f"{name}.json"
    cmd = [BLENDER, "-b", "--factory-startup", "--python-exit-code", "3", "--python", str(HERE / "check_import.py"),
           "--", "--addon", str(SOURCE_DIR / "blender"), "--report", str(report), *args]
    r = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "TOONFEM_EXE": EXE}, timeout=300)
    assert r.returncode == 0 and report.is_file(), f"{' '.join(cmd)}\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return json.loads(report.read_text())


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The CLI's run with every export, and the simulation's final surfaces from the Python module."""
    out = run_cli(SCENE, tmp_path_factory.mktemp("run") / "blender_check", "--export", "obj,pc2,gltf,vtk")
    manifest = json.loads((out / "exports/toonfem.json").read_text())
    world = toonfem.build_world(toonfem.load_scene(str(SCENE)))
    while world.steps < 60:
        assert world.step().ok
    final = {}
    for b, body in enumerate(manifest["bodies"]):
        sim = world.body(body["name"])
        np.testing.assert_allclose(sim.positions, read_node_file(out / f"final/{body['name']}.node"), rtol=0, atol=1e-12)
        final[body["name"]] = sim.surface_positions()[body["vertex_indices"]]
    return out, manifest, final


def check(report, manifest, final):
    assert report["fps"] == 30 and report["fps_base"] == 1.0
    assert (report["frame_start"], report["frame_end"]) == (0, 30) == (manifest["frame_start"], manifest["frame_end"])
    assert report["camera"]
    errors = {}
    for body in manifest["bodies"]:
        got = report["objects"][body["name"]]
        expect = final[body["name"]]
        assert len(got["vertices"]) == len(expect) == body["vertices"]
        errors[body["name"]] = float(np.abs(np.array(got["vertices"]) - expect).max())
        assert errors[body["name"]] < 1e-5, (body["name"], errors[body["name"]])
        assert got["smooth"]
        np.testing.assert_allclose(got["color"][:3], body["color"], atol=1e-3)
        np.testing.assert_allclose(body["color"], toonfem_linear(body["color_srgb"]), atol=1e-5)
    for ob in manifest["obstacles"]:
        assert ob["name"] in report["objects"]
    # The pusher ended at x = −1.4 (its box spans ±0.15 m about it before the turn).
    pusher = np.array(report["objects"]["pusher"]["vertices"])
    assert abs(pusher[:, 0].mean() - (-1.4)) < 1e-4 and abs(pusher[:, 1].mean() - 0.25) < 1e-4
    print("max |Blender − simulation| per body, m:", errors)
    return errors


def toonfem_linear(srgb):
    c = np.asarray(srgb)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def test_ball_has_boundary_vertices_only_and_the_palette_colours(run):
    out, manifest, _ = run
    ball, bunny = manifest["bodies"]
    assert ball["vertex_source"] == "tet_boundary" and bunny["vertex_source"] == "render_surface"
    nodes = len(read_node_file(out / "final/ball.node"))
    assert ball["vertices"] < nodes  # interior nodes left out
    assert ball["color_srgb"] == pytest.approx([0.95, 0.42, 0.36]) and bunny["color_srgb"] == pytest.approx([0.33, 0.66, 0.95])


def test_glb_through_the_addon(run, tmp_path):
    out, manifest, final = run
    report = blender(tmp_path, "--run", str(out), "--method", "glb", name="glb")
    check(report, manifest, final)
    assert report["objects"]["ball"]["shape_keys"] == manifest["frames"]  # basis + one per later frame


def test_obj_and_pc2_through_mesh_cache(run, tmp_path):
    out, manifest, final = run
    report = blender(tmp_path, "--run", str(out / "exports"), "--method", "mesh_cache", name="mesh_cache")
    check(report, manifest, final)
    assert report["objects"]["ball"]["modifiers"] == ["MESH_CACHE"]
    assert report["objects"]["ball"]["base_vertices"] == manifest["bodies"][0]["vertices"]


def test_run_operator_simulates_and_imports(run, tmp_path):
    _, manifest, final = run
    report = blender(tmp_path, "--scene", str(SCENE), "--method", "mesh_cache", name="run_op")
    check(report, manifest, final)
