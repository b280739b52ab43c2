"""Legendre-Gauss (Gauss) pseudospectral transcription of an optimal-control problem (paper Sec. 5).

The problem (eqs. 43-44)::

    min  J = Phi(x(t0), x(tf), t0, tf) + int_{t0}^{tf} g(x, u, t) dt
    s.t. x' = f(x, u, t),  x(t0) = x0,  x(tf) = xf (components may be free),
         x_lb <= x <= x_ub,  u_lb <= u <= u_ub,  tf fixed or in (tf_lo, tf_hi)

is mapped onto tau in [-1, 1] (eq. 45), the state is the Lagrange polynomial through
tau_0 = -1 and the n Legendre-Gauss (LG) points (eqs. 48-49), the control lives at the LG
points only (eq. 50), the dynamics are collocated with the differentiation matrix of eq. (52)
(eq. 53), the terminal state X_f is an extra variable tied to X_0 by the Gauss quadrature of
eq. (55), and the cost is the Gauss quadrature of eq. (56). The resulting NLP is built once
(:func:`transcribe`) and solved by IPOPT as often as needed with new boundary values, bounds,
final time or guess (:meth:`Transcription.solve`); :func:`solve` is the one-shot form with a
cache.

The general form is a :class:`Problem`: several :class:`Phase` objects, each with its own
dynamics f(x, u, p, t), costs, bounds, fixed or free times and duration, path constraints
c(x, u, p, t) at the collocation points and event constraints on (x0, xf, t0, tf, p), joined
by :class:`PhaseLink` constraints on states and times, with static parameters p, transcribed on a
mesh of LG intervals per phase (:class:`MeshTranscription`, built per structure) and solved as
one NLP by :func:`solve_problem`, which refines the meshes (:mod:`phr_sim.optimal.mesh`) to a
tolerance. ``solve(ocp, mesh_tol=...)`` is the single-phase shorthand. Failures raise
:class:`Infeasible` (IPOPT proved local infeasibility) or :class:`NotConverged` (any other stop).

Costate convention: H = g + lambda^T f, lambda' = -dH/dx, lambda(tf) = dPhi/dx(tf) + nu for
the fixed terminal components. The NLP multipliers are mapped onto it with the Gauss
pseudospectral costate mapping (Benson 2006; Garg et al. 2010), see :func:`phr_sim.optimal.nodes.gauss_costates`.
"""

from __future__ import annotations

import copy
import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from phr_sim.errors import Infeasible, NotConverged, ParameterError
from phr_sim.optimal.nodes import (
    Barycentric,
    Mesh,
    differentiation_matrix,
    gauss_costates,
    lg_nodes,
)

__all__ = [
    "OCP",
    "Phase",
    "PhaseLink",
    "Problem",
    "ProblemSolution",
    "MeshTranscription",
    "Mesh",
    "transcribe_problem",
    "solve_problem",
    "phase_of",
    "problem_of",
    "build_count",
    "SolverOptions",
    "Solution",
    "Transcription",
    "transcribe",
    "transcription",
    "solve",
    "Infeasible",
    "NotConverged",
    "ParameterError",
]


_BIG = 1e19            # |bound| >= this counts as infinite (IPOPT's nlp_lower/upper_bound_inf)


_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


# --------------------------------------------------------------------------------------------
# Problem and options
# --------------------------------------------------------------------------------------------
def _vec(name: str, value, n: int, *, allow_none_items: bool, default=None, owner: str = "OCP") -> tuple | None:
    """``value`` as a tuple of n floats (or None items); ParameterError naming ``name`` if not."""
    if value is None:
        return default
    if np.ndim(value) == 0:
        raise ParameterError(f"{owner}.{name} must be a list of {n} numbers", value=value,
                             allowed=f"length {n}")
    items = list(value)
    if len(items) != n:
        raise ParameterError(f"{owner}.{name} has the wrong length", value=value, allowed=f"length {n}")
    out = []
    for i, item in enumerate(items):
        if item is None:
            if not allow_none_items:
                raise ParameterError(f"{owner}.{name}[{i}] must be a number", value=item,
                                     allowed="a float (+-inf allowed)")
            out.append(None)
            continue
        try:
            v = float(item)
        except (TypeError, ValueError):
            raise ParameterError(f"{owner}.{name}[{i}] must be a number", value=item,
                                 allowed="a float") from None
        if math.isnan(v):
            raise ParameterError(f"{owner}.{name}[{i}] is NaN", value=v, allowed="a float, not NaN")
        out.append(v)
    return tuple(out)


def _flags(name: str, value, n) -> tuple[bool, ...]:
    """``value`` as n booleans (empty: none set); ParameterError naming ``name`` if not."""
    items = tuple(value or ())
    if items and (not isinstance(n, (int, np.integer)) or len(items) != n
                  or not all(isinstance(v, (bool, np.bool_)) for v in items)):
        raise ParameterError(f"{name} must be {n} booleans", value=items, allowed=f"length {n}, True/False")
    return tuple(bool(v) for v in items)


def _as_column(expr, n: int, what: str):
    """A CasADi column of n rows from a list/tuple of expressions or a CasADi/NumPy vector."""
    if isinstance(expr, (list, tuple)):
        if len(expr) != n:
            raise ParameterError(f"OCP.{what} returns the wrong number of components",
                                 value=len(expr), allowed=f"{n}")
        return ca.vertcat(*expr)
    if isinstance(expr, (ca.SX, ca.MX, ca.DM)):
        e = expr
    elif isinstance(expr, np.ndarray) and expr.dtype == object:
        return _as_column(list(expr.ravel()), n, what)
    else:
        e = ca.DM(np.atleast_1d(np.asarray(expr, dtype=float)))
    if e.numel() != n:
        raise ParameterError(f"OCP.{what} returns the wrong number of components",
                             value=e.numel(), allowed=f"{n}")
    return ca.reshape(e, n, 1)


def _finite(v: float) -> bool:
    return abs(v) < _BIG


def _bounds_pair(owner: str, name: str, lo, hi, n: int, lo_default: float, hi_default: float) -> tuple[tuple, tuple]:
    """``lo`` and ``hi`` as n floats each (defaults where None), ``lo <= hi``, ``lo < inf``, ``hi > -inf``."""
    inf = math.inf
    lo = _vec(f"{name}_lb", lo, n, allow_none_items=False, default=(lo_default,) * n, owner=owner)
    hi = _vec(f"{name}_ub", hi, n, allow_none_items=False, default=(hi_default,) * n, owner=owner)
    for i, (a, b) in enumerate(zip(lo, hi)):
        if a > b or a == inf or b == -inf:
            raise ParameterError(f"{owner}.{name}_lb[{i}] exceeds {owner}.{name}_ub[{i}]", value=(a, b),
                                 allowed="lb <= ub, lb < inf, ub > -inf")
    return lo, hi


def _scale_from_bounds(lb: Sequence[float], ub: Sequence[float]) -> np.ndarray:
    out = []
    for a, b in zip(lb, ub):
        m = max([abs(v) for v in (a, b) if _finite(v)], default=0.0)
        out.append(m if m > 0.0 else 1.0)
    return np.array(out, dtype=float)


@dataclass(frozen=True)
class _Arc:
    """What an :class:`OCP` and a :class:`Phase` share: x' = f on one arc of time with its sizes,
    boundary values (``x0``/``xf`` items that are None are free), bounds (``+-inf`` allowed; None:
    unbounded), costs (the integrand g and Phi), scales (the typical magnitude of each state and
    control; default the largest finite bound magnitude, else 1) and the controls flagged in
    ``u_periodic`` (angles: the solution's interpolation unwraps them). Checked alike: a bad
    argument raises ParameterError naming ``<class>.<field>``."""

    dynamics: Callable[..., Any]
    n_x: int
    n_u: int
    x0: Sequence[float | None] | None = None
    xf: Sequence[float | None] | None = None
    x_lb: Sequence[float] | None = None
    x_ub: Sequence[float] | None = None
    u_lb: Sequence[float] | None = None
    u_ub: Sequence[float] | None = None
    running_cost: Callable[..., Any] | None = None
    terminal_cost: Callable[..., Any] | None = None
    x_scale: Sequence[float] | None = None
    u_scale: Sequence[float] | None = None
    u_periodic: Sequence[bool] = ()

    def _check_arc(self, counts: Sequence[tuple[str, int]] = ()) -> None:
        """Check and normalise the shared fields (and the integer ``counts`` a subclass adds)."""
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        own = type(self).__name__
        for name, least in (("n_x", 1), ("n_u", 0), *counts):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < least:
                raise ParameterError(f"{own}.{name} must be an integer", value=v, allowed=f">= {least}")
            set_(name, int(v))
        if not callable(self.dynamics):
            raise ParameterError(f"{own}.dynamics must be callable, returning n_x expressions", value=self.dynamics)
        for name in ("running_cost", "terminal_cost"):
            _callable_or_none(own, name, getattr(self, name))
        n_x, n_u, inf = self.n_x, self.n_u, math.inf
        set_("x0", _vec("x0", self.x0, n_x, allow_none_items=True, default=(None,) * n_x, owner=own))
        set_("xf", _vec("xf", self.xf, n_x, allow_none_items=True, default=(None,) * n_x, owner=own))
        for name, n in (("x", n_x), ("u", n_u)):
            lo, hi = _bounds_pair(own, name, getattr(self, f"{name}_lb"), getattr(self, f"{name}_ub"), n, -inf, inf)
            set_(f"{name}_lb", lo)
            set_(f"{name}_ub", hi)
        for name in ("x0", "xf"):
            for i, v in enumerate(getattr(self, name)):
                if v is not None and not (math.isfinite(v) and self.x_lb[i] <= v <= self.x_ub[i]):
                    raise ParameterError(f"{own}.{name}[{i}] must be finite and inside the state bounds", value=v,
                                         allowed=f"[{self.x_lb[i]}, {self.x_ub[i]}]")
        for name, n in (("x_scale", n_x), ("u_scale", n_u)):
            v = _vec(name, getattr(self, name), n, allow_none_items=False, owner=own)
            if v is not None and not all(0.0 < s < inf for s in v):
                raise ParameterError(f"{own}.{name} must be positive and finite", value=v, allowed="0 < scale < inf")
            set_(name, v)
        set_("u_periodic", _flags(f"{own}.u_periodic", self.u_periodic, n_u))

    @property
    def state_control_scales(self) -> tuple[np.ndarray, np.ndarray]:
        """x_scale and u_scale: given, else from the bounds."""
        xs = np.asarray(self.x_scale, float) if self.x_scale is not None else _scale_from_bounds(self.x_lb, self.x_ub)
        us = np.asarray(self.u_scale, float) if self.u_scale is not None else _scale_from_bounds(self.u_lb, self.u_ub)
        return xs, us


