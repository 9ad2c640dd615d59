"""toonfem: physically based cartoon deformation (co-rotational FEM with squash and stretch).

    import toonfem
    scene = toonfem.load_scene("scenes/drop.json")
    world = toonfem.build_world(scene)
    ball = world.body("ball")
    while world.time < scene.duration:
        world.step()
    print(ball.center_of_mass(), ball.positions.shape)

Arrays are numpy arrays (copies): positions and velocities (N, 3) in m and m/s, contact events
as columns, the step profile in ms. See docs/python.md.
"""

try:
    import numpy as _numpy  # noqa: F401  (the module's arrays are numpy arrays)
except ImportError:  # an interpreter without numpy (e.g. pyenv's) beside Debian's python3-numpy
    import os as _os
    import sys as _sys

    # The compiled module loads only in the Python version it was built for, Debian's: its numpy
    # fits this interpreter too.
    _debian = "/usr/lib/python3/dist-packages"
    if _os.path.isdir(_os.path.join(_debian, "numpy")):
        _sys.path.append(_debian)

from ._toonfem import *  # noqa: F401,F403
from ._toonfem import __version__  # noqa: F401
