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

Costate convention: H = g + lambda^T f, lambda' = -dH/dx, lambda(tf) = dPhi/dx(tf) + nu for
the fixed terminal components. The NLP multipliers are mapped onto it with the Gauss
pseudospectral costate mapping (Benson 2006; Garg et al. 2010), see :func:`phr_sim.optimal.nodes.gauss_costates`.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from phr_sim.errors import Infeasible, ParameterError
from phr_sim.optimal.nodes import Barycentric, differentiation_matrix, gauss_costates, lg_nodes

__all__ = [
    "OCP",
    "SolverOptions",
    "Solution",
    "Transcription",
    "transcribe",
    "solve",
    "Infeasible",
    "ParameterError",
]


_BIG = 1e19            # |bound| >= this counts as infinite (IPOPT's nlp_lower/upper_bound_inf)


_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


# --------------------------------------------------------------------------------------------
# Problem and options
# --------------------------------------------------------------------------------------------
def _vec(name: str, value, n: int, *, allow_none_items: bool, default=None) -> tuple | None:
    """``value`` as a tuple of n floats (or None items); ParameterError naming ``name`` if not."""
    if value is None:
        return default
    if np.ndim(value) == 0:
        raise ParameterError(f"OCP.{name} must be a list of {n} numbers", value=value,
                             allowed=f"length {n}")
    items = list(value)
    if len(items) != n:
        raise ParameterError(f"OCP.{name} has the wrong length", value=value, allowed=f"length {n}")
    out = []
    for i, item in enumerate(items):
        if item is None:
            if not allow_none_items:
                raise ParameterError(f"OCP.{name}[{i}] must be a number", value=item,
                                     allowed="a float (+-inf allowed)")
            out.append(None)
            continue
        try:
            v = float(item)
        except (TypeError, ValueError):
            raise ParameterError(f"OCP.{name}[{i}] must be a number", value=item,
                                 allowed="a float") from None
        if math.isnan(v):
            raise ParameterError(f"OCP.{name}[{i}] is NaN", value=v, allowed="a float, not NaN")
        out.append(v)
    return tuple(out)


def _finite(v: float) -> bool:
    return abs(v) < _BIG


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


