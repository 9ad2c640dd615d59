"""Every example scene's glTF export passes the Khronos glTF validator with no error and no
warning. The runs are cut to 0.5 s: the structure of the file does not depend on its length."""
import json
import shutil
import subprocess

import pytest

from conftest import SOURCE_DIR, run_cli

VALIDATOR = SOURCE_DIR / "third_party/gltf-validator"
SCENES = sorted((SOURCE_DIR / "scenes").glob("*.json"))


@pytest.fixture(scope="module")
def validator():
    if not (VALIDATOR / "node_modules/gltf-validator/package.json").is_file() or not shutil.which("node"):
        pytest.skip("the Khronos glTF validator is not installed (scripts/setup.sh installs it from npm into third_party/)")
    return VALIDATOR


@pytest.mark.parametrize("scene", SCENES, ids=[s.stem for s in SCENES])
def test_example_scene_glb_is_valid(scene, tmp_path, validator):
    out = run_cli(scene, tmp_path / scene.stem, "--duration", "0.5", "--export", "gltf")
    glb = next((out / "exports").glob("*.glb"))
    r = subprocess.run(["node", str(SOURCE_DIR / "tests/python/validate_gltf.js"), str(validator), str(glb)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout.strip().splitlines()[-1])
    print(scene.stem, glb.stat().st_size, "bytes:", report["errors"], "errors,", report["warnings"], "warnings,",
          report["infos"], "infos,", report["hints"], "hints")
    assert report["errors"] == 0 and report["warnings"] == 0, "\n".join(report["messages"])