@dataclass(frozen=True)
class OCP(_Arc):
    """An optimal-control problem in the form of eqs. (43)-(44): an :class:`_Arc` from a fixed t0.

    ``dynamics(x, u, t)`` returns the n_x components of f (list or CasADi vector);
    ``running_cost(x, u, t)`` is the integrand g, ``terminal_cost(x0, xf, t0, tf)`` is Phi.
    ``tf`` is a number (fixed final time) or a tuple ``(lo, hi)`` (free final time, lo > t0).
    ``tf_scale`` is the typical magnitude of tf (default: the largest of |t0| and the finite |tf|
    bounds), ``cost_scale`` that of J (default: chosen at solve time from the guess).

    ``constants`` are fixed parameters c of the callables (the numbers of a physical model): where
    given, each callable takes them as its last argument (``dynamics(x, u, t, c)``, ``running_cost(x,
    u, t, c)``, ``terminal_cost(x0, xf, t0, tf, c)``). Their values, like the scales, bounds and
    boundary values, are inputs of the NLP: problems that differ only in them share one NLP.
    """

    t0: float = 0.0
    tf: float | tuple[float, float] = 1.0
    tf_scale: float | None = None
    cost_scale: float | None = None
    constants: Sequence[float] = ()

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        self._check_arc()
        consts = _vec("constants", self.constants, len(tuple(self.constants)), allow_none_items=False)
        if not all(math.isfinite(v) for v in consts):
            raise ParameterError("OCP.constants must be finite", value=consts, allowed="finite floats")
        set_("constants", consts)
        if self.running_cost is None and self.terminal_cost is None:
            raise ParameterError("OCP has no cost", allowed="running_cost and/or terminal_cost")
        try:
            t0 = float(self.t0)
        except (TypeError, ValueError):
            raise ParameterError("OCP.t0 must be a number", value=self.t0) from None
        if not math.isfinite(t0):
            raise ParameterError("OCP.t0 must be finite", value=self.t0, allowed="a finite float")
        set_("t0", t0)
        if isinstance(self.tf, (tuple, list)):
            if len(self.tf) != 2:
                raise ParameterError("OCP.tf as a free final time must be (lo, hi)", value=self.tf)
            lo, hi = (float(v) for v in self.tf)
            if math.isnan(lo) or math.isnan(hi) or not math.isfinite(lo):
                raise ParameterError("OCP.tf bounds must be numbers, lo finite", value=self.tf,
                                     allowed="(lo, hi), t0 < lo < hi <= inf")
            if not lo > t0:
                raise ParameterError("OCP.tf lower bound must exceed t0", value=self.tf,
                                     allowed=f"lo > t0 = {t0}")
            if not hi > lo:
                raise ParameterError("OCP.tf must have lo < hi", value=self.tf, allowed="lo < hi")
            set_("tf", (lo, hi))
        else:
            try:
                tf = float(self.tf)
            except (TypeError, ValueError):
                raise ParameterError("OCP.tf must be a number or (lo, hi)", value=self.tf) from None
            if not math.isfinite(tf) or not tf > t0:
                raise ParameterError("OCP.tf must be finite and exceed t0", value=self.tf,
                                     allowed=f"t0 = {t0} < tf < inf")
            set_("tf", tf)
        for name in ("tf_scale", "cost_scale"):
            if getattr(self, name) is not None:
                c = float(getattr(self, name))
                if not 0.0 < c < math.inf:
                    raise ParameterError(f"OCP.{name} must be positive and finite", value=c,
                                         allowed=f"0 < {name} < inf")
                set_(name, c)
        _symbolic_functions(self)   # checks the callables' output sizes

    @property
    def free_tf(self) -> bool:
        """True where ``tf`` is a (lo, hi) tuple."""
        return isinstance(self.tf, tuple)

    @property
    def tf_bounds(self) -> tuple[float, float]:
        """(lo, hi) of the final time; lo == hi for a fixed final time."""
        return self.tf if self.free_tf else (self.tf, self.tf)


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT settings. ``tol`` is IPOPT's overall (scaled) tolerance, ``feasibility_tol`` the
    largest scaled constraint violation still called feasible when IPOPT fails, ``ipopt``
    extra IPOPT options as (name, value) pairs or a mapping. ``fallbacks``: after a failed
    attempt from the given guess, retry from the integrated and the linear guess and with IPOPT's
    adaptive barrier (False: the one attempt, for a caller that has its own ladder)."""

    tol: float = 1e-10
    acceptable_tol: float = 1e-8
    constr_viol_tol: float = 1e-9
    max_iter: int = 500
    feasibility_tol: float = 1e-6
    linear_solver: str = "mumps"
    ipopt: tuple[tuple[str, Any], ...] | Mapping[str, Any] = ()
    fallbacks: bool = True

    def __post_init__(self) -> None:
        for name in ("tol", "acceptable_tol", "constr_viol_tol", "feasibility_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
                raise ParameterError(f"SolverOptions.{name} out of range", value=v, allowed="(0, 1)")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ParameterError("SolverOptions.max_iter out of range", value=self.max_iter,
                                 allowed=">= 1")
        extra = self.ipopt.items() if isinstance(self.ipopt, Mapping) else self.ipopt
        object.__setattr__(self, "ipopt", tuple(sorted((str(k), v) for k, v in extra)))

    def casadi_options(self, *, warm: bool = False) -> dict:
        """The ``nlpsol`` option dictionary."""
        ipopt = {"print_level": 0, "sb": "yes", "tol": self.tol, "acceptable_tol": self.acceptable_tol,
                 "constr_viol_tol": self.constr_viol_tol, "max_iter": self.max_iter,
                 "linear_solver": self.linear_solver, "honor_original_bounds": "yes"}
        if warm:
            ipopt.update({"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
                          "warm_start_slack_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
                          "mu_init": 1e-6})
        ipopt.update(dict(self.ipopt))
        return {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                "show_eval_warnings": False, "calc_lam_p": False, "no_nlp_grad": True}


def _derivatives(nlp: dict, linear, nonlinear: Sequence, exact_hessian: bool = True) -> dict:
    """IPOPT's derivative functions (the ``grad_f``, ``jac_g`` and ``hess_lag`` options of
    ``nlpsol``) for an NLP whose constraints are ``g = linear - vertcat(*nonlinear)``.

    The Jacobian is taken part by part: each part needs a few AD sweeps (the linear part's
    derivative is constant; the dynamics at one node depend on that node's variables; the
    quadrature has few rows), where ``g`` as a whole, whose rows all meet the dense matrix of eq.
    (52), needs one sweep per variable. The Hessian of the Lagrangian ``lam_f f + lam_g^T g``
    leaves out the linear part, which has none.
    """
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    sym = type(x)
    lam_f, lam_g = sym.sym("lam_f"), sym.sym("lam_g", g.numel())
    jac = ca.jacobian(linear, x) - ca.vertcat(*[ca.jacobian(part, x) for part in nonlinear])
    out = {"grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad_f_x"]),
           "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g_x"])}
    if not exact_hessian:
        return out
    hess = ca.triu(ca.hessian(lam_f * f - ca.dot(lam_g, ca.vertcat(*nonlinear)), x)[0])
    return {**out, "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
                                           ["triu_hess_gamma_x_x"])}


# --------------------------------------------------------------------------------------------
# Solution
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Solution:
    """Result of a transcription solve (one phase).

    ``t`` (nodes+2,) holds t0, the n LG times and tf; ``x`` (n_x, nodes+2) the states there
    (X_0, X_1..X_n, X_f); ``u`` (n_u, nodes) the controls at the LG times; ``costate``
    (n_x, nodes) the costate at the LG times (``costate_times``), ``costate_t0``/``costate_tf``
    at the ends. ``objective`` is J in the user's units.

    On a mesh of K intervals (``mesh``) each interval contributes its start state and its LG
    points: ``t`` is [t_start_1, t_1.., t_start_2, .., t_start_K, .., tf], ``x`` likewise, ``u``,
    ``costate`` and ``tau`` (the LG points in the phase's normalised time) hold every LG point,
    ``nodes`` their total. ``parameters`` holds the static parameters where the problem has
    any; controls flagged in ``u_periodic`` (angles) are unwrapped before interpolation.
    """

    objective: float
    t0: float
    tf: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    costate: np.ndarray
    costate_times: np.ndarray
    costate_t0: np.ndarray
    costate_tf: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float
    max_violation: float
    nodes: int
    tau: np.ndarray = field(repr=False)
    _lam_x: np.ndarray = field(repr=False, default=None)
    _lam_g: np.ndarray = field(repr=False, default=None)
    _cost_scale: float = field(repr=False, default=1.0)
    mesh: Mesh | None = None
    parameters: np.ndarray | None = None
    u_periodic: tuple[bool, ...] = ()

    def _tau_of(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return (2.0 * t - (self.tf + self.t0)) / (self.tf - self.t0)   # eq. (45)

    def state(self, t) -> np.ndarray:
        """x(t) from the Lagrange polynomial through tau_0..tau_n, eq. (48).

        X_f is not an interpolation node of eq. (48); the polynomial still meets it at tau = 1
        because Gauss quadrature integrates its derivative (degree n-1) exactly, so eq. (55)
        makes X(1) = X_f to within the constraint tolerance. Scalar t gives (n_x,), an array of
        shape S gives (n_x, *S).
        """
        if self.mesh is None or self.mesh.intervals == 1:
            return self._state_interpolant(self._tau_of(t))
        return self._piecewise(self._tau_of(t), 0)

    def control(self, t) -> np.ndarray:
        """u(t) from the Lagrange polynomial through the n LG points, eq. (50).

        Between the LG points this polynomial may leave the control bounds; outside
        [t_1, t_n] it is extrapolated. See :meth:`control_linear` for a hardware replay.
        """
        if self.mesh is None or self.mesh.intervals == 1:
            return self._control_interpolant(self._tau_of(t))
        return self._piecewise(self._tau_of(t), 1)

    def control_linear(self, t) -> np.ndarray:
        """u(t) piecewise linear through (t_k, U_k) at the LG times, held constant outside them."""
        t = np.asarray(t, dtype=float)
        tk = self.t[1:-1]
        out = np.stack([np.interp(t.ravel(), tk, uj) for uj in self._u_smooth]) if self.u.size else \
            np.zeros((0, t.size))
        return out.reshape((self.u.shape[0],) + t.shape)

    @property
    def x_f(self) -> np.ndarray:
        """The terminal state X_f (eq. 55)."""
        return self.x[:, -1]

    # built on first use and kept (the dataclass is frozen, but has a __dict__)
    @cached_property
    def _state_interpolant(self) -> Barycentric:
        return Barycentric(np.concatenate(([-1.0], self.tau)), self.x[:, :-1])

    @cached_property
    def _control_interpolant(self) -> Barycentric:
        return Barycentric(self.tau, self._u_smooth)

    @cached_property
    def _u_smooth(self) -> np.ndarray:
        """``u`` with the periodic (angle) rows unwrapped along time, so no 2 pi jump is interpolated."""
        if not any(self.u_periodic):
            return self.u
        out = self.u.copy()
        for j, periodic in enumerate(self.u_periodic):
            if periodic:
                out[j] = np.unwrap(out[j])
        return out

    @cached_property
    def _pieces(self) -> list[tuple[Barycentric, Barycentric]]:
        """Per mesh interval: the state polynomial over [-1, its LG points] and the control
        polynomial over its LG points, both in the interval's local tau (eqs. 48, 50)."""
        out, col, k = [], 0, 0
        for n in self.mesh.nodes:
            tau_loc, _ = lg_nodes(n)
            out.append((Barycentric(np.concatenate(([-1.0], tau_loc)), self.x[:, col:col + n + 1]),
                        Barycentric(tau_loc, self._u_smooth[:, k:k + n])))
            col, k = col + n + 1, k + n
        return out

    def _piecewise(self, tau: np.ndarray, which: int) -> np.ndarray:
        """State (which = 0) or control (1) at global tau, each point from its mesh interval."""
        b = np.asarray(self.mesh.boundaries)
        flat = np.ravel(tau)
        idx = np.clip(np.searchsorted(b, flat, side="right") - 1, 0, len(b) - 2)
        m = self.x.shape[0] if which == 0 else self.u.shape[0]
        out = np.empty((m, flat.size))
        for k in np.unique(idx):
            sel = idx == k
            local = 2.0 * (flat[sel] - b[k]) / (b[k + 1] - b[k]) - 1.0
            out[:, sel] = self._pieces[k][which](local)
        return out.reshape((m,) + np.shape(tau))


# --------------------------------------------------------------------------------------------
# Transcription
# --------------------------------------------------------------------------------------------
def _symbolic_functions(ocp: OCP) -> tuple[ca.Function, ca.Function, ca.Function, type]:
    """CasADi Functions f(x, u, t, c), g(x, u, t, c) and Phi(x0, xf, t0, tf, c) built from the
    callables (c: the OCP's constants, passed on only where it has any); made once per callables
    and sizes where the callables can be hashed (a stage's OCP is made anew for every solve).

    SX is tried first (fast, fully expanded NLP); MX is used where a callable needs it.
    """
    key = (ocp.dynamics, ocp.running_cost, ocp.terminal_cost, ocp.n_x, ocp.n_u, len(ocp.constants))
    try:
        hash(key)
    except TypeError:  # a callable that cannot be hashed: built each time
        return _symbolic(*key)
    return _symbolic_cached(*key)


def _symbolic(dynamics, running_cost, terminal_cost, n_x: int, n_u: int, n_c: int):
    """:func:`_symbolic_functions` of these callables and sizes."""
    last = None
    for sym in (ca.SX, ca.MX):
        try:
            x, u, t, c = sym.sym("x", n_x), sym.sym("u", n_u), sym.sym("t"), sym.sym("c", n_c)
            x0, xf, t0, tf = sym.sym("x0", n_x), sym.sym("xf", n_x), sym.sym("t0"), sym.sym("tf")
            extra = (c,) if n_c else ()
            fx = _as_column(dynamics(x, u, t, *extra), n_x, "dynamics")
            gx = (_as_column(running_cost(x, u, t, *extra), 1, "running_cost")
                  if running_cost is not None else sym(1, 1))
            phi = (_as_column(terminal_cost(x0, xf, t0, tf, *extra), 1, "terminal_cost")
                   if terminal_cost is not None else sym(1, 1))
            return (ca.Function("f", [x, u, t, c], [fx]), ca.Function("g", [x, u, t, c], [gx]),
                    ca.Function("phi", [x0, xf, t0, tf, c], [phi]), sym)
        except ParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - the callable may not take SX; try MX
            last = exc
    raise ParameterError("OCP callables cannot be evaluated on CasADi symbols",
                         value=repr(last), hint="write them with casadi/operator arithmetic")


_symbolic_cached = lru_cache(maxsize=64)(_symbolic)


def _scales(ocp: OCP) -> tuple[np.ndarray, np.ndarray, float]:
    """x_scale, u_scale (given, else from the bounds) and the final-time scale of ``ocp``."""
    xs, us = ocp.state_control_scales
    if ocp.tf_scale is not None:
        return xs, us, ocp.tf_scale
    lo, hi = ocp.tf_bounds
    return xs, us, max(abs(ocp.t0), abs(lo), abs(hi) if _finite(hi) else 0.0)


class Transcription:
    """The NLP of eqs. (51)-(56) for one problem structure and node count, ready to solve.

    Decision vector (all scaled by ``x_scale``/``u_scale``/``tf_scale``)::

        w = [ X_0 .. X_n (column by column), U_1 .. U_n, X_f, tf ]

    Constraints: collocation eq. (53) for k = 1..n (rows divided by x_scale), then the
    quadrature terminal constraint eq. (55). Boundary values, bounds and tf enter as variable
    bounds (a fixed tf is a variable with lo == hi); t0, the cost scale, the scales and the OCP's
    constants as NLP parameters ``P = [t0, cost_scale, tf_scale, x_scale, u_scale, constants]``,
    so :meth:`solve` never rebuilds anything.
    """

    def __init__(self, ocp: OCP, nodes: int, options: SolverOptions | None = None):
        if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or not 2 <= nodes <= 400:
            raise ParameterError("nodes out of range", value=nodes, allowed="integer in [2, 400]")
        options = SolverOptions() if options is None else options
        if not isinstance(options, SolverOptions):
            raise ParameterError("options must be a SolverOptions", value=options)
        t_start = time.perf_counter()
        self.ocp, self.nodes, self.options = ocp, int(nodes), options
        n, nx, nu, nc = self.nodes, ocp.n_x, ocp.n_u, len(ocp.constants)
        self.tau, self.w = lg_nodes(n)
        self.D = differentiation_matrix(n)
        self.scales = _scales(ocp)
        f_fun, g_fun, phi_fun, sym = _symbolic_functions(ocp)

        nX, nU = nx * (n + 1), nu * n
        self.n_w = nX + nU + nx + 1
        w = sym.sym("w", self.n_w)
        p = sym.sym("P", 3 + nx + nu + nc)    # [t0, cost_scale, tf_scale, x_scale, u_scale, constants]
        t0, cscale, ts = p[0], p[1], p[2]
        xs, us, c = p[3:3 + nx], p[3 + nx:3 + nx + nu], p[3 + nx + nu:]
        X = ca.reshape(w[:nX], nx, n + 1) * ca.repmat(xs, 1, n + 1)
        U = ca.reshape(w[nX:nX + nU], nu, n) * ca.repmat(us, 1, n) if nu else sym(0, n)
        Xf = w[nX + nU:nX + nU + nx] * xs
        tf = w[-1] * ts
        half = (tf - t0) / 2.0                                        # eqs. (47), (53), (55), (56)
        tk = ca.DM(self.tau).T * half + (tf + t0) / 2.0               # eq. (45) inverted
        F = f_fun.map(n)(X[:, 1:], U, tk, c)                          # (nx, n)
        G = g_fun.map(n)(X[:, 1:], U, tk, c)                          # (1, n)
        Dm = ca.DM(self.D)
        coll = (ca.mtimes(X, Dm.T) - half * F) / ca.repmat(xs, 1, n)  # eq. (53), row-scaled
        wk = ca.DM(self.w)
        quad = (Xf - X[:, 0] - half * ca.mtimes(F, wk)) / xs          # eq. (55)
        J = phi_fun(X[:, 0], Xf, t0, tf, c) + half * ca.mtimes(G, wk)  # eq. (56)
        g = ca.vertcat(ca.vec(coll), quad)
        self.n_g = g.numel()
        nlp = {"x": w, "p": p, "f": J / cscale, "g": g}
        xsn = ca.repmat(xs, 1, n)
        self._derivatives = _derivatives(nlp, ca.vertcat(ca.vec(ca.mtimes(X, Dm.T) / xsn), (Xf - X[:, 0]) / xs),
                                         (ca.vec(half * F / xsn), half * ca.mtimes(F, wk) / xs))
        self._solver = ca.nlpsol("gpm", "ipopt", nlp, {**options.casadi_options(), **self._derivatives})
        self._warm_solver = None
        self._nlp = nlp
        self._J = ca.Function("J", [w, p], [J])
        self._g = ca.Function("g", [w, p], [g])
        self._layout = (nX, nU)
        _BUILDS[0] += 1
        self.build_time = time.perf_counter() - t_start

    # ---- layout helpers ------------------------------------------------------------------
    @staticmethod
    def _parameters(ocp: OCP, cost_scale: float, scales) -> np.ndarray:
        """The NLP parameters P for ``ocp`` with these scales (x_scale, u_scale, tf_scale)."""
        xs, us, ts = scales
        return np.concatenate([[ocp.t0, cost_scale, ts], xs, us, ocp.constants])

    def _pack(self, X: np.ndarray, U: np.ndarray, Xf: np.ndarray, tf: float, scales) -> np.ndarray:
        xs, us, ts = scales
        return np.concatenate([(X / xs[:, None]).ravel(order="F"), (U / us[:, None]).ravel(order="F"),
                               Xf / xs, [tf / ts]])

    def _unpack(self, w: np.ndarray, scales):
        nx, nu, n = self.ocp.n_x, self.ocp.n_u, self.nodes
        nX, nU = self._layout
        xs, us, ts = scales
        X = w[:nX].reshape((nx, n + 1), order="F") * xs[:, None]
        U = w[nX:nX + nU].reshape((nu, n), order="F") * us[:, None]
        Xf = w[nX + nU:nX + nU + nx] * xs
        return X, U, Xf, float(w[-1] * ts)

    def _bounds(self, ocp: OCP, scales) -> tuple[np.ndarray, np.ndarray]:
        n = self.nodes
        xl, xu = np.array(ocp.x_lb), np.array(ocp.x_ub)
        Xl, Xu = np.tile(xl[:, None], (1, n + 1)), np.tile(xu[:, None], (1, n + 1))
        Xfl, Xfu = xl.copy(), xu.copy()
        for i, v in enumerate(ocp.x0):
            if v is not None:
                Xl[i, 0] = Xu[i, 0] = v
        for i, v in enumerate(ocp.xf):
            if v is not None:
                Xfl[i] = Xfu[i] = v
        Ul = np.tile(np.array(ocp.u_lb)[:, None], (1, n))
        Uu = np.tile(np.array(ocp.u_ub)[:, None], (1, n))
        lo, hi = ocp.tf_bounds
        return self._pack(Xl, Ul, Xfl, lo, scales), self._pack(Xu, Uu, Xfu, hi, scales)

    def times(self, t0: float, tf: float) -> np.ndarray:
        """The n LG times for the interval [t0, tf] (eq. 45 inverted)."""
        return (tf - t0) / 2.0 * self.tau + (tf + t0) / 2.0

    # ---- guess ----------------------------------------------------------------------------
    def _guess(self, ocp: OCP, guess, tf_guess: float | None, scales) -> tuple[np.ndarray, bool]:
        n, nx, nu = self.nodes, ocp.n_x, ocp.n_u
        lo, hi = ocp.tf_bounds
        warm = False
        if tf_guess is None:
            if isinstance(guess, Solution):
                tf_guess = guess.tf
            elif not ocp.free_tf:
                tf_guess = lo
            else:
                tf_guess = 0.5 * (lo + hi) if _finite(hi) else ocp.t0 + 2.0 * (lo - ocp.t0)
        tf_guess = float(np.clip(tf_guess, lo, hi))
        t0 = ocp.t0
        t_all = np.concatenate(([t0], self.times(t0, tf_guess), [tf_guess]))
        if guess is None:
            a = np.array([v if v is not None else (ocp.xf[i] if ocp.xf[i] is not None else
                          _mid(ocp.x_lb[i], ocp.x_ub[i])) for i, v in enumerate(ocp.x0)])
            b = np.array([v if v is not None else a[i] for i, v in enumerate(ocp.xf)])
            s = (t_all - t0) / (tf_guess - t0)
            Xall = a[:, None] + (b - a)[:, None] * s[None, :]
            U = np.tile(np.array([_mid(l, u) for l, u in zip(ocp.u_lb, ocp.u_ub)])[:, None], (1, n))
        elif isinstance(guess, Solution):
            if guess.x.shape[0] != nx or guess.u.shape[0] != nu:
                raise ParameterError("guess Solution has other state/control sizes",
                                     value=(guess.x.shape[0], guess.u.shape[0]), allowed=(nx, nu))
            s_old = guess.t0 + (t_all - t0) / (tf_guess - t0) * (guess.tf - guess.t0)
            Xall = guess.state(s_old)
            Xall[:, -1] = guess.x_f
            Xall[:, 0] = guess.x[:, 0]
            U = guess.control(s_old[1:-1])
            warm = guess.nodes == n and guess._lam_g is not None and guess._lam_g.size == self.n_g
        elif callable(guess):
            Xall, U = np.zeros((nx, n + 2)), np.zeros((nu, n))
            for j, tj in enumerate(t_all):
                xj, uj = guess(float(tj))
                Xall[:, j] = np.reshape(np.asarray(xj, float), nx)
                if 1 <= j <= n:
                    U[:, j - 1] = np.reshape(np.asarray(uj, float), nu)
        else:
            raise ParameterError("guess must be None, a callable t -> (x, u) or a Solution",
                                 value=type(guess).__name__)
        if not (np.all(np.isfinite(Xall)) and np.all(np.isfinite(U))):
            raise ParameterError("guess contains NaN or inf", value="non-finite guess")
        xl, xu = np.array(ocp.x_lb)[:, None], np.array(ocp.x_ub)[:, None]
        Xall = np.clip(Xall, xl, xu)
        U = np.clip(U, np.array(ocp.u_lb)[:, None], np.array(ocp.u_ub)[:, None]) if nu else U
        return self._pack(Xall[:, :-1], U, Xall[:, -1], tf_guess, scales), warm

    # ---- solve ----------------------------------------------------------------------------
    def solve(self, guess=None, *, x0=None, xf=None, x_lb=None, x_ub=None, u_lb=None, u_ub=None,
              t0: float | None = None, tf=None, tf_guess: float | None = None,
              cost_scale: float | None = None, constants=None, raise_on_failure: bool = True) -> Solution:
        """Solve the NLP with new boundary values, bounds, t0/tf, constants or guess; nothing is
        rebuilt (the scales stay the built OCP's; :meth:`solve_ocp` takes another OCP's).

        ``guess``: None (linear from x0 to xf, controls mid-bound), a callable t -> (x, u) or a
        previous :class:`Solution` (interpolated onto these nodes in normalised time; with the
        same node count its multipliers also warm-start IPOPT). Raises :class:`Infeasible` when
        IPOPT reports local infeasibility and :class:`NotConverged` when it stops otherwise
        (one attempt, no retries: :func:`solve` retries), unless ``raise_on_failure`` is False
        (then ``success`` is False).
        """
        changes = {k: v for k, v in dict(x0=x0, xf=xf, x_lb=x_lb, x_ub=x_ub, u_lb=u_lb, u_ub=u_ub, t0=t0, tf=tf,
                                          cost_scale=cost_scale, constants=constants).items() if v is not None}
        ocp = replace(self.ocp, **changes) if changes else self.ocp
        return self._solve(ocp, guess, tf_guess, raise_on_failure, self.scales)

    def solve_ocp(self, ocp: OCP, guess=None, *, tf_guess: float | None = None,
                  raise_on_failure: bool = True) -> Solution:
        """Solve ``ocp``, of this transcription's structure (:func:`transcription`: the same
        callables, sizes and number of constants), with all its numbers and its own scales;
        nothing is rebuilt. ``guess`` and failures as in :meth:`solve`."""
        if _structure_key(ocp, self.nodes, self.options) != _structure_key(self.ocp, self.nodes, self.options):
            raise ParameterError("ocp differs in structure from the transcription's",
                                 hint="gpm.transcription(ocp, nodes) gives (and caches) the one for it")
        return self._solve(ocp, guess, tf_guess, raise_on_failure, _scales(ocp))

    def _solve(self, ocp: OCP, guess, tf_guess, raise_on_failure: bool, scales) -> Solution:
        if len(ocp.constants) != len(self.ocp.constants):
            raise ParameterError("OCP.constants has the wrong length", value=len(ocp.constants),
                                 allowed=len(self.ocp.constants))
        lbw, ubw = self._bounds(ocp, scales)
        w0, warm = self._guess(ocp, guess, tf_guess, scales)
        P = self._parameters(ocp, 1.0, scales)
        scale = ocp.cost_scale if ocp.cost_scale is not None else self._auto_cost_scale(w0, P)
        P[1] = scale
        args = dict(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0, p=P)
        solver = self._solver
        if warm:
            if self._warm_solver is None:
                self._warm_solver = ca.nlpsol("gpm_warm", "ipopt", self._nlp,
                                              {**self.options.casadi_options(warm=True), **self._derivatives})
            solver = self._warm_solver
            ratio = guess._cost_scale / scale
            args.update(lam_x0=guess._lam_x * ratio, lam_g0=guess._lam_g * ratio)
        t_start = time.perf_counter()
        try:
            res = solver(**args)
        except RuntimeError as exc:   # an evaluation error inside CasADi/IPOPT
            raise NotConverged("optimal-control problem not solved: CasADi/IPOPT error",
                               status="casadi_error", value=str(exc).splitlines()[-1][:200]) from exc
        solve_time = time.perf_counter() - t_start
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", 0))
        w_opt = np.asarray(res["x"], float).ravel()
        g_val = np.asarray(res["g"], float).ravel()
        viol = max(float(np.max(np.abs(g_val), initial=0.0)),
                   float(np.max(np.maximum(lbw - w_opt, 0.0), initial=0.0)),
                   float(np.max(np.maximum(w_opt - ubw, 0.0), initial=0.0)))
        finite = bool(np.all(np.isfinite(w_opt)) and np.isfinite(float(res["f"])))
        success = status in _SUCCESS and finite
        if not success and raise_on_failure:
            binding = self._binding(ocp, w_opt, g_val, lbw, ubw, scales) if finite else None
            raise _failure(status, iterations, binding, viol if finite else math.nan,
                           self.options.feasibility_tol, ("the given guess" if guess is not None else "the linear guess",))
        return self._solution(ocp, w_opt, res, P, success, status, iterations, solve_time, viol, scales)

    def _auto_cost_scale(self, w0: np.ndarray, P: np.ndarray) -> float:
        """|J| at the guess, or at the guess moved by one scale unit where that is zero (P with cost scale 1)."""
        for w in (w0, w0 + np.where(np.arange(self.n_w) < self.n_w - 1, 1.0, 0.0)):
            j = abs(float(self._J(w, P)))
            if math.isfinite(j) and j > 1e-300:
                return j
        return 1.0

    def _binding(self, ocp: OCP, w: np.ndarray, g: np.ndarray, lbw, ubw, scales) -> str | None:
        """Which bounds are active and which constraints are violated at the final iterate."""
        if not np.all(np.isfinite(w)):
            return None
        n, nx, nu = self.nodes, ocp.n_x, ocp.n_u
        X, U, Xf, tf = self._unpack(w, scales)
        x_scale, u_scale, _ = scales
        parts = []
        for j in range(nu):
            for name, bound in (("u_ub", ocp.u_ub[j]), ("u_lb", ocp.u_lb[j])):
                if not _finite(bound):
                    continue
                tol = 1e-5 * max(u_scale[j], abs(bound))
                k = int(np.sum(np.abs(U[j] - bound) <= tol))
                if k:
                    where = "all nodes" if k == n else f"{k} of {n} nodes"
                    parts.append(f"u[{j}] at {name} ({bound:g}) at {where}")
        for i in range(nx):
            for name, bound in (("x_ub", ocp.x_ub[i]), ("x_lb", ocp.x_lb[i])):
                if not _finite(bound):
                    continue
                tol = 1e-5 * max(x_scale[i], abs(bound))
                k = int(np.sum(np.abs(X[i, 1:] - bound) <= tol))
                if k:
                    parts.append(f"x[{i}] at {name} ({bound:g}) at {k} of {n} nodes")
        if ocp.free_tf:
            lo, hi = ocp.tf_bounds
            if _finite(hi) and abs(tf - hi) <= 1e-6 * abs(hi):
                parts.append(f"tf at its upper bound ({hi:g})")
            elif abs(tf - lo) <= 1e-6 * max(abs(lo), 1.0):
                parts.append(f"tf at its lower bound ({lo:g})")
        quad = g[-nx:]
        coll = np.abs(g[:-nx]).reshape((nx, n), order="F") if n * nx else np.zeros((nx, 0))
        tol = self.options.feasibility_tol
        for i in range(nx):
            if abs(quad[i]) > tol:
                parts.append(f"terminal x[{i}] (eq. 55) off by {quad[i] * x_scale[i]:.3g}")
        for i in range(nx):
            k = int(np.sum(coll[i] > tol))
            if k:
                parts.append(f"dynamics of x[{i}] (eq. 53) violated at {k} of {n} nodes")
        return "; ".join(parts) if parts else None

    def _solution(self, ocp, w_opt, res, P, success, status, iterations, solve_time, viol, scales):
        n, nx = self.nodes, ocp.n_x
        X, U, Xf, tf = self._unpack(w_opt, scales)
        lam_g = np.asarray(res["lam_g"], float).ravel()
        scale = float(P[1])
        lam_c, lam_t0, lam_tf = gauss_costates(lam_g, self.D, self.w, nx, n, scale, scales[0])
        t0 = ocp.t0
        tk = self.times(t0, tf)
        P1 = P.copy()
        P1[1] = 1.0
        sol = Solution(
            objective=float(self._J(w_opt, P1)), t0=t0, tf=tf,
            t=np.concatenate(([t0], tk, [tf])), x=np.column_stack([X, Xf]), u=U,
            costate=lam_c, costate_times=tk, costate_t0=lam_t0, costate_tf=lam_tf,
            success=success, status=status, iterations=iterations, solve_time=solve_time,
            max_violation=viol, nodes=n, tau=self.tau.copy(),
            _lam_x=np.asarray(res["lam_x"], float).ravel(), _lam_g=lam_g, _cost_scale=scale,
            mesh=Mesh((-1.0, 1.0), (n,)), u_periodic=ocp.u_periodic)
        return sol


def _failure(status: str, iterations: int, binding: str | None, viol: float, feas_tol: float,
             attempts: Sequence[str]) -> Infeasible | NotConverged:
    """The exception for a failed solve: :class:`Infeasible` only where IPOPT proved local
    infeasibility (``Infeasible_Problem_Detected``), :class:`NotConverged` otherwise."""
    tried = "; tried " + ", ".join(attempts) if attempts else ""
    common = dict(status=status, binding=binding, value=float(f"{viol:.3g}") if math.isfinite(viol) else "NaN",
                  allowed=f"<= {feas_tol:g}")
    where = f"IPOPT {status} after {iterations} iterations" + (f", binding: {binding}" if binding else "")
    if status == "Infeasible_Problem_Detected":
        exc = Infeasible(f"optimal-control problem infeasible: {where}{tried}; max scaled constraint violation",
                         hint="check boundary values against bounds and tf", **common)
        exc.attempts = tuple(attempts)
        return exc
    what = "not solved (NaN or inf in the dynamics or cost)" if status == "Invalid_Number_Detected" else "not converged"
    return NotConverged(f"optimal-control problem {what}: {where}{tried}; max scaled constraint violation",
                        attempts=tuple(attempts), hint="raise SolverOptions.max_iter, refine the mesh or give a guess",
                        **common)


def _mid(lo: float, hi: float) -> float:
    """Mid-bound where both bounds are finite, the finite one where one is, else 0."""
    if _finite(lo) and _finite(hi):
        return 0.5 * (lo + hi)
    if _finite(lo):
        return lo
    if _finite(hi):
        return hi
    return 0.0


# --------------------------------------------------------------------------------------------
# Phases, static parameters, path and event constraints, meshes
# --------------------------------------------------------------------------------------------
def _time_range(owner: str, name: str, value) -> tuple[float, float]:
    """A fixed time (as lo == hi) or a range (lo, hi), finite lo, lo <= hi."""
    items = tuple(value) if isinstance(value, (tuple, list)) else (value, value)
    try:
        lo, hi = (float(v) for v in items)
    except (TypeError, ValueError):
        raise ParameterError(f"{owner}.{name} must be a number or (lo, hi)", value=value) from None
    if math.isnan(lo) or math.isnan(hi) or not math.isfinite(lo) or not lo <= hi:
        raise ParameterError(f"{owner}.{name} must be a finite number or (lo, hi) with lo <= hi", value=value,
                             allowed="lo finite, lo <= hi <= inf")
    return lo, hi


def _callable_or_none(owner: str, name: str, value) -> None:
    if value is not None and not callable(value):
        raise ParameterError(f"{owner}.{name} must be callable or None", value=value)


@dataclass(frozen=True)
class Phase(_Arc):
    """One phase of a multi-phase problem: an :class:`_Arc`, x' = f(x, u, p, t) on [t0, tf] (eqs.
    43-44 with the static parameters p of the :class:`Problem`).

    ``dynamics(x, u, p, t)``, ``running_cost(x, u, p, t)`` (the integrand g) and
    ``terminal_cost(x0, xf, t0, tf, p)`` (Phi) as in :class:`OCP`, with p appended. ``t0`` and
    ``tf`` are numbers (fixed) or ``(lo, hi)`` (free); ``duration`` bounds tf - t0.
    ``path(x, u, p, t)`` returns ``n_path`` components kept in ``[path_lb, path_ub]`` at every
    collocation point (default ``(-inf, 0]``); ``events(x0, xf, t0, tf, p)`` returns
    ``n_events`` components kept in ``[event_lb, event_ub]`` (default ``= 0``). ``mesh`` is the
    initial mesh (default: one interval of the ``nodes`` given to :func:`solve_problem`).
    """

    t0: float | tuple[float, float] = 0.0
    tf: float | tuple[float, float] = 1.0
    duration: tuple[float, float] = (0.0, math.inf)
    path: Callable[..., Any] | None = None
    n_path: int = 0
    path_lb: Sequence[float] | None = None
    path_ub: Sequence[float] | None = None
    events: Callable[..., Any] | None = None
    n_events: int = 0
    event_lb: Sequence[float] | None = None
    event_ub: Sequence[float] | None = None
    mesh: Mesh | None = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        own = "Phase"
        self._check_arc((("n_path", 0), ("n_events", 0)))
        for name in ("path", "events"):
            _callable_or_none(own, name, getattr(self, name))
        for fn, n, name in ((self.path, self.n_path, "path"), (self.events, self.n_events, "events")):
            if (fn is None) != (n == 0):
                raise ParameterError(f"Phase.{name} and Phase.n_{name} go together", value=(fn, n),
                                     allowed=f"a callable with n_{name} >= 1, or None with 0")
        set_("t0", _time_range(own, "t0", self.t0))
        set_("tf", _time_range(own, "tf", self.tf))
        d = _time_range(own, "duration", self.duration)
        if d[0] < 0.0:
            raise ParameterError("Phase.duration must be non-negative", value=self.duration, allowed="0 <= lo <= hi")
        set_("duration", d)
        if self.tf[1] < self.t0[0] + d[0] or self.tf[0] > self.t0[1] + d[1]:
            raise ParameterError("Phase tf cannot follow t0 by the allowed duration", value=(self.t0, self.tf, d),
                                 allowed="t0 + duration overlapping tf")
        for name, n, lo_default, hi_default in (("path", self.n_path, -math.inf, 0.0), ("event", self.n_events, 0.0, 0.0)):
            lo, hi = _bounds_pair(own, name, getattr(self, f"{name}_lb"), getattr(self, f"{name}_ub"), n,
                                  lo_default, hi_default)
            set_(f"{name}_lb", lo)
            set_(f"{name}_ub", hi)
        if self.mesh is not None and not isinstance(self.mesh, Mesh):
            raise ParameterError("Phase.mesh must be a Mesh or None", value=type(self.mesh).__name__)

    @property
    def scales(self) -> tuple[np.ndarray, np.ndarray, float]:
        """x_scale, u_scale (given, else from the bounds) and the phase's time scale."""
        xs, us = self.state_control_scales
        ts = max([abs(v) for v in (*self.t0, *self.tf) if _finite(v)], default=0.0)
        return xs, us, ts if ts > 0.0 else 1.0


@dataclass(frozen=True, eq=False)
class PhaseGuess:
    """A phase's guess as GPOPS-II takes it: the times ``time`` (rising; the first and last are the
    guessed t0 and tf), the state at them (``state``, n_x x len(time)) and the control
    (``control``, n_u x len(time); None for a phase without controls), interpolated linearly
    onto the collocation points."""

    time: np.ndarray
    state: np.ndarray
    control: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.time, float).ravel()
        x = np.atleast_2d(np.asarray(self.state, float))
        if t.size < 2 or np.any(np.diff(t) <= 0.0) or not np.all(np.isfinite(t)):
            raise ParameterError("PhaseGuess.time must hold at least two rising finite times", value=t[:5])
        if x.shape[1] != t.size:
            raise ParameterError("PhaseGuess.state needs one column per time", value=x.shape, allowed=f"(n_x, {t.size})")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "state", x)
        if self.control is not None:
            u = np.atleast_2d(np.asarray(self.control, float))
            if u.shape[1] != t.size:
                raise ParameterError("PhaseGuess.control needs one column per time", value=u.shape,
                                     allowed=f"(n_u, {t.size})")
            object.__setattr__(self, "control", u)

    def at(self, t: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``rows`` (state or control) interpolated at the times ``t`` (held beyond the ends)."""
        return np.vstack([np.interp(t, self.time, r) for r in rows]) if rows.size else np.zeros((0, np.size(t)))


@dataclass(frozen=True)
class PhaseLink:
    """Phase ``b`` starts where phase ``a`` ends: x0_b[i] = xf_a[i] for i in ``states`` (all
    when None) and, where ``time``, t0_b = tf_a (the linkage constraints of a multi-phase problem)."""

    a: int
    b: int
    states: tuple[int, ...] | None = None
    time: bool = True


@dataclass(frozen=True)
class Problem:
    """A multi-phase optimal-control problem solved as one NLP: J = sum over phases of
    Phi_i + int g_i, the phases joined by ``links`` (default: each phase continues the previous
    one in every state and in time; pass ``()`` for none), ``n_p`` static parameters p in
    ``[p_lb, p_ub]`` seen by every phase's callables. ``p_scale`` and ``p_guess`` default to
    the bound magnitudes and the mid-bound; ``cost_scale`` as in :class:`OCP`."""

    phases: Sequence[Phase]
    n_p: int = 0
    p_lb: Sequence[float] | None = None
    p_ub: Sequence[float] | None = None
    p_scale: Sequence[float] | None = None
    p_guess: Sequence[float] | None = None
    links: Sequence[PhaseLink] | None = None
    cost_scale: float | None = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        phases = tuple(self.phases)
        if not phases or not all(isinstance(ph, Phase) for ph in phases):
            raise ParameterError("Problem.phases must be a non-empty list of Phase", value=self.phases)
        set_("phases", phases)
        if isinstance(self.n_p, bool) or not isinstance(self.n_p, (int, np.integer)) or self.n_p < 0:
            raise ParameterError("Problem.n_p must be an integer", value=self.n_p, allowed=">= 0")
        n_p, inf = int(self.n_p), math.inf
        set_("n_p", n_p)
        set_("p_lb", _vec("p_lb", self.p_lb, n_p, allow_none_items=False, default=(-inf,) * n_p, owner="Problem"))
        set_("p_ub", _vec("p_ub", self.p_ub, n_p, allow_none_items=False, default=(inf,) * n_p, owner="Problem"))
        for i, (a, b) in enumerate(zip(self.p_lb, self.p_ub)):
            if a > b or a == inf or b == -inf:
                raise ParameterError(f"Problem.p_lb[{i}] exceeds Problem.p_ub[{i}]", value=(a, b), allowed="lb <= ub")
        ps = _vec("p_scale", self.p_scale, n_p, allow_none_items=False, owner="Problem")
        if ps is not None and not all(0.0 < s < inf for s in ps):
            raise ParameterError("Problem.p_scale must be positive and finite", value=ps, allowed="0 < scale < inf")
        set_("p_scale", ps)
        pg = _vec("p_guess", self.p_guess, n_p, allow_none_items=False, owner="Problem")
        set_("p_guess", pg if pg is not None else tuple(_mid(a, b) for a, b in zip(self.p_lb, self.p_ub)))
        if self.links is None:
            links = tuple(PhaseLink(i, i + 1) for i in range(len(phases) - 1))
        else:
            links = tuple(self.links)
        for ln in links:
            if not isinstance(ln, PhaseLink) or not (0 <= ln.a < len(phases) and 0 <= ln.b < len(phases)) or ln.a == ln.b:
                raise ParameterError("Problem.links must join two different phases", value=ln,
                                     allowed=f"PhaseLink(a, b) with a != b in [0, {len(phases) - 1}]")
            idx = range(phases[ln.a].n_x) if ln.states is None else ln.states
            if any(not (0 <= i < phases[ln.a].n_x and i < phases[ln.b].n_x) for i in idx):
                raise ParameterError("Problem.links names a state one of its phases lacks", value=ln,
                                     allowed=f"indices below {min(phases[ln.a].n_x, phases[ln.b].n_x)}")
        set_("links", links)
        if not any(ph.running_cost is not None or ph.terminal_cost is not None for ph in phases):
            raise ParameterError("Problem has no cost", allowed="running_cost and/or terminal_cost in a phase")
        if self.cost_scale is not None and not 0.0 < float(self.cost_scale) < inf:
            raise ParameterError("Problem.cost_scale must be positive and finite", value=self.cost_scale,
                                 allowed="0 < cost_scale < inf")
        for i, ph in enumerate(phases):
            _phase_functions(ph, n_p, i)     # checks the callables' output sizes

    @property
    def p_scales(self) -> np.ndarray:
        return np.asarray(self.p_scale, float) if self.p_scale is not None else _scale_from_bounds(self.p_lb, self.p_ub)


def _phase_functions(ph: Phase, n_p: int, index: int = 0) -> tuple[dict, type]:
    """CasADi Functions f, g (x, u, p, t), phi and e (x0, xf, t0, tf, p), c (x, u, p, t) of a
    phase, SX where the callables allow it, MX otherwise; made once per callables and sizes (a
    problem checks them when it is made, a transcription uses them, a new mesh or bound makes a
    new problem of the same phases)."""
    return _functions_of(ph.dynamics, ph.running_cost, ph.terminal_cost, ph.path, ph.events, ph.n_x, ph.n_u,
                         ph.n_path, ph.n_events, n_p, index)


@lru_cache(maxsize=256)
def _functions_of(dynamics, running_cost, terminal_cost, path, events, n_x: int, n_u: int, n_path: int, n_events: int,
                  n_p: int, index: int) -> tuple[dict, type]:
    """:func:`_phase_functions` of a phase with these callables and sizes."""
    last = None
    for sym in (ca.SX, ca.MX):
        try:
            x, u, p, t = sym.sym("x", n_x), sym.sym("u", n_u), sym.sym("p", n_p), sym.sym("t")
            x0, xf, t0, tf = sym.sym("x0", n_x), sym.sym("xf", n_x), sym.sym("t0"), sym.sym("tf")
            what = f"phases[{index}]"
            fx = _as_column(dynamics(x, u, p, t), n_x, f"{what}.dynamics")
            gx = _as_column(running_cost(x, u, p, t), 1, f"{what}.running_cost") if running_cost else sym(1, 1)
            phi = (_as_column(terminal_cost(x0, xf, t0, tf, p), 1, f"{what}.terminal_cost")
                   if terminal_cost else sym(1, 1))
            cx = _as_column(path(x, u, p, t), n_path, f"{what}.path") if path else sym(0, 1)
            ex = _as_column(events(x0, xf, t0, tf, p), n_events, f"{what}.events") if events else sym(0, 1)
            return ({"f": ca.Function("f", [x, u, p, t], [fx]), "g": ca.Function("g", [x, u, p, t], [gx]),
                     "c": ca.Function("c", [x, u, p, t], [cx]),
                     "phi": ca.Function("phi", [x0, xf, t0, tf, p], [phi]),
                     "e": ca.Function("e", [x0, xf, t0, tf, p], [ex])}, sym)
        except ParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - the callable may not take SX; try MX
            last = exc
    raise ParameterError("Phase callables cannot be evaluated on CasADi symbols",
                         value=repr(last), hint="write them with casadi/operator arithmetic")


def _node_functions(fn: dict, ph: Phase, n_p: int, scales, p_scale: np.ndarray,
                    path_scale: np.ndarray) -> tuple[ca.Function, ca.Function]:
    """The derivatives at one LG point of a mesh NLP (:class:`MeshTranscription`), in its scaled
    variables ``z = [x, u, p, t0, tf]``, ``q = [b_k, b_k+1, tau]`` placing it in its interval:

    - ``jac(z, w, q)``: the Jacobian of its nonlinear rows, those of its collocation (``half f /
      x_scale``), the quadrature's share (the same times its weight ``w``) and of its path rows
      (``-c / path_scale``), stacked;
    - ``hess(z, m, s_g, m_c, q)``: the Hessian of its share of the Lagrangian, ``half (s_g g - (m /
      x_scale) . f) + (m_c / path_scale) . c``, with its collocation and quadrature rows'
      multipliers combined in ``m``, the cost's weight ``s_g`` and its path rows' multipliers ``m_c``.
    """
    nx, nu = ph.n_x, ph.n_u
    xs, us, ts = scales
    z, q, weight = ca.SX.sym("z", nx + nu + n_p + 2), ca.SX.sym("q", 3), ca.SX.sym("w")
    m, s_g, m_c = ca.SX.sym("m", nx), ca.SX.sym("s_g"), ca.SX.sym("m_c", ph.n_path)
    x, u = z[:nx] * ca.DM(xs), z[nx:nx + nu] * ca.DM(us)
    p = z[nx + nu:nx + nu + n_p] * ca.DM(p_scale) if n_p else ca.SX(0, 1)
    t0, tf = z[-2] * ts, z[-1] * ts
    half = (tf - t0) / 2.0 * (q[1] - q[0]) / 2.0
    t = t0 + (tf - t0) * (q[0] + (q[1] - q[0]) * (q[2] + 1.0) / 2.0 + 1.0) / 2.0
    dynamics = half * fn["f"](x, u, p, t) / ca.DM(xs)
    path = fn["c"](x, u, p, t) / ca.DM(path_scale) if ph.n_path else ca.SX(0, 1)
    rows = ca.jacobian(dynamics, z)
    jac = ca.Function("node_jacobian", [z, weight, q], [ca.vertcat(rows, weight * rows, -ca.jacobian(path, z))])
    share = half * s_g * fn["g"](x, u, p, t) - ca.dot(m, dynamics) + ca.dot(m_c, path)
    return jac, ca.Function("node_hessian", [z, m, s_g, m_c, q], [ca.hessian(share, z)[0]])


def _mesh_taus(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Global tau of the state columns (each interval's start and LG points, then +1) and of the LG points."""
    cols, lg = [], []
    for lo, hi, n in zip(mesh.boundaries, mesh.boundaries[1:], mesh.nodes):
        tau, _ = lg_nodes(n)
        g = lo + 0.5 * (hi - lo) * (tau + 1.0)
        cols.extend([lo, *g])
        lg.extend(g)
    cols.append(1.0)
    return np.asarray(cols), np.asarray(lg)


_BUILDS = [0]


def build_count() -> int:
    """How many NLPs (:class:`Transcription` or :class:`MeshTranscription`) this process has built."""
    return _BUILDS[0]


@dataclass(frozen=True, eq=False)
class ProblemSolution:
    """Result of a multi-phase solve: the total ``objective``, one :class:`Solution` per phase
    (``phases[i].objective`` is that phase's share, ``phases[i].mesh`` its final mesh), the
    static ``parameters``, IPOPT's ``status`` and ``iterations`` of the successful attempt and
    the ``attempts`` made (guess: status)."""

    objective: float
    phases: tuple[Solution, ...]
    parameters: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float
    max_violation: float
    attempts: tuple[str, ...]


class MeshTranscription:
    """The NLP of a :class:`Problem` on one mesh per phase, ready to solve.

    Per phase and mesh interval k (global tau in [b_k, b_k+1], n_k LG points), the state is the
    Lagrange polynomial through the interval's start and its LG points (eq. 48), collocated
    with eq. (52)'s matrix (eq. 53); the quadrature of eq. (55) carries the state to the next
    interval's start (state continuity at the boundaries) or to X_f. dt/dtau_local is
    (tf - t0)/2 (b_k+1 - b_k)/2. Path constraints hold at every LG point, event constraints on
    (X_0, X_f, t0, tf, p), the duration tf - t0 in its bounds, links tie phases. Decision
    vector (scaled): per phase [X columns, U, X_f, t0, tf], then p. Bounds, boundary values,
    times and the parameters' bounds are NLP bounds, the cost scale and the mesh boundaries NLP
    parameters: the NLP depends only on the structure (callables, sizes, scales, node counts).
    """

    def __init__(self, problem: Problem, meshes: Sequence[Mesh], options: SolverOptions | None = None):
        options = SolverOptions() if options is None else options
        if not isinstance(options, SolverOptions):
            raise ParameterError("options must be a SolverOptions", value=options)
        meshes = tuple(meshes)
        if len(meshes) != len(problem.phases) or not all(isinstance(m, Mesh) for m in meshes):
            raise ParameterError("one Mesh per phase needed", value=len(meshes), allowed=len(problem.phases))
        t_start = time.perf_counter()
        self.problem, self.meshes, self.options = problem, meshes, options
        funcs = [_phase_functions(ph, problem.n_p, i) for i, ph in enumerate(problem.phases)]
        sym = ca.MX if any(s is ca.MX for _, s in funcs) else ca.SX
        self.funcs = [f for f, _ in funcs]
        self.scales = [ph.scales for ph in problem.phases]
        self.p_scale = problem.p_scales
        n_p = problem.n_p
        # layout
        self._layout, offset = [], 0
        for ph, m in zip(problem.phases, meshes):
            ncol, nlg = m.total_nodes + m.intervals, m.total_nodes
            sizes = dict(X=ph.n_x * ncol, U=ph.n_u * nlg, Xf=ph.n_x, t0=1, tf=1)
            lay = {}
            for k, v in sizes.items():
                lay[k] = (offset, offset + v)
                offset += v
            lay["ncol"], lay["nlg"] = ncol, nlg
            self._layout.append(lay)
        self._p_slice = (offset, offset + n_p)
        self.n_w = offset + n_p
        n_P = 1 + sum(m.intervals + 1 for m in meshes)
        w, P = sym.sym("w", self.n_w), sym.sym("P", n_P)
        pvar = w[offset:offset + n_p] * ca.DM(self.p_scale) if n_p else sym(0, 1)
        g_rows, self._rows, J_total, J_phase, Pk = [], [], 0, [], 1
        boundary = []  # the terms off the LG points: (None, a terminal cost), (event rows, their nonlinear part)
        row = 0
        ends = []
        for i, (ph, m, lay, fn, (xs_np, us_np, ts)) in enumerate(zip(problem.phases, meshes, self._layout,
                                                                     self.funcs, self.scales)):
            nx, nu = ph.n_x, ph.n_u
            xs, us = ca.DM(xs_np), ca.DM(us_np)
            X = ca.reshape(w[slice(*lay["X"])], nx, lay["ncol"]) * ca.repmat(xs, 1, lay["ncol"])
            U = (ca.reshape(w[slice(*lay["U"])], nu, lay["nlg"]) * ca.repmat(us, 1, lay["nlg"])
                 if nu else sym(0, lay["nlg"]))
            Xf = w[slice(*lay["Xf"])] * xs
            t0, tf = w[lay["t0"][0]] * ts, w[lay["tf"][0]] * ts
            b = P[Pk:Pk + m.intervals + 1]
            Pk += m.intervals + 1
            J_i, col, uc, rows_i, path = 0, 0, 0, [], []
            for k, n in enumerate(m.nodes):
                tau, wk = lg_nodes(n)
                D = ca.DM(differentiation_matrix(n))
                half = (tf - t0) / 2.0 * (b[k + 1] - b[k]) / 2.0
                tk = t0 + (tf - t0) * (b[k] + (b[k + 1] - b[k]) * (ca.DM(tau).T + 1.0) / 2.0 + 1.0) / 2.0
                Xk, Uk = X[:, col:col + n + 1], U[:, uc:uc + n]
                end = X[:, col + n + 1] if k + 1 < m.intervals else Xf
                F = fn["f"].map(n)(Xk[:, 1:], Uk, pvar, tk)
                xsn = ca.repmat(xs, 1, n)
                # eq. (53) and eq. (55), each as its linear part minus its nonlinear part
                g_rows += [(ca.vec(ca.mtimes(Xk, D.T) / xsn), ca.vec(half * F / xsn)),
                           ((end - Xk[:, 0]) / xs, half * ca.mtimes(F, ca.DM(wk)) / xs)]
                rows_i.append((row, row + nx * n, row + nx * n + nx))
                row += nx * n + nx
                if ph.running_cost is not None:
                    J_i = J_i + half * ca.mtimes(fn["g"].map(n)(Xk[:, 1:], Uk, pvar, tk), ca.DM(wk))  # eq. (56)
                if ph.n_path:
                    path.append(fn["c"].map(n)(Xk[:, 1:], Uk, pvar, tk))
                col, uc = col + n + 1, uc + n
            X0 = X[:, 0]
            if ph.terminal_cost is not None:
                phi = fn["phi"](X0, Xf, t0, tf, pvar)
                J_i = J_i + phi
                boundary.append((None, phi))
            J_phase.append(J_i)
            J_total = J_total + J_i
            cs = _scale_from_bounds(ph.path_lb, ph.path_ub)
            es = _scale_from_bounds(ph.event_lb, ph.event_ub)
            extra = {}
            if ph.n_path:
                Cm = ca.horzcat(*path) / ca.repmat(ca.DM(cs), 1, lay["nlg"])
                g_rows.append((None, -ca.vec(Cm)))
                extra["path"] = (row, row + ph.n_path * lay["nlg"])
                row += ph.n_path * lay["nlg"]
            if ph.n_events:
                g_rows.append((None, -fn["e"](X0, Xf, t0, tf, pvar) / ca.DM(es)))
                extra["events"] = (row, row + ph.n_events)
                boundary.append((extra["events"], g_rows[-1][1]))
                row += ph.n_events
            g_rows.append(((tf - t0) / ts, None))
            extra["duration"] = (row, row + 1)
            row += 1
            self._rows.append((rows_i, extra, cs, es))
            ends.append((X0, Xf, t0, tf))
        self._link_rows = (row, row)
        for ln in problem.links:
            idx = list(range(problem.phases[ln.a].n_x)) if ln.states is None else list(ln.states)
            xs_a = self.scales[ln.a][0]
            if idx:
                g_rows.append(((ends[ln.b][0][idx] - ends[ln.a][1][idx]) / ca.DM(xs_a[idx]), None))
                row += len(idx)
            if ln.time:
                g_rows.append(((ends[ln.b][2] - ends[ln.a][3]) / max(self.scales[ln.a][2], self.scales[ln.b][2]), None))
                row += 1
        self._link_rows = (self._link_rows[0], row)
        # every row is (linear part, nonlinear part): g = linear - nonlinear (either may be absent)
        parts = [(lin if lin is not None else sym.zeros(non.numel()), non if non is not None else sym.zeros(lin.numel()))
                 for lin, non in g_rows]
        linear = ca.vertcat(*[lin for lin, _ in parts])
        g = linear - ca.vertcat(*[non for _, non in parts])
        self.n_g = row
        nlp = {"x": w, "p": P, "f": J_total / P[0], "g": g}
        self._nlp = nlp
        exact = _exact_hessian(options)
        self._derivatives = (self._node_derivatives(nlp, linear, boundary, exact) if sym is ca.SX
                             else _derivatives(nlp, linear, [non for _, non in parts], exact))
        self._variants: dict[SolverOptions, dict] = {}  # with_options's solvers, by options (copies share it)
        self._lazy: dict[str, Any] = {}  # what is made on first use, for every copy (remeshed, with_options)
        self._solvers: dict[str, Any] = {"default": ca.nlpsol("gpm_mesh", "ipopt", nlp,
                                                              {**options.casadi_options(), **self._derivatives})}
        self._variants[options] = self._solvers
        self._J = ca.Function("J", [w, P], [J_total])
        self._J_phase = ca.Function("Jp", [w, P], [ca.vertcat(*[sym(1, 1) if isinstance(j, int) else j
                                                                   for j in J_phase])])
        self._grids = [[(lg_nodes(n)[1], differentiation_matrix(n)) for n in m.nodes] for m in meshes]
        self._taus = [_mesh_taus(m) for m in meshes]
        _BUILDS[0] += 1
        self.build_time = time.perf_counter() - t_start

    def _node_derivatives(self, nlp: dict, linear, boundary: list, exact_hessian: bool) -> dict:
        """IPOPT's derivative functions (as :func:`_derivatives` gives them) taken node by node: per
        phase, the derivatives of one LG point's nonlinear rows and of its share of the Lagrangian
        (:func:`_node_functions`, differentiated once) mapped over the phase's points and summed
        into place; the linear part's Jacobian and the terms off the points (terminal costs, events:
        ``boundary``) differentiated as expressions. The same derivatives as those of the whole
        graph (to rounding), without differentiating or copying it: MX functions calling the
        points' SX ones."""
        w, P, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        x, p = ca.MX.sym("x", self.n_w), ca.MX.sym("p", P.numel())
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.n_g)
        jac_blocks, hess_blocks, rows, cols, Pk = [], [], [], [], 1
        for ph, m, lay, fn, sc, (rows_i, extra, cs, _) in zip(self.problem.phases, self.meshes, self._layout, self.funcs,
                                                               self.scales, self._rows):
            nx, nu, n_c = ph.n_x, ph.n_u, ph.n_path
            shared = [*range(*self._p_slice), lay["t0"][0], lay["tf"][0]]
            z, dyn, quad, path, ends, weight, tau = [], [], [], [], [], [], []
            col = uc = 0
            for k, n in enumerate(m.nodes):
                tau_k, wk = lg_nodes(n)
                first, last, _ = rows_i[k]
                for j in range(n):
                    z += ([lay["X"][0] + (col + 1 + j) * nx + s for s in range(nx)]
                          + [lay["U"][0] + (uc + j) * nu + r for r in range(nu)] + shared)
                    dyn.append(list(range(first + j * nx, first + (j + 1) * nx)))
                    quad.append(list(range(last, last + nx)))
                    path.append(list(range(extra["path"][0] + (uc + j) * n_c, extra["path"][0] + (uc + j + 1) * n_c))
                                if n_c else [])
                    ends += [Pk + k, Pk + k + 1]
                weight += list(wk)
                tau += list(tau_k)
                col, uc = col + n + 1, uc + n
            Pk += m.intervals + 1
            N, dz = len(weight), len(z) // len(weight)
            wk = ca.DM(weight).T
            Z, Q = ca.reshape(x[z], dz, N), ca.vertcat(ca.reshape(p[ends], 2, N), ca.DM(tau).T)
            jac, hess = _node_functions(fn, ph, self.problem.n_p, sc, self.p_scale, cs)
            jac_blocks += ca.horzsplit(jac.map(N)(Z, wk, Q), dz)
            rows += [r for a, b, c in zip(dyn, quad, path) for r in (*a, *b, *c)]
            cols += z
            if exact_hessian:
                flat = lambda idx: [r for i in idx for r in i]  # noqa: E731
                mult = ca.reshape(lam_g[flat(dyn)], nx, N) + ca.reshape(lam_g[flat(quad)], nx, N) * ca.repmat(wk, nx, 1)
                hess_blocks += ca.horzsplit(hess.map(N)(Z, mult, lam_f / p[0] * wk,
                                                        ca.reshape(lam_g[flat(path)], n_c, N) if n_c else ca.MX(0, N), Q), dz)
        spread = lambda index, n: ca.DM(ca.Sparsity.triplet(len(index), n, list(range(len(index))), index), 1.0)  # noqa: E731
        on_rows, on_cols = spread(rows, self.n_g), spread(cols, self.n_w)
        events = [(r, term) for r, term in boundary if r is not None]
        off = ca.jacobian(linear, w)
        if events:
            event_rows = [i for (a, b), _ in events for i in range(a, b)]
            off = off - ca.mtimes(spread(event_rows, self.n_g).T, ca.jacobian(ca.vertcat(*[t for _, t in events]), w))
        jac = ca.Function("off_nodes", [w, P], [off])(x, p) - ca.mtimes(on_rows.T, ca.mtimes(ca.diagcat(*jac_blocks), on_cols))
        out = {"grad_f": ca.Function("nlp_grad_f", [w, P], [f, ca.gradient(f, w)], ["x", "p"], ["f", "grad_f_x"]),
               "jac_g": ca.Function("nlp_jac_g", [x, p], [ca.Function("g", [w, P], [g])(x, p), jac], ["x", "p"],
                                    ["g", "jac_g_x"])}
        if not exact_hessian:
            return out
        hess = ca.mtimes(on_cols.T, ca.mtimes(ca.diagcat(*hess_blocks), on_cols))
        if boundary:
            lf, lg = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self.n_g)
            rest = sum((lf * term / P[0] if r is None else -ca.dot(lg[r[0]:r[1]], term) for r, term in boundary), ca.SX(0))
            hess = hess + ca.Function("off_nodes_hessian", [w, P, lf, lg], [ca.hessian(rest, w)[0]])(x, p, lam_f, lam_g)
        return {**out, "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(hess)],
                                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}

    @property
    def _sims(self) -> list:
        """Each phase's RK4 simulator for the integrated guess, made on first use (a solve from a
        given guess without fallbacks never needs it), once for this transcription and its copies."""
        if "sims" not in self._lazy:
            self._lazy["sims"] = [_simulator(fn["f"], ph.n_x, ph.n_u, self.problem.n_p, lay["ncol"])
                                  for fn, ph, lay in zip(self.funcs, self.problem.phases, self._layout)]
        return self._lazy["sims"]

    def remeshed(self, meshes: Sequence[Mesh]) -> "MeshTranscription":
        """The same NLP on meshes with the same node counts but other interval boundaries (NLP
        parameters): nothing is rebuilt, the solver objects are shared."""
        meshes = tuple(meshes)
        if tuple(m.nodes for m in meshes) != tuple(m.nodes for m in self.meshes):
            raise ParameterError("remeshed keeps the node counts", value=[m.nodes for m in meshes],
                                 allowed=[m.nodes for m in self.meshes])
        out = copy.copy(self)
        out.meshes = meshes
        out._taus = [_mesh_taus(m) for m in meshes]
        return out

    def with_options(self, options: SolverOptions) -> "MeshTranscription":
        """The same NLP solved with other solver ``options`` whose Hessian is built alike (exact or
        not), on this transcription's meshes: the expressions and their derivatives are shared, and
        so are the IPOPT solvers of each options (made once, for every copy)."""
        if options == self.options:
            return self
        if _exact_hessian(options) != _exact_hessian(self.options):
            raise ParameterError("with_options keeps the Hessian's kind", value=dict(options.ipopt).get("hessian_approximation"))
        solvers = self._variants.get(options)
        if solvers is None:  # made once per options: the solvers read the meshes as NLP parameters
            solvers = self._variants[options] = {
                "default": ca.nlpsol("gpm_mesh", "ipopt", self._nlp, {**options.casadi_options(), **self._derivatives})}
        out = copy.copy(self)  # on this copy's own meshes
        out.options, out._solvers = options, solvers
        return out

    # ---- bounds ---------------------------------------------------------------------------
    def _bounds(self, problem: Problem):
        lbw, ubw = np.empty(self.n_w), np.empty(self.n_w)
        lbg, ubg = np.zeros(self.n_g), np.zeros(self.n_g)
        for ph, lay, (xs, us, ts), (_, extra, cs, es) in zip(problem.phases, self._layout, self.scales, self._rows):
            xl, xu = np.array(ph.x_lb), np.array(ph.x_ub)
            Xl, Xu = np.tile(xl[:, None], (1, lay["ncol"])), np.tile(xu[:, None], (1, lay["ncol"]))
            Xfl, Xfu = xl.copy(), xu.copy()
            for i, v in enumerate(ph.x0):
                if v is not None:
                    Xl[i, 0] = Xu[i, 0] = v
            for i, v in enumerate(ph.xf):
                if v is not None:
                    Xfl[i] = Xfu[i] = v
            for arr, X, Xf_, t, in ((lbw, Xl, Xfl, 0), (ubw, Xu, Xfu, 1)):
                arr[slice(*lay["X"])] = (X / xs[:, None]).ravel(order="F")
                arr[slice(*lay["U"])] = np.tile(np.array(ph.u_lb if t == 0 else ph.u_ub) / us, lay["nlg"])
                arr[slice(*lay["Xf"])] = Xf_ / xs
                arr[lay["t0"][0]] = ph.t0[t] / ts
                arr[lay["tf"][0]] = ph.tf[t] / ts
            if "path" in extra:
                a, b = extra["path"]
                lbg[a:b] = np.tile(np.array(ph.path_lb) / cs, lay["nlg"])
                ubg[a:b] = np.tile(np.array(ph.path_ub) / cs, lay["nlg"])
            if "events" in extra:
                a, b = extra["events"]
                lbg[a:b], ubg[a:b] = np.array(ph.event_lb) / es, np.array(ph.event_ub) / es
            a, _ = extra["duration"]
            lbg[a], ubg[a] = ph.duration[0] / ts, ph.duration[1] / ts
        a, b = self._p_slice
        lbw[a:b] = np.array(problem.p_lb) / self.p_scale
        ubw[a:b] = np.array(problem.p_ub) / self.p_scale
        return lbw, ubw, lbg, ubg

    # ---- guesses --------------------------------------------------------------------------
    def _times_guess(self, problem: Problem, prev_tf: float | None, ph: Phase) -> tuple[float, float]:
        lo, hi = ph.t0
        t0 = lo if lo == hi else (float(np.clip(prev_tf, lo, hi)) if prev_tf is not None else _mid(lo, hi))
        lo, hi = ph.tf
        lo, hi = max(lo, t0 + ph.duration[0]), min(hi, t0 + ph.duration[1])
        if lo >= hi:
            return t0, lo
        tf = 0.5 * (lo + hi) if _finite(hi) else t0 + 2.0 * max(lo - t0, 1.0)
        return t0, tf

    def _phase_guess(self, problem: Problem, i: int, kind: str, user, prev) -> tuple[np.ndarray, np.ndarray, float, float]:
        """X columns (with X_f last) and U for phase i under guess ``kind``: 'linear' (x0 -> xf,
        controls mid-bound), 'integrated' (the dynamics integrated from x0 under those controls,
        RK4, the fixed end components then met by a linear correction: dynamically consistent
        up to that correction) or 'given' (``user``: callable t -> (x, u) over the guessed phase times, a Solution or a
        :class:`PhaseGuess`, which also guesses the phase's t0 and tf)."""
        ph = problem.phases[i]
        p = np.asarray(problem.p_guess, float)
        prev_tf, prev_x = prev if prev is not None else (None, None)
        if isinstance(user, Solution) and kind == "given":
            t0, tf = user.t0, user.tf
        elif isinstance(user, PhaseGuess) and kind == "given":
            t0, tf = float(user.time[0]), float(user.time[-1])
        else:
            t0, tf = self._times_guess(problem, prev_tf, ph)
        tau_cols, tau_lg = self._taus[i]
        t_cols = t0 + (tf - t0) * (tau_cols + 1.0) / 2.0
        t_lg = t0 + (tf - t0) * (tau_lg + 1.0) / 2.0
        nx, nu = ph.n_x, ph.n_u
        if kind == "given":
            if isinstance(user, Solution):
                s = user.t0 + (t_cols - t0) / (tf - t0) * (user.tf - user.t0)
                X = user.state(s)
                X[:, -1] = user.x_f
                U = user.control(user.t0 + (t_lg - t0) / (tf - t0) * (user.tf - user.t0))
            elif isinstance(user, PhaseGuess):
                if user.state.shape[0] != nx or (user.control.shape[0] if user.control is not None else 0) != nu:
                    raise ParameterError(f"PhaseGuess of phase {i} has other state/control sizes",
                                         value=(user.state.shape[0], 0 if user.control is None else user.control.shape[0]),
                                         allowed=(nx, nu))
                X = user.at(t_cols, user.state)
                U = user.at(t_lg, user.control) if nu else np.zeros((0, t_lg.size))
            else:
                X = np.column_stack([np.reshape(np.asarray(user(float(t))[0], float), nx) for t in t_cols])
                U = (np.column_stack([np.reshape(np.asarray(user(float(t))[1], float), nu) for t in t_lg])
                     if nu else np.zeros((0, t_lg.size)))
        else:
            a = np.array([v if v is not None else (prev_x[j] if prev_x is not None and j < prev_x.size else
                          ph.xf[j] if ph.xf[j] is not None else _mid(ph.x_lb[j], ph.x_ub[j]))
                          for j, v in enumerate(ph.x0)])
            bvec = np.array([v if v is not None else a[j] for j, v in enumerate(ph.xf)])
            u_mid = np.array([_mid(lo, hi) for lo, hi in zip(ph.u_lb, ph.u_ub)])
            U = np.tile(u_mid[:, None], (1, t_lg.size))
            s = (t_cols - t0) / (tf - t0)
            X = a[:, None] + (bvec - a)[:, None] * s[None, :]
            if kind == "integrated":
                Xi = _integrate(self._sims[i], a, u_mid, p, t_cols)
                if Xi is not None:
                    fixed = np.array([v is not None for v in ph.xf])
                    corr = np.where(fixed, bvec - Xi[:, -1], 0.0)
                    X = Xi + corr[:, None] * s[None, :]
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
            raise ParameterError("guess contains NaN or inf", value="non-finite guess")
        X = np.clip(X, np.array(ph.x_lb)[:, None], np.array(ph.x_ub)[:, None])
        if nu:
            U = np.clip(U, np.array(ph.u_lb)[:, None], np.array(ph.u_ub)[:, None])
        return X, U, t0, tf

    def _pack(self, parts, p: np.ndarray) -> np.ndarray:
        w = np.empty(self.n_w)
        for (X, U, t0, tf), lay, (xs, us, ts) in zip(parts, self._layout, self.scales):
            w[slice(*lay["X"])] = (X[:, :-1] / xs[:, None]).ravel(order="F")
            w[slice(*lay["U"])] = (U / us[:, None]).ravel(order="F") if U.size else []
            w[slice(*lay["Xf"])] = X[:, -1] / xs
            w[lay["t0"][0]], w[lay["tf"][0]] = t0 / ts, tf / ts
        a, b = self._p_slice
        w[a:b] = p / self.p_scale
        return w

    def _guess(self, problem: Problem, kind: str, guess) -> np.ndarray:
        if isinstance(guess, ProblemSolution):
            users, p = guess.phases, guess.parameters
        elif isinstance(guess, Solution):
            users, p = (guess,), (guess.parameters if guess.parameters is not None else None)
        elif isinstance(guess, PhaseGuess):
            users, p = (guess,), None
        elif guess is None or callable(guess):
            users, p = (guess,) * len(problem.phases), None
        elif isinstance(guess, (list, tuple)):
            users, p = tuple(guess), None
        else:
            raise ParameterError("guess must be None, a callable t -> (x, u), a Solution, a PhaseGuess, a ProblemSolution "
                                 "or one of these per phase", value=type(guess).__name__)
        if len(users) != len(problem.phases):
            raise ParameterError("guess needs one entry per phase", value=len(users), allowed=len(problem.phases))
        p = np.asarray(problem.p_guess if p is None or not len(p) else p, float)
        p = np.clip(p, problem.p_lb, problem.p_ub) if p.size else p
        parts, prev = [], None
        for i in range(len(problem.phases)):
            k = "integrated" if kind == "given" and users[i] is None else kind
            X, U, t0, tf = self._phase_guess(problem, i, k, users[i], prev)
            parts.append((X, U, t0, tf))
            prev = (tf, X[:, -1])
        return self._pack(parts, p)

    def _cost_scale(self, problem: Problem, w0: np.ndarray, P: np.ndarray) -> float:
        if problem.cost_scale is not None:
            return float(problem.cost_scale)
        for w in (w0, w0 + 1.0):
            P1 = P.copy()
            P1[0] = 1.0
            j = abs(float(self._J(w, P1)))
            if math.isfinite(j) and j > 1e-300:
                return j
        return 1.0

    # ---- solve ----------------------------------------------------------------------------
    def solve(self, problem: Problem | None = None, guess=None, *, raise_on_failure: bool = True) -> ProblemSolution:
        """Solve with the numbers of ``problem`` (structurally equal to the built one: other bounds,
        boundary values, times, parameter bounds; default the built problem); nothing is rebuilt.

        Retry ladder, until one converges: the given ``guess`` (if any), the integrated
        (dynamically consistent) guess, the linear guess, then the integrated guess with IPOPT's
        adaptive barrier update (only the first of these without ``SolverOptions.fallbacks``).
        Raises :class:`Infeasible` where IPOPT reported local
        infeasibility, :class:`NotConverged` where every attempt stopped otherwise.
        """
        problem = self.problem if problem is None else problem
        if _problem_key(problem, self.meshes) != _problem_key(self.problem, self.meshes):
            raise ParameterError("problem differs in structure from the transcription's",
                                 hint="build a MeshTranscription for it (solve_problem caches one per structure)")
        return self._ladder(problem, guess, raise_on_failure)

    def _ladder(self, problem: Problem, guess, raise_on_failure: bool) -> ProblemSolution:
        lbw, ubw, lbg, ubg = self._bounds(problem)
        P = np.concatenate([[1.0], *[np.asarray(m.boundaries) for m in self.meshes]])
        rungs = ([("given", "default")] if guess is not None else []) + [
            ("integrated", "default"), ("linear", "default"), ("integrated", "adaptive")]
        if not self.options.fallbacks:
            rungs = rungs[:1]
        attempts, best = [], None
        for kind, solver_name in rungs:
            w0 = self._guess(problem, kind, guess)
            P[0] = self._cost_scale(problem, w0, P)
            res, stats, dt = self._run(solver_name, dict(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=P))
            status = str(stats.get("return_status", "unknown"))
            w = np.asarray(res["x"], float).ravel()
            finite = bool(np.all(np.isfinite(w)) and np.isfinite(float(res["f"])))
            ok = status in _SUCCESS and finite
            label = f"{kind} guess" + (" with the adaptive barrier" if solver_name == "adaptive" else "")
            attempts.append(f"{label}: {status}")
            best = (w, res, P.copy(), status, int(stats.get("iter_count", 0)), dt, finite)
            if ok:
                break
        w, res, P_used, status, iterations, dt, finite = best
        g = np.asarray(res["g"], float).ravel()
        viol = max(float(np.max(np.maximum(lbg - g, 0.0), initial=0.0)), float(np.max(np.maximum(g - ubg, 0.0), initial=0.0)),
                   float(np.max(np.maximum(lbw - w, 0.0), initial=0.0)), float(np.max(np.maximum(w - ubw, 0.0), initial=0.0)))
        success = status in _SUCCESS and finite
        if not success and raise_on_failure:
            infeasible = any(a.endswith("Infeasible_Problem_Detected") for a in attempts)
            raise _failure("Infeasible_Problem_Detected" if infeasible else status, iterations, None,
                           viol if finite else math.nan, self.options.feasibility_tol, attempts)
        return self._solution(problem, w, res, P_used, success, status, iterations, dt, viol, tuple(attempts))

    def _run(self, name: str, args: dict):
        if name not in self._solvers:
            opts = self.options.casadi_options()
            opts["ipopt"] = {**opts["ipopt"], "mu_strategy": "adaptive", "max_iter": 3 * self.options.max_iter}
            self._solvers[name] = ca.nlpsol("gpm_mesh_" + name, "ipopt", self._nlp, {**opts, **self._derivatives})
        solver = self._solvers[name]
        t_start = time.perf_counter()
        try:
            res = solver(**args)
        except RuntimeError as exc:   # an evaluation error inside CasADi/IPOPT
            raise NotConverged("optimal-control problem not solved: CasADi/IPOPT error",
                               status="casadi_error", value=str(exc).splitlines()[-1][:200]) from exc
        return res, solver.stats(), time.perf_counter() - t_start

    def _solution(self, problem, w, res, P, success, status, iterations, dt, viol, attempts) -> ProblemSolution:
        lam_g = np.asarray(res["lam_g"], float).ravel()
        a, b = self._p_slice
        p = w[a:b] * self.p_scale
        scale = float(P[0])
        J_phase = np.asarray(self._J_phase(w, P), float).ravel()
        P1 = P.copy()
        P1[0] = 1.0
        sols = []
        for i, (ph, m, lay, (xs, us, ts), (rows_i, _, _, _)) in enumerate(
                zip(problem.phases, self.meshes, self._layout, self.scales, self._rows)):
            nx, nu = ph.n_x, ph.n_u
            X = w[slice(*lay["X"])].reshape((nx, lay["ncol"]), order="F") * xs[:, None]
            U = w[slice(*lay["U"])].reshape((nu, lay["nlg"]), order="F") * us[:, None]
            Xf = w[slice(*lay["Xf"])] * xs
            t0, tf = float(w[lay["t0"][0]] * ts), float(w[lay["tf"][0]] * ts)
            tau_cols, tau_lg = self._taus[i]
            lams, lam_t0, lam_tf = [], None, None
            for k, ((r0, _, r2), n, (wk, Dk)) in enumerate(zip(rows_i, m.nodes, self._grids[i])):
                lam, l0, lf = gauss_costates(lam_g[r0:r2], Dk, wk, nx, n, scale, xs)
                lams.append(lam)
                lam_t0 = l0 if k == 0 else lam_t0
                lam_tf = lf
            sols.append(Solution(
                objective=float(J_phase[i]), t0=t0, tf=tf, t=t0 + (tf - t0) * (tau_cols + 1.0) / 2.0,
                x=np.column_stack([X, Xf]), u=U, costate=np.hstack(lams),
                costate_times=t0 + (tf - t0) * (tau_lg + 1.0) / 2.0, costate_t0=lam_t0, costate_tf=lam_tf,
                success=success, status=status, iterations=iterations, solve_time=dt, max_violation=viol,
                nodes=m.total_nodes, tau=tau_lg, mesh=m, parameters=p, u_periodic=ph.u_periodic))
        return ProblemSolution(objective=float(self._J(w, P1)), phases=tuple(sols), parameters=p, success=success,
                               status=status, iterations=iterations, solve_time=dt, max_violation=viol,
                               attempts=attempts)


