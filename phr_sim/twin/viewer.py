"""MuJoCo's interactive viewer on a twin, where a display exists."""

from __future__ import annotations

import os

from phr_sim.errors import NoDisplay
from phr_sim.twin.twin import Twin


def view(twin: Twin, callback=None) -> None:
    """Run ``twin`` in MuJoCo's passive viewer in real time until the window closes.

    ``callback(twin)`` is called before every step (to command pressures). Raises :class:`NoDisplay`
    where there is no display.
    """
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoDisplay("the viewer needs a display and none is set", value="DISPLAY and WAYLAND_DISPLAY unset", hint="run headless commands instead")
    import time
    import warnings

    import glfw
    import mujoco.viewer

    with warnings.catch_warnings():  # GLFW warns why; the error below says it once
        warnings.simplefilter("ignore", glfw.GLFWError)
        opened = glfw.init()  # the viewer's own first call; it exits the process where this fails
    if not opened:
        shown = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise NoDisplay("the viewer cannot open the display", value=shown, hint="check DISPLAY, or run headless commands instead")

    with mujoco.viewer.launch_passive(twin.model, twin.data) as viewer:
        start = time.perf_counter() - twin.time
        while viewer.is_running():
            if callback is not None:
                callback(twin)
            twin.step()
            viewer.sync()
            lead = twin.time - (time.perf_counter() - start)
            if lead > 0:
                time.sleep(lead)