@dataclass(frozen=True)
class OCP:
    """An optimal-control problem in the form of eqs. (43)-(44).

    ``dynamics(x, u, t)`` returns the n_x components of f (list or CasADi vector);
    ``running_cost(x, u, t)`` is the integrand g, ``terminal_cost(x0, xf, t0, tf)`` is Phi.
    ``tf`` is a number (fixed final time) or a tuple ``(lo, hi)`` (free final time, lo > t0).
    ``x0``/``xf`` items that are None are free. Bounds are lists (``+-inf`` allowed) or None.
    ``x_scale``/``u_scale`` are the typical magnitudes of each state/control (default: the
    largest finite bound magnitude, else 1); ``cost_scale`` the typical magnitude of J
    (default: chosen at solve time from the guess).
    """

    dynamics: Callable[..., Any]
    n_x: int
    n_u: int
    t0: float = 0.0
    tf: float | tuple[float, float] = 1.0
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
    cost_scale: float | None = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        for name in ("n_x", "n_u"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (1 if name == "n_x" else 0):
                raise ParameterError(f"OCP.{name} must be an integer", value=v,
                                     allowed=">= 1" if name == "n_x" else ">= 0")
            set_(name, int(v))
        n_x, n_u = self.n_x, self.n_u
        if not callable(self.dynamics):
            raise ParameterError("OCP.dynamics must be callable (x, u, t) -> n_x expressions",
                                 value=self.dynamics)
        for name in ("running_cost", "terminal_cost"):
            v = getattr(self, name)
            if v is not None and not callable(v):
                raise ParameterError(f"OCP.{name} must be callable or None", value=v)
        if self.running_cost is None and self.terminal_cost is None:
            raise ParameterError("OCP has no cost", allowed="running_cost and/or terminal_cost")
        # times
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
        # vectors
        set_("x0", _vec("x0", self.x0, n_x, allow_none_items=True, default=(None,) * n_x))
        set_("xf", _vec("xf", self.xf, n_x, allow_none_items=True, default=(None,) * n_x))
        inf = math.inf
        set_("x_lb", _vec("x_lb", self.x_lb, n_x, allow_none_items=False, default=(-inf,) * n_x))
        set_("x_ub", _vec("x_ub", self.x_ub, n_x, allow_none_items=False, default=(inf,) * n_x))
        set_("u_lb", _vec("u_lb", self.u_lb, n_u, allow_none_items=False, default=(-inf,) * n_u))
        set_("u_ub", _vec("u_ub", self.u_ub, n_u, allow_none_items=False, default=(inf,) * n_u))
        for lo_name, hi_name in (("x_lb", "x_ub"), ("u_lb", "u_ub")):
            lo, hi = getattr(self, lo_name), getattr(self, hi_name)
            for i, (a, b) in enumerate(zip(lo, hi)):
                if a > b or a == inf or b == -inf:
                    raise ParameterError(f"OCP.{lo_name}[{i}] exceeds OCP.{hi_name}[{i}]",
                                         value=(a, b), allowed="lb <= ub, lb < inf, ub > -inf")
        for name in ("x0", "xf"):
            for i, v in enumerate(getattr(self, name)):
                if v is None:
                    continue
                if not math.isfinite(v):
                    raise ParameterError(f"OCP.{name}[{i}] must be finite or None", value=v)
                if not self.x_lb[i] <= v <= self.x_ub[i]:
                    raise ParameterError(f"OCP.{name}[{i}] lies outside the state bounds", value=v,
                                         allowed=f"[{self.x_lb[i]}, {self.x_ub[i]}]")
        for name, n in (("x_scale", n_x), ("u_scale", n_u)):
            v = _vec(name, getattr(self, name), n, allow_none_items=False)
            if v is not None and not all(0.0 < s < inf for s in v):
                raise ParameterError(f"OCP.{name} must be positive and finite", value=v,
                                     allowed="0 < scale < inf")
            set_(name, v)
        if self.cost_scale is not None:
            c = float(self.cost_scale)
            if not 0.0 < c < inf:
                raise ParameterError("OCP.cost_scale must be positive and finite", value=c,
                                     allowed="0 < cost_scale < inf")
            set_("cost_scale", c)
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
    extra IPOPT options as (name, value) pairs or a mapping."""

    tol: float = 1e-10
    acceptable_tol: float = 1e-8
    constr_viol_tol: float = 1e-9
    max_iter: int = 500
    feasibility_tol: float = 1e-6
    linear_solver: str = "mumps"
    ipopt: tuple[tuple[str, Any], ...] | Mapping[str, Any] = ()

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
                 "linear_solver": self.linear_solver}
        if warm:
            ipopt.update({"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
                          "warm_start_slack_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9,
                          "mu_init": 1e-6})
        ipopt.update(dict(self.ipopt))
        return {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                "show_eval_warnings": False, "calc_lam_p": False}


# --------------------------------------------------------------------------------------------
# Solution
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Solution:
    """Result of a transcription solve.

    ``t`` (nodes+2,) holds t0, the n LG times and tf; ``x`` (n_x, nodes+2) the states there
    (X_0, X_1..X_n, X_f); ``u`` (n_u, nodes) the controls at the LG times; ``costate``
    (n_x, nodes) the costate at the LG times (``costate_times``), ``costate_t0``/``costate_tf``
    at the ends. ``objective`` is J in the user's units.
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
        return self._state_interpolant(self._tau_of(t))

    def control(self, t) -> np.ndarray:
        """u(t) from the Lagrange polynomial through the n LG points, eq. (50).

        Between the LG points this polynomial may leave the control bounds; outside
        [t_1, t_n] it is extrapolated. See :meth:`control_linear` for a hardware replay.
        """
        return self._control_interpolant(self._tau_of(t))

    def control_linear(self, t) -> np.ndarray:
        """u(t) piecewise linear through (t_k, U_k) at the LG times, held constant outside them."""
        t = np.asarray(t, dtype=float)
        tk = self.t[1:-1]
        out = np.stack([np.interp(t.ravel(), tk, uj) for uj in self.u]) if self.u.size else \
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
        return Barycentric(self.tau, self.u)


# --------------------------------------------------------------------------------------------
# Transcription
# --------------------------------------------------------------------------------------------
def _symbolic_functions(ocp: OCP) -> tuple[ca.Function, ca.Function, ca.Function, type]:
    """CasADi Functions f(x, u, t), g(x, u, t) and Phi(x0, xf, t0, tf) built from the callables.

    SX is tried first (fast, fully expanded NLP); MX is used where a callable needs it.
    """
    last = None
    for sym in (ca.SX, ca.MX):
        try:
            x, u, t = sym.sym("x", ocp.n_x), sym.sym("u", ocp.n_u), sym.sym("t")
            x0, xf, t0, tf = sym.sym("x0", ocp.n_x), sym.sym("xf", ocp.n_x), sym.sym("t0"), sym.sym("tf")
            fx = _as_column(ocp.dynamics(x, u, t), ocp.n_x, "dynamics")
            gx = (_as_column(ocp.running_cost(x, u, t), 1, "running_cost")
                  if ocp.running_cost is not None else sym(1, 1))
            phi = (_as_column(ocp.terminal_cost(x0, xf, t0, tf), 1, "terminal_cost")
                   if ocp.terminal_cost is not None else sym(1, 1))
            return (ca.Function("f", [x, u, t], [fx]), ca.Function("g", [x, u, t], [gx]),
                    ca.Function("phi", [x0, xf, t0, tf], [phi]), sym)
        except ParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - the callable may not take SX; try MX
            last = exc
    raise ParameterError("OCP callables cannot be evaluated on CasADi symbols",
                         value=repr(last), hint="write them with casadi/operator arithmetic")


def _scale_from_bounds(lb: Sequence[float], ub: Sequence[float]) -> np.ndarray:
    out = []
    for a, b in zip(lb, ub):
        m = max([abs(v) for v in (a, b) if _finite(v)], default=0.0)
        out.append(m if m > 0.0 else 1.0)
    return np.array(out, dtype=float)


def _scales(ocp: OCP) -> tuple[np.ndarray, np.ndarray, float]:
    """x_scale, u_scale (given, else from the bounds) and the final-time scale of ``ocp``."""
    xs = np.asarray(ocp.x_scale, float) if ocp.x_scale is not None else _scale_from_bounds(ocp.x_lb, ocp.x_ub)
    us = np.asarray(ocp.u_scale, float) if ocp.u_scale is not None else _scale_from_bounds(ocp.u_lb, ocp.u_ub)
    lo, hi = ocp.tf_bounds
    return xs, us, max(abs(ocp.t0), abs(lo), abs(hi) if _finite(hi) else 0.0)


class Transcription:
    """The NLP of eqs. (51)-(56) for one problem structure and node count, ready to solve.

    Decision vector (all scaled by ``x_scale``/``u_scale``/``tf_scale``)::

        w = [ X_0 .. X_n (column by column), U_1 .. U_n, X_f, tf ]

    Constraints: collocation eq. (53) for k = 1..n (rows divided by x_scale), then the
    quadrature terminal constraint eq. (55). Boundary values, bounds and tf enter as variable
    bounds (a fixed tf is a variable with lo == hi), t0 and the cost scale as NLP parameters,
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
        n, nx, nu = self.nodes, ocp.n_x, ocp.n_u
        self.tau, self.w = lg_nodes(n)
        self.D = differentiation_matrix(n)
        self.x_scale, self.u_scale, self.tf_scale = _scales(ocp)
        f_fun, g_fun, phi_fun, sym = _symbolic_functions(ocp)

        nX, nU = nx * (n + 1), nu * n
        self.n_w = nX + nU + nx + 1
        w = sym.sym("w", self.n_w)
        p = sym.sym("p", 2)                   # [t0, cost_scale]
        t0, cscale = p[0], p[1]
        xs = ca.DM(self.x_scale)
        us = ca.DM(self.u_scale)
        X = ca.reshape(w[:nX], nx, n + 1) * ca.repmat(xs, 1, n + 1)
        U = ca.reshape(w[nX:nX + nU], nu, n) * ca.repmat(us, 1, n) if nu else sym(0, n)
        Xf = w[nX + nU:nX + nU + nx] * xs
        tf = w[-1] * self.tf_scale
        half = (tf - t0) / 2.0                                        # eqs. (47), (53), (55), (56)
        tk = ca.DM(self.tau).T * half + (tf + t0) / 2.0               # eq. (45) inverted
        F = f_fun.map(n)(X[:, 1:], U, tk)                             # (nx, n)
        G = g_fun.map(n)(X[:, 1:], U, tk)                             # (1, n)
        Dm = ca.DM(self.D)
        coll = (ca.mtimes(X, Dm.T) - half * F) / ca.repmat(xs, 1, n)  # eq. (53), row-scaled
        wk = ca.DM(self.w)
        quad = (Xf - X[:, 0] - half * ca.mtimes(F, wk)) / xs          # eq. (55)
        J = phi_fun(X[:, 0], Xf, t0, tf) + half * ca.mtimes(G, wk)    # eq. (56)
        g = ca.vertcat(ca.vec(coll), quad)
        self.n_g = g.numel()
        nlp = {"x": w, "p": p, "f": J / cscale, "g": g}
        self._solver = ca.nlpsol("gpm", "ipopt", nlp, options.casadi_options())
        self._warm_solver = None
        self._nlp = nlp
        self._J = ca.Function("J", [w, p], [J])
        self._layout = (nX, nU)
        self.build_time = time.perf_counter() - t_start

    # ---- layout helpers ------------------------------------------------------------------
    def _pack(self, X: np.ndarray, U: np.ndarray, Xf: np.ndarray, tf: float) -> np.ndarray:
        xs, us = self.x_scale[:, None], self.u_scale[:, None]
        return np.concatenate([(X / xs).ravel(order="F"), (U / us).ravel(order="F"),
                               Xf / self.x_scale, [tf / self.tf_scale]])

    def _unpack(self, w: np.ndarray):
        nx, nu, n = self.ocp.n_x, self.ocp.n_u, self.nodes
        nX, nU = self._layout
        X = w[:nX].reshape((nx, n + 1), order="F") * self.x_scale[:, None]
        U = w[nX:nX + nU].reshape((nu, n), order="F") * self.u_scale[:, None]
        Xf = w[nX + nU:nX + nU + nx] * self.x_scale
        return X, U, Xf, float(w[-1] * self.tf_scale)

    def _bounds(self, ocp: OCP) -> tuple[np.ndarray, np.ndarray]:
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
        lbw = self._pack(Xl, Ul, Xfl, lo)
        ubw = self._pack(Xu, Uu, Xfu, hi)
        return lbw, ubw

    def times(self, t0: float, tf: float) -> np.ndarray:
        """The n LG times for the interval [t0, tf] (eq. 45 inverted)."""
        return (tf - t0) / 2.0 * self.tau + (tf + t0) / 2.0

    # ---- guess ----------------------------------------------------------------------------
    def _guess(self, ocp: OCP, guess, tf_guess: float | None) -> tuple[np.ndarray, bool]:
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
        return self._pack(Xall[:, :-1], U, Xall[:, -1], tf_guess), warm

    # ---- solve ----------------------------------------------------------------------------
    def solve(self, guess=None, *, x0=None, xf=None, x_lb=None, x_ub=None, u_lb=None, u_ub=None,
              t0: float | None = None, tf=None, tf_guess: float | None = None,
              cost_scale: float | None = None, raise_on_failure: bool = True) -> Solution:
        """Solve the NLP with new boundary values, bounds, t0/tf or guess; nothing is rebuilt.

        ``guess``: None (linear from x0 to xf, controls mid-bound), a callable t -> (x, u) or a
        previous :class:`Solution` (interpolated onto these nodes in normalised time; with the
        same node count its multipliers also warm-start IPOPT). Raises :class:`Infeasible` when
        IPOPT fails, unless ``raise_on_failure`` is False (then ``success`` is False).
        """
        changes = {k: v for k, v in dict(x0=x0, xf=xf, x_lb=x_lb, x_ub=x_ub, u_lb=u_lb, u_ub=u_ub,
                                          t0=t0, tf=tf, cost_scale=cost_scale).items() if v is not None}
        ocp = replace(self.ocp, **changes) if changes else self.ocp
        return self._solve(ocp, guess, tf_guess, raise_on_failure)

    def _solve(self, ocp: OCP, guess, tf_guess, raise_on_failure: bool) -> Solution:
        lbw, ubw = self._bounds(ocp)
        w0, warm = self._guess(ocp, guess, tf_guess)
        p_t0 = ocp.t0
        scale = ocp.cost_scale if ocp.cost_scale is not None else self._auto_cost_scale(w0, p_t0)
        args = dict(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0, p=[p_t0, scale])
        solver = self._solver
        if warm:
            if self._warm_solver is None:
                self._warm_solver = ca.nlpsol("gpm_warm", "ipopt", self._nlp,
                                              self.options.casadi_options(warm=True))
            solver = self._warm_solver
            ratio = guess._cost_scale / scale
            args.update(lam_x0=guess._lam_x * ratio, lam_g0=guess._lam_g * ratio)
        t_start = time.perf_counter()
        try:
            res = solver(**args)
        except RuntimeError as exc:   # an evaluation error inside CasADi/IPOPT
            raise Infeasible("optimal-control problem not solved: CasADi/IPOPT error",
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
            infeasible = (not finite) or viol > self.options.feasibility_tol
            binding = self._binding(ocp, w_opt, g_val, lbw, ubw)
            what = "infeasible" if infeasible else "not solved"
            if status == "Invalid_Number_Detected":
                what = "not solved (NaN or inf in the dynamics or cost)"
            raise Infeasible(
                f"optimal-control problem {what}: IPOPT {status} after {iterations} iterations"
                + (f", binding: {binding}" if binding else "") + "; max scaled constraint violation",
                status=status, binding=binding, value=float(f"{viol:.3g}") if finite else "NaN",
                allowed=f"<= {self.options.feasibility_tol:g}",
                hint="check boundary values against bounds and tf, or raise SolverOptions.max_iter")
        return self._solution(ocp, w_opt, res, scale, success, status, iterations, solve_time, viol)

    def _auto_cost_scale(self, w0: np.ndarray, t0: float) -> float:
        """|J| at the guess, or at the guess moved by one scale unit where that is zero."""
        for w in (w0, w0 + np.where(np.arange(self.n_w) < self.n_w - 1, 1.0, 0.0)):
            j = abs(float(self._J(w, [t0, 1.0])))
            if math.isfinite(j) and j > 1e-300:
                return j
        return 1.0

    def _binding(self, ocp: OCP, w: np.ndarray, g: np.ndarray, lbw, ubw) -> str | None:
        """Which bounds are active and which constraints are violated at the final iterate."""
        if not np.all(np.isfinite(w)):
            return None
        n, nx, nu = self.nodes, ocp.n_x, ocp.n_u
        X, U, Xf, tf = self._unpack(w)
        parts = []
        for j in range(nu):
            for name, bound in (("u_ub", ocp.u_ub[j]), ("u_lb", ocp.u_lb[j])):
                if not _finite(bound):
                    continue
                tol = 1e-5 * max(self.u_scale[j], abs(bound))
                k = int(np.sum(np.abs(U[j] - bound) <= tol))
                if k:
                    where = "all nodes" if k == n else f"{k} of {n} nodes"
                    parts.append(f"u[{j}] at {name} ({bound:g}) at {where}")
        for i in range(nx):
            for name, bound in (("x_ub", ocp.x_ub[i]), ("x_lb", ocp.x_lb[i])):
                if not _finite(bound):
                    continue
                tol = 1e-5 * max(self.x_scale[i], abs(bound))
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
                parts.append(f"terminal x[{i}] (eq. 55) off by {quad[i] * self.x_scale[i]:.3g}")
        for i in range(nx):
            k = int(np.sum(coll[i] > tol))
            if k:
                parts.append(f"dynamics of x[{i}] (eq. 53) violated at {k} of {n} nodes")
        return "; ".join(parts) if parts else None

    def _solution(self, ocp, w_opt, res, scale, success, status, iterations, solve_time, viol):
        n, nx = self.nodes, ocp.n_x
        X, U, Xf, tf = self._unpack(w_opt)
        lam_g = np.asarray(res["lam_g"], float).ravel()
        lam_c, lam_t0, lam_tf = gauss_costates(lam_g, self.D, self.w, nx, n, scale, self.x_scale)
        t0 = ocp.t0
        tk = self.times(t0, tf)
        sol = Solution(
            objective=float(self._J(w_opt, [t0, 1.0])), t0=t0, tf=tf,
            t=np.concatenate(([t0], tk, [tf])), x=np.column_stack([X, Xf]), u=U,
            costate=lam_c, costate_times=tk, costate_t0=lam_t0, costate_tf=lam_tf,
            success=success, status=status, iterations=iterations, solve_time=solve_time,
            max_violation=viol, nodes=n, tau=self.tau.copy(),
            _lam_x=np.asarray(res["lam_x"], float).ravel(), _lam_g=lam_g, _cost_scale=scale)
        return sol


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
    """What fixes the NLP: the callables, sizes, scales and node count (not x0/xf/bounds/tf)."""
    xs, us, tfs = _scales(ocp)
    return (ocp.dynamics, ocp.running_cost, ocp.terminal_cost, ocp.n_x, ocp.n_u, tuple(xs), tuple(us), tfs,
            int(nodes), options or SolverOptions())


def solve(ocp: OCP, nodes: int = 20, guess=None, *, options: SolverOptions | None = None,
          raise_on_failure: bool = True, tf_guess: float | None = None, **ipopt_tols) -> Solution:
    """Transcribe (cached by problem structure and node count) and solve ``ocp``.

    ``ipopt_tols`` may name SolverOptions fields (``tol=1e-8``, ``max_iter=100``) as a
    shorthand for ``options=SolverOptions(...)``.
    """
    if ipopt_tols:
        bad = set(ipopt_tols) - set(SolverOptions.__dataclass_fields__)
        if bad:
            raise ParameterError("unknown solver option", value=sorted(bad),
                                 allowed=sorted(SolverOptions.__dataclass_fields__))
        options = replace(options or SolverOptions(), **ipopt_tols)
    if not isinstance(ocp, OCP):
        raise ParameterError("solve needs an OCP", value=type(ocp).__name__)
    key = _structure_key(ocp, nodes, options)
    tr = _CACHE.get(key)
    if tr is None:
        tr = transcribe(ocp, nodes, options)
        _CACHE[key] = tr
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return tr._solve(ocp, guess, tf_guess, raise_on_failure)