def _simulator(f: ca.Function, n_x: int, n_u: int, n_p: int, steps: int, sub: int = 4) -> ca.Function:
    """x_{j+1} from x_j over ``steps`` steps of given lengths h_j from times t_j under a constant
    control u: classical RK4 with ``sub`` sub-steps per step, one CasADi call (``mapaccum``)."""
    x, u, p, t, h = ca.SX.sym("x", n_x), ca.SX.sym("u", n_u), ca.SX.sym("p", n_p), ca.SX.sym("t"), ca.SX.sym("h")
    y, tt, dt = x, t, h / sub
    for _ in range(sub):
        k1 = f(y, u, p, tt)
        k2 = f(y + dt / 2 * k1, u, p, tt + dt / 2)
        k3 = f(y + dt / 2 * k2, u, p, tt + dt / 2)
        k4 = f(y + dt * k3, u, p, tt + dt)
        y, tt = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), tt + dt
    return ca.Function("rk4", [x, u, p, t, h], [y]).mapaccum(steps)


def _integrate(sim: ca.Function, x0: np.ndarray, u: np.ndarray, p: np.ndarray, t: np.ndarray) -> np.ndarray | None:
    """x at the increasing times ``t`` from x0 under the constant control u (:func:`_simulator`);
    None where the trajectory leaves the finite numbers or exceeds 1e12."""
    with np.errstate(all="ignore"):
        X = np.asarray(sim(x0, u, p, t[:-1].reshape(1, -1), np.diff(t).reshape(1, -1)), float)
    X = np.column_stack([np.asarray(x0, float), X])
    if not np.all(np.isfinite(X)) or np.max(np.abs(X), initial=0.0) > 1e12:
        return None
    return X


