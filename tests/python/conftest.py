"""Shared helpers of the Python tests: where the toonfem command line and the sources are (CTest
sets TOONFEM_EXE and TOONFEM_SOURCE_DIR; PYTHONPATH names the build's python/ folder)."""
import csv
import os
import subprocess
from pathlib import Path

import pytest

SOURCE_DIR = Path(os.environ.get("TOONFEM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
EXE = os.environ.get("TOONFEM_EXE", str(SOURCE_DIR / "build/release/apps/toonfem"))


def run_cli(scene, out, *args):
    """`toonfem run SCENE --out OUT -q --no-render ARGS…`; fails the test with its output."""
    cmd = [EXE, "run", str(scene), "--out", str(out), "-q", "--no-render", *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stdout}\n{r.stderr}"
    return Path(out)


def read_trace(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_node_file(path):
    """final/<body>.node (TetGen, 0-based) as a list of (x, y, z)."""
    lines = Path(path).read_text().split("\n")
    n = int(lines[0].split()[0])
    return [tuple(float(v) for v in lines[1 + i].split()[1:4]) for i in range(n)]


@pytest.fixture
def source_dir():
    return SOURCE_DIR
