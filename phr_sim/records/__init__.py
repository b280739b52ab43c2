"""Records of a run: an MCAP log (Foxglove) and a Rerun recording, written side by side.

``McapLog`` and ``RerunLog`` share their method names (``joints``, ``cylinders``, ``trunk``,
``prediction``, ``transforms``, ``body_poses``, ``local_poses``, ``scene``, ``stage``, ``valve``, ``events``, ``block``,
``flush``, ``close``) and a ``sources`` list of buffers to empty before they flush or close, so a
caller can fan out to both; the per-frame topics take a frame or a block of frames. The Rerun SDK is imported only when ``RerunLog`` is first used. See docs/records.md.
"""

from __future__ import annotations

from phr_sim.outputs import check_writable
from phr_sim.records.common import (
    body_local_poses,
    check_increasing,
    exit_on_signal,
    jsonable,
    quat_wxyz_to_xyzw,
    run_metadata,
)
from phr_sim.records.mcap import TOPICS, McapLog, read_mcap, run_log
from phr_sim.records.scene import scene_from_model

__all__ = [
    "McapLog",
    "RerunLog",
    "TOPICS",
    "body_local_poses",
    "check_increasing",
    "check_writable",
    "exit_on_signal",
    "jsonable",
    "quat_wxyz_to_xyzw",
    "read_mcap",
    "run_log",
    "run_metadata",
    "scene_from_model",
]


def __getattr__(name: str):
    if name == "RerunLog":
        from phr_sim.records.rerun import RerunLog

        return RerunLog
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