def _problem_key(problem: Problem, meshes: Sequence[Mesh]) -> tuple:
    """What fixes a MeshTranscription: callables, sizes, scales, links, node counts (not the
    bounds, boundary values, times, parameter bounds or mesh boundaries)."""
    phases = tuple((ph.dynamics, ph.running_cost, ph.terminal_cost, ph.path, ph.n_path, ph.events, ph.n_events,
                    ph.n_x, ph.n_u, tuple(ph.scales[0]), tuple(ph.scales[1]), ph.scales[2]) for ph in problem.phases)
    return (phases, problem.n_p, tuple(problem.p_scales), problem.links, tuple(m.nodes for m in meshes))


_MESH_CACHE: "OrderedDict[tuple, MeshTranscription]" = OrderedDict()


def _cached(cache: OrderedDict, key: tuple, build: Callable[[], Any]) -> Any:
    """``cache[key]``, built by ``build()`` when missing; the cache keeps the last
    :data:`_CACHE_SIZE` entries used (least recently used out first)."""
    value = cache.get(key)
    if value is None:
        value = cache[key] = build()
        while len(cache) > _CACHE_SIZE:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    return value


def _exact_hessian(options: SolverOptions | None) -> bool:
    """Do ``options`` ask IPOPT for the exact Hessian (the transcription then builds it)?"""
    return dict((options or SolverOptions()).ipopt).get("hessian_approximation", "exact") == "exact"


