"""A ball dropped in Python bounces exactly as the command line's run of the same scene: every
trace row (centre of mass and its velocity) to 1e-12, and the final nodes."""
import numpy as np

import toonfem
from conftest import read_node_file, read_trace, run_cli


def test_python_drop_matches_the_cli_trace(tmp_path, source_dir):
    scene_path = source_dir / "scenes/drop.json"
    out = run_cli(scene_path, tmp_path / "drop", "--duration", "1.2")
    trace = read_trace(out / "trace/ball.csv")
    scene = toonfem.load_scene(str(scene_path))
    world = toonfem.build_world(scene)
    ball = world.body("ball")
    vy = []
    for row in trace:
        assert world.step().ok
        com, vel = ball.center_of_mass(), ball.com_velocity()
        assert abs(world.time - float(row["t"])) < 1e-12
        np.testing.assert_allclose(com, [float(row[k]) for k in ("com_x", "com_y", "com_z")], rtol=0, atol=1e-12)
        np.testing.assert_allclose(vel, [float(row[k]) for k in ("vel_x", "vel_y", "vel_z")], rtol=0, atol=1e-12)
        vy.append(vel[1])
    # It bounced: falling, then rising after the impact.
    impact = int(np.argmin(vy))
    assert vy[impact] < -4 and 0.5 < float(trace[impact]["t"]) < 0.6  # fell 1.5 m: ~5.4 m/s free fall
    assert max(vy[impact:]) > 1.5  # and came back up
    np.testing.assert_allclose(ball.positions, read_node_file(out / "final/ball.node"), rtol=0, atol=1e-12)
