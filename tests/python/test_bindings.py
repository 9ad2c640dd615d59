"""The Python module: worlds built by hand and from scenes, state as numpy arrays, contact events,
the step profile, squash-and-stretch settings changed between steps, solvers by name."""
import numpy as np
import pytest

import toonfem


def ball_world(solver="global"):
    world = toonfem.World(gravity=(0, -9.81, 0), time_step=1 / 60)
    world.add_plane("ground", normal=(0, 1, 0), offset=0, friction=0.5)
    rest = toonfem.RestModel.create(toonfem.make_sphere_mesh(0.5, 300), toonfem.Material(young_modulus=1e5))
    ball = world.add_body("ball", rest, solver=solver)
    ball.place(np.eye(3), (0, 1.5, 0))
    return world, ball


def test_positions_velocities_and_surface_are_arrays_of_the_body():
    world, ball = ball_world()
    x = ball.positions
    assert x.shape == (ball.num_nodes, 3) and x.dtype == np.float64
    np.testing.assert_allclose(x - ball.rest_positions, np.tile([0, 1.5, 0], (ball.num_nodes, 1)), atol=1e-12)
    assert ball.velocities.shape == (ball.num_nodes, 3) and not ball.velocities.any()
    assert ball.surface_positions().shape == (ball.num_nodes, 3)  # no render surface: every node
    assert ball.surface_triangles.shape[1] == 3 and ball.tets.shape == (ball.num_tets, 4)
    # Writing velocities moves the body: a uniform 1 m/s along x shifts the next step's positions.
    ball.velocities = np.tile([1.0, 0, 0], (ball.num_nodes, 1))
    before = ball.center_of_mass()
    assert world.step().ok
    assert ball.center_of_mass()[0] - before[0] == pytest.approx(1 / 60, rel=1e-3)
    with pytest.raises(ValueError):
        ball.positions = np.zeros((3, 3))


def test_falling_ball_hits_the_ground_with_a_contact_event_and_a_profile():
    world, ball = ball_world()
    began = []
    for _ in range(90):
        status = world.step()
        assert not status.failed, status.message
        c = world.contacts()
        assert set(c) >= {"body", "obstacle", "stage", "point", "normal", "approach_speed", "impulse"}
        assert c["point"].shape == (len(c["body"]), 3)
        began += [(o, s) for o, s in zip(c["obstacle"], c["approach_speed"]) if o == "ground"]
    assert began and max(s for _, s in began) > 3  # fell ~1 m: about 4.4 m/s
    p = world.last_profile()
    a = p.as_array()
    assert a.shape == (len(toonfem.StepProfile.fields),) and a.dtype == np.float64
    assert p.as_dict()["total_ms"] == a[toonfem.StepProfile.fields.index("total_ms")] > 0
    assert world.time == pytest.approx(1.5) and world.steps == 90


def test_a_ball_at_rest_falls_asleep_and_wakes_when_pushed():
    world, ball = ball_world()
    assert world.sleep == {"enabled": True, "speed": 0.01, "time": 0.5}
    for _ in range(600):
        assert world.step().ok
        if world.asleep(0):
            break
    assert world.asleep(0) and world.num_asleep == 1
    assert world.step().ok and world.last_profile().sleeping_bodies == 1
    before = ball.positions.copy()
    assert world.step().ok
    np.testing.assert_array_equal(ball.positions, before)  # held exactly
    ball.velocities = np.tile([0.5, 0, 0], (ball.num_nodes, 1))  # a push from outside wakes it
    assert world.step().ok
    assert not world.asleep(0) and world.last_profile().sleeping_bodies == 0
    world.sleep = {"enabled": False}
    assert world.sleep["enabled"] is False and world.sleep["speed"] == 0.01
    with pytest.raises(KeyError):
        world.sleep = {"after": 1}
    with pytest.raises(ValueError):
        world.sleep = {"speed": -1}
    with pytest.raises(ValueError):
        world.sleep = {"enabled": "yes"}
    with pytest.raises(ValueError):
        world.sleep = {"time": "1"}
    with pytest.raises(IndexError):
        world.asleep(5)


def test_solvers_are_chosen_by_name_and_switch_live():
    world, ball = ball_world("hybrid")
    assert ball.solver == "hybrid"
    world.step()
    ball.solver = "element"
    assert ball.solver == "element"
    assert world.step().ok
    ball.solver = "grs"  # the library's aliases work too
    assert ball.solver == "global"
    with pytest.raises(ValueError, match="solver"):
        ball.solver = "no-such-solver"


def test_squash_and_stretch_settings_change_between_steps():
    world, ball = ball_world()
    assert ball.squash_stretch is None
    s = toonfem.SquashStretchSettings.preset("rubbery")
    s.squash_with = ["ground"]
    ball.squash_stretch = s
    ball.velocities = np.tile([0, -6.0, 0], (ball.num_nodes, 1))
    phases, stretches = set(), []
    for _ in range(30):
        world.step()
        phases.add(ball.squash_phase)
        stretches.append(ball.stretch)
    assert "compress" in phases  # it hit the ground and squashed
    assert max(stretches) > 1.05  # and stretched while falling fast
    # Stronger stretch from here on: assign a changed copy back.
    s = ball.squash_stretch
    s.max_stretch = 3.0
    ball.squash_stretch = s
    assert ball.squash_stretch.max_stretch == 3.0
    bad = toonfem.SquashStretchSettings()
    bad.min_squash = 2.0
    with pytest.raises(ValueError):
        ball.squash_stretch = bad
    ball.squash_stretch = None
    assert world.step().ok


def test_scenes_load_and_build(source_dir):
    scene = toonfem.load_scene(str(source_dir / "scenes/fig1.json"))
    assert scene.name == "fig1" and scene.fps > 0 and scene.bodies
    world = toonfem.build_world(scene)
    assert world.num_bodies == len(scene.bodies) and world.obstacles
    assert [b.name for b in world.bodies] == scene.bodies
    assert world.body(scene.bodies[0]).name == scene.bodies[0]
    with pytest.raises(KeyError):
        world.body("nobody")
    with pytest.raises(ValueError, match="duration"):
        toonfem.parse_scene('{"name": "x", "duration": -1}')


def test_animation_principles_settings_are_bound_and_anticipate():
    world, ball = ball_world()
    s = toonfem.SquashStretchSettings()
    assert s.exaggeration == 1.0 and s.timing == 1.0 and s.anticipation == 0.0 and s.follow_through == 0.0
    s.squash_with = ["ground"]
    s.anticipation = 0.2
    s.anticipation_share = 0.8
    ball.squash_stretch = s
    ball.velocities = np.tile([0, -6.0, 0], (ball.num_nodes, 1))
    phases = set()
    for _ in range(30):
        world.step()
        phases.add(ball.squash_phase)
    assert "anticipate" in phases and "compress" in phases
    bad = toonfem.SquashStretchSettings()
    bad.exaggeration = 3.0  # 1 − 3 × (1 − 0.6) < 0.1: would flatten the squash
    with pytest.raises(ValueError, match="exaggeration"):
        ball.squash_stretch = bad