def transcribe_problem(problem: Problem, meshes: Sequence[Mesh], options: SolverOptions | None = None) -> MeshTranscription:
    """The NLP of ``problem`` on ``meshes`` (one per phase), cached by structure and the kind of
    Hessian the options build (the last 32); other solver options on the same NLP are its
    :meth:`MeshTranscription.with_options`."""
    if not isinstance(problem, Problem):
        raise ParameterError("transcribe_problem needs a Problem", value=type(problem).__name__)
    options = options or SolverOptions()
    key = (*_problem_key(problem, meshes), _exact_hessian(options))
    tr = _cached(_MESH_CACHE, key, lambda: MeshTranscription(problem, meshes, options)).with_options(options)
    return tr if tr.meshes == tuple(meshes) else tr.remeshed(meshes)


def solve_problem(problem: Problem, nodes: int = 10, guess=None, *, mesh_tol: float | None = None,
                  mesh_max_iter: int = 10, min_nodes: int = 3, max_nodes: int = 14,
                  options: SolverOptions | None = None, raise_on_failure: bool = True) -> ProblemSolution:
    """Solve ``problem`` on each phase's initial mesh (``Phase.mesh``, else one interval of
    ``nodes`` LG points) and, with ``mesh_tol``, refine the meshes (:func:`phr_sim.optimal.mesh.refine`)
    until every interval's error estimate (:func:`phr_sim.optimal.mesh.interval_errors`) is at
    most ``mesh_tol`` or ``mesh_max_iter`` refinements are done; ``Solution.mesh`` reports the
    final mesh, its errors, the iterations and whether it converged."""
    from phr_sim.optimal import mesh as mesh_mod

    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or not 1 <= nodes <= 400:
        raise ParameterError("nodes out of range", value=nodes, allowed="integer in [1, 400]")
    if mesh_tol is not None and not (isinstance(mesh_tol, (int, float)) and 0.0 < mesh_tol < 1.0):
        raise ParameterError("mesh_tol out of range", value=mesh_tol, allowed="(0, 1)")
    if not (isinstance(mesh_max_iter, int) and mesh_max_iter >= 0):
        raise ParameterError("mesh_max_iter out of range", value=mesh_max_iter, allowed="integer >= 0")
    if not (isinstance(min_nodes, int) and isinstance(max_nodes, int) and 1 <= min_nodes <= max_nodes <= 400):
        raise ParameterError("min_nodes/max_nodes out of range", value=(min_nodes, max_nodes),
                             allowed="1 <= min_nodes <= max_nodes <= 400")
    meshes = tuple(ph.mesh if ph.mesh is not None else Mesh((-1.0, 1.0), (int(nodes),)) for ph in problem.phases)
    sol = transcribe_problem(problem, meshes, options).solve(problem, guess, raise_on_failure=raise_on_failure)
    if mesh_tol is None or not sol.success:
        return sol
    iteration = 0
    while True:
        funcs = transcribe_problem(problem, meshes, options).funcs
        estimates = [mesh_mod.interval_errors(ph_sol, ph, fn["f"], fn["c"] if ph.n_path else None)
                     for ph_sol, ph, fn in zip(sol.phases, problem.phases, funcs)]
        errors = [e for e, _ in estimates]
        converged = all(max(e) <= mesh_tol for e in errors)
        if converged or iteration >= mesh_max_iter:
            break
        meshes = tuple(mesh_mod.refine(m, e, mesh_tol, min_nodes, max_nodes, smooth)
                       for m, (e, smooth) in zip(meshes, estimates))
        sol = transcribe_problem(problem, meshes, options).solve(problem, sol, raise_on_failure=raise_on_failure)
        iteration += 1
        if not sol.success:
            return sol
    phases = tuple(replace(s, mesh=replace(m, errors=tuple(e), iterations=iteration, tol=float(mesh_tol),
                                           converged=converged))
                   for s, m, e in zip(sol.phases, meshes, errors))
    return replace(sol, phases=phases)


