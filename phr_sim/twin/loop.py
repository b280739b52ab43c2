"""The one stepping loop of the twin: chambers and physics advanced together, with named hooks.

``on_step`` after every physics step; every :data:`FRAME_S`, ``on_frame``, the watchdog, the
recorder (the :class:`Recorder` protocol, which the records package implements) and ``should
stop`` (``stop``). Stage replays, walks and recorders all plug into :func:`run`.
"""

from __future__ import annotations

import math
from typing import Callable, Iterator, Mapping, Protocol

from phr_sim.errors import ParameterError, UnstableSimulation
from phr_sim.gait.layout import FRAME_S
from phr_sim.pneumatics.program import Program
from phr_sim.twin.chambers import Pneumatics
from phr_sim.twin.twin import Twin


class Recorder(Protocol):
    """What a replay calls once per frame (e.g. an MCAP or Rerun writer, or a list).

    :func:`run` hands it the twin after ``mj_forward`` (its forces and contacts of that instant may
    be read from ``twin.data`` directly), unless the recorder has an attribute ``positions_only``
    that is true: it then reads positions through the twin's readings alone (:func:`needs_forward`).
    ``prediction`` maps each predicted joint to its (angle, rate): a :class:`Prediction`, or ``{}``."""

    def frame(self, t: float, twin: Twin, pneumatics: Pneumatics, prediction: Mapping[str, tuple[float, float]]) -> None: ...


class Prediction(Mapping):
    """The prediction at frame time ``t``, ``predict(t)``, evaluated when it is first read.

    :attr:`many` is the predictor's vectorised form where it has one (``predict.many``: times (m,)
    -> ``{joint: (m, 2)}``, e.g. :class:`phr_sim.gait.layout.GaitPrediction`), else None: a
    recorder that keeps its frames (:class:`phr_sim.records.recorder.TwinRecorder`) evaluates
    the prediction of a block of them at once instead of reading each frame's."""

    def __init__(self, predict: Callable[[float], dict], t: float):
        self.predict, self.t, self._value = predict, t, None
        self.many = getattr(predict, "many", None)

    def _evaluated(self) -> dict:
        if self._value is None:
            self._value = self.predict(self.t)
        return self._value

    def __getitem__(self, joint: str) -> tuple[float, float]:
        return self._evaluated()[joint]

    def __iter__(self) -> Iterator[str]:
        return iter(self._evaluated())

    def __len__(self) -> int:
        return len(self._evaluated())


def needs_forward(recorder: Recorder) -> bool:
    """Does ``recorder`` read what ``mj_forward`` derives (no true ``positions_only`` attribute)?"""
    return not getattr(recorder, "positions_only", False)


class FanOut:
    """One recorder that passes each frame to all of ``recorders`` (``None`` entries left out)."""

    def __init__(self, *recorders: Recorder | None):
        self.recorders = [r for r in recorders if r is not None]
        self.positions_only = not any(needs_forward(r) for r in self.recorders)

    def frame(self, t, twin, pneumatics, prediction) -> None:
        for r in self.recorders:
            r.frame(t, twin, pneumatics, prediction)


def run(twin: Twin, pn: Pneumatics, program: Program, duration: float, on_step: Callable[[float], None] | None,
         recorder: Recorder | None, predict: Callable[[float], dict] | None, stop: Callable[[], bool] | None = None,
         on_frame: Callable[[float], None] | None = None) -> None:
    """Step chambers and physics for ``duration``: ``on_step`` after every physics step; every
    :data:`FRAME_S`, ``on_frame``, the watchdog, the recorder (after ``mj_forward`` where it
    :func:`needs_forward`), then ``stop`` (which ends the run).

    Without ``on_step``, the physics steps from one frame to the next are taken in one compiled
    call where the chamber bank allows it (:meth:`Pneumatics.advance`), else one by one."""
    dt = twin.timestep
    steps = int(math.ceil(duration / dt - 1e-6))
    every = max(1, int(round(FRAME_S / dt)))
    native = on_step is None and pn.native
    forward = recorder is not None and needs_forward(recorder)
    k = 0
    while k < steps:
        count = min(every - k % every, steps - k)  # to the next frame
        if native:
            pn.advance(program, k, count, dt)
        else:
            for j in range(k, k + count):
                pn.step(program, j * dt, dt)
                twin.step()
                if on_step is not None:
                    on_step(j * dt + dt)
        k += count
        if k % every == 0:
            t = (k - 1) * dt + dt
            if on_frame is not None:
                on_frame(t)
            watchdog(twin)
            if recorder is not None:
                if forward:
                    twin.forward()
                recorder.frame(t, twin, pn, Prediction(predict, t) if predict else {})
            if stop is not None and stop():
                break


#: Largest loop-closure violation (a cylinder's rod end off its pin) a trustworthy state has (m).
PIN_LIMIT_M = 1e-3


def check_actuators(program: Program, twin: Twin) -> None:
    unknown = sorted(set(program.times) - set(twin.actuators))
    if unknown:
        raise ParameterError("the schedule names actuators the rig does not have", value=unknown, allowed=", ".join(twin.actuators))


def watchdog(twin: Twin) -> None:
    """:class:`UnstableSimulation` when a cylinder's loop opens beyond :data:`PIN_LIMIT_M` or the
    trunk is below the ground; NaN and MuJoCo's warnings are caught by :meth:`Twin.step`."""
    name, worst = twin.worst_pin()
    if not worst <= PIN_LIMIT_M:
        raise UnstableSimulation(f"the loop of cylinder {name} opened at t = {twin.time:.4f} s", value=f"{worst * 1e3:.3g} mm",
                                 allowed=f"<= {PIN_LIMIT_M * 1e3:g} mm", hint="soften the stops or lower the pressures")
    if twin.rig == "free":
        z = float(twin.data.qpos[twin.root_qpos + 2])
        if z < 0.0:
            raise UnstableSimulation(f"the trunk went below the ground at t = {twin.time:.4f} s", value=f"z = {z:.3f} m", allowed=">= 0 m")
