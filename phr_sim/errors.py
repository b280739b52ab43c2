"""Exceptions of phr-sim: one type per kind of failure, each carrying the value and the allowed range."""

from __future__ import annotations

import signal


class PhrError(Exception):
    """Base class: ``message`` plus optional ``value``, ``allowed`` and ``hint``."""

    def __init__(self, message: str, *, value=None, allowed=None, hint=None):
        self.value, self.allowed, self.hint = value, allowed, hint
        text = message
        if value is not None:
            text += f" (got {value!r}" + (f", allowed {allowed}" if allowed is not None else "") + ")"
        elif allowed is not None:
            text += f" (allowed {allowed})"
        if hint:
            text += f"; {hint}"
        super().__init__(text)


class ParameterError(PhrError, ValueError):
    """A parameter, option or input value is wrong: unknown, of the wrong type, or non-physical."""


class OutOfReach(PhrError, ValueError):
    """A cylinder length or joint angle lies outside what the mechanism can reach."""


class Infeasible(PhrError):
    """An optimal-control problem has no solution; ``status`` is the solver's, ``binding`` the bound at fault."""

    def __init__(self, message: str, *, status: str | None = None, binding: str | None = None, **kw):
        self.status, self.binding = status, binding
        super().__init__(message, **kw)


class NotConverged(PhrError):
    """An optimal-control solve stopped without converging and without proving infeasibility
    (iteration limit, restoration failure, ...); ``status`` is the solver's last status,
    ``attempts`` what was tried, ``binding`` the bounds active at the last iterate."""

    def __init__(self, message: str, *, status: str | None = None, binding: str | None = None,
                 attempts: tuple[str, ...] = (), **kw):
        self.status, self.binding, self.attempts = status, binding, tuple(attempts)
        super().__init__(message, **kw)


class UnstableSimulation(PhrError):
    """The simulation produced NaN, warnings, or a state that breaks its constraints."""


class RecordError(PhrError):
    """A log or recording cannot be written or read."""


class NoDisplay(PhrError, RuntimeError):
    """The viewer needs a display (``DISPLAY`` or ``WAYLAND_DISPLAY``) and there is none."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived while logs were open (:func:`phr_sim.records.exit_on_signal`);
    ``exit_code`` is 128 + the signal number. A ``KeyboardInterrupt``, so it stops any loop."""

    def __init__(self, signum: int):
        self.signum = signum
        self.exit_code = 128 + signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