@dataclass(frozen=True)
class _OcpCallable:
    """An OCP callable seen as a Phase callable: ``(x, u, p, t)`` as ``(x, u, t[, c])`` (``along``
    the trajectory) or ``(x0, xf, t0, tf, p)`` as ``(x0, xf, t0, tf[, c])``, the static
    parameters p standing for the OCP's constants c where it has any."""

    fn: Callable[..., Any]
    along: bool
    constants: bool

    def __call__(self, *args):
        p = args[2] if self.along else args[4]
        head = (args[0], args[1], args[3]) if self.along else args[:4]
        return self.fn(*head, *((p,) if self.constants else ()))


def phase_of(ocp: OCP) -> Phase:
    """The single :class:`Phase` equal to ``ocp``, with its scales; its static parameters (see
    :func:`problem_of`) stand for the OCP's constants."""
    xs, us, _ = _scales(ocp)
    wrap = lambda fn, along: _OcpCallable(fn, along, bool(ocp.constants)) if fn else None  # noqa: E731
    return Phase(dynamics=wrap(ocp.dynamics, True), n_x=ocp.n_x, n_u=ocp.n_u, t0=ocp.t0, tf=ocp.tf,
                 x0=ocp.x0, xf=ocp.xf, x_lb=ocp.x_lb, x_ub=ocp.x_ub, u_lb=ocp.u_lb, u_ub=ocp.u_ub,
                 running_cost=wrap(ocp.running_cost, True), terminal_cost=wrap(ocp.terminal_cost, False),
                 x_scale=tuple(xs), u_scale=tuple(us), u_periodic=ocp.u_periodic)


