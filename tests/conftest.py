"""Test-wide settings: hypothesis runs derandomised (repeatable in CI) and without deadlines
(the first call of a CasADi or MuJoCo function compiles, which is not what we test). MuJoCo
renders headless through EGL unless ``MUJOCO_GL`` says otherwise (set before it is imported)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from hypothesis import settings  # noqa: E402 - after MUJOCO_GL

settings.register_profile("phr", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("phr")