def problem_of(ocp: OCP) -> Problem:
    """``ocp`` as a one-phase :class:`Problem`: its constants are static parameters fixed by
    their bounds."""
    c = ocp.constants
    return Problem((phase_of(ocp),), n_p=len(c), p_lb=c, p_ub=c, cost_scale=ocp.cost_scale)


# --------------------------------------------------------------------------------------------
# Convenience
# --------------------------------------------------------------------------------------------
def transcribe(ocp: OCP, nodes: int, options: SolverOptions | None = None) -> Transcription:
    """Build the NLP of eqs. (51)-(56) for ``ocp`` with ``nodes`` LG points (no solve)."""
    if not isinstance(ocp, OCP):
        raise ParameterError("transcribe needs an OCP", value=type(ocp).__name__)
    return Transcription(ocp, nodes, options)


_CACHE: "OrderedDict[tuple, Transcription]" = OrderedDict()


_CACHE_SIZE = 32


def _structure_key(ocp: OCP, nodes: int, options: SolverOptions | None) -> tuple:
    """What fixes the NLP: the callables, sizes and node count (not x0/xf/bounds/tf, the scales
    or the constants' values)."""
    return (ocp.dynamics, ocp.running_cost, ocp.terminal_cost, ocp.n_x, ocp.n_u, len(ocp.constants),
            int(nodes), options or SolverOptions())


def transcription(ocp: OCP, nodes: int = 20, options: SolverOptions | None = None) -> Transcription:
    """The :class:`Transcription` of ``ocp``'s structure (callables, sizes, number of constants,
    node count), built on first use and cached (the last 32): solve it with
    :meth:`Transcription.solve_ocp`."""
    if not isinstance(ocp, OCP):
        raise ParameterError("transcription needs an OCP", value=type(ocp).__name__)
    return _cached(_CACHE, _structure_key(ocp, nodes, options), lambda: transcribe(ocp, nodes, options))


def solve(ocp: OCP, nodes: int = 20, guess=None, *, options: SolverOptions | None = None,
          raise_on_failure: bool = True, tf_guess: float | None = None, mesh_tol: float | None = None,
          mesh_max_iter: int = 10, **ipopt_tols) -> Solution:
    """Transcribe (cached by problem structure and node count) and solve ``ocp``.

    Without ``mesh_tol``: one interval of ``nodes`` LG points, as :meth:`Transcription.solve`;
    where that attempt fails, the retry ladder of :meth:`MeshTranscription.solve` (integrated
    guess, linear guess, adaptive barrier) runs on the same single-interval NLP. With
    ``mesh_tol``: mesh refinement from one interval of ``nodes`` points
    (:func:`solve_problem`; ``tf_guess`` is not used there, the free-tf guess is the mid-range);
    the returned Solution's ``mesh`` describes the final mesh.
    ``ipopt_tols`` may name SolverOptions fields (``tol=1e-8``, ``max_iter=100``) as a
    shorthand for ``options=SolverOptions(...)``. Raises :class:`Infeasible` where IPOPT
    reported local infeasibility, :class:`NotConverged` where it stopped otherwise.
    """
    if ipopt_tols:
        bad = set(ipopt_tols) - set(SolverOptions.__dataclass_fields__)
        if bad:
            raise ParameterError("unknown solver option", value=sorted(bad),
                                 allowed=sorted(SolverOptions.__dataclass_fields__))
        options = replace(options or SolverOptions(), **ipopt_tols)
    if not isinstance(ocp, OCP):
        raise ParameterError("solve needs an OCP", value=type(ocp).__name__)
    if mesh_tol is not None:
        res = solve_problem(problem_of(ocp), nodes, guess,
                            mesh_tol=mesh_tol, mesh_max_iter=mesh_max_iter, options=options,
                            raise_on_failure=raise_on_failure)
        return res.phases[0]
    tr = transcription(ocp, nodes, options)
    scales = _scales(ocp)
    first = tr._solve(ocp, guess, tf_guess, False, scales)
    if first.success:
        return first
    label = f"{'the given' if guess is not None else 'the linear'} guess: {first.status}"
    try:
        res = solve_problem(problem_of(ocp), nodes, guess,
                            options=options, raise_on_failure=raise_on_failure)
    except (Infeasible, NotConverged) as exc:
        infeasible = isinstance(exc, Infeasible) or first.status == "Infeasible_Problem_Detected"
        lbw, ubw = tr._bounds(ocp, scales)
        w = tr._pack(first.x[:, :-1], first.u, first.x_f, first.tf, scales)
        finite = bool(np.all(np.isfinite(w)))
        g = np.asarray(tr._g(w, tr._parameters(ocp, 1.0, scales)), float).ravel() if finite else None
        raise _failure("Infeasible_Problem_Detected" if infeasible else exc.status, first.iterations,
                       tr._binding(ocp, w, g, lbw, ubw, scales) if finite else None, first.max_violation,
                       tr.options.feasibility_tol, (label, *exc.attempts)) from None
    return res.phases[0] if res.success else first
