"""Mesh refinement for the Gauss pseudospectral transcription: the ph method of Patterson,
Hager and Rao (2015; GPOPS-II, Liu, Hager and Rao 2015).

Each mesh interval k carries its own Lagrange polynomial of degree n_k (eq. 48 on the
interval). Its error estimate compares that polynomial with an accurate integration of the
dynamics: on M = n_k + 1 Legendre-Gauss points of the interval the interpolated state and
control give f, the polynomial through those M values of f is integrated from the interval's
start (integration matrix, exact for degree M - 1), and the relative defect

    e_k = max_i max_j |X_hat_i(tau_j) - X_i(tau_j)| / (1 + max_j |X_i(tau_j)|)

is taken over the M points and the interval's end. Where the dynamics are polynomial (x'' = u)
the collocated polynomial is an exact trajectory and this defect vanishes even when the mesh is
too coarse; what then shows the error is the interpolated state, control and path constraints
leaving their bounds between the nodes, so e_k is the larger of the defect and that violation
(relative, divided by 1 + |bound|), sampled at 2 n_k + 1 points of the interval. A control's
violation is weighted by the interval's share of the phase, (b_k+1 - b_k)/2, the order of the
state error it causes: the polynomial through a jumping control overshoots by a fixed fraction
of the jump however small the interval (Gibbs), so unweighted it would never meet the
tolerance. An interval with e_k > tol needs
P = ceil(log(e_k / tol) / log(n_k)) more nodes (the polynomial's error falls by about a factor
n_k per degree where the solution is smooth). The interval counts as smooth where its error is
the defect and n_k + P stays within ``max_nodes``: its degree is raised. Where the error is a
bound overshoot (a kink or jump the polynomial cannot follow) or n_k + P exceeds ``max_nodes``,
it is split into max(ceil((n_k + P) / min_nodes), 2) equal intervals of ``min_nodes`` points.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.optimal.nodes import Mesh, integration_matrix, lg_nodes

__all__ = ["interval_errors", "refine"]


def interval_errors(sol, phase, dynamics: ca.Function,
                    path: ca.Function | None = None) -> tuple[tuple[float, ...], tuple[bool, ...]]:
    """Relative error estimate of each mesh interval of ``sol`` (a phase's Solution) of ``phase``
    (its bounds) under ``dynamics`` f(x, u, p, t) and ``path`` c(x, u, p, t) (CasADi Functions),
    and whether each interval looks smooth (its error is the defect, not a bound overshoot);
    see the module docstring."""
    mesh = sol.mesh
    p = sol.parameters if sol.parameters is not None else np.zeros(0)
    b = np.asarray(mesh.boundaries)
    limits = [(np.asarray(phase.x_lb), np.asarray(phase.x_ub)), (np.asarray(phase.u_lb), np.asarray(phase.u_ub)),
              (np.asarray(phase.path_lb), np.asarray(phase.path_ub))]
    errors, smooth, col = [], [], 0
    for k, n in enumerate(mesh.nodes):
        m = n + 1
        tau, _ = lg_nodes(m)
        at = np.concatenate((tau, [1.0]))
        state, control = sol._pieces[k]
        half = 0.5 * (sol.tf - sol.t0) * 0.5 * (b[k + 1] - b[k])
        times = _time_map(sol.t0, sol.tf, b[k], b[k + 1])

        X = state(tau)                                   # (n_x, M)
        U = control(tau) if sol.u.shape[0] else np.zeros((0, m))
        F = np.asarray(dynamics.map(m)(X, U, p, times(tau).reshape(1, -1)), float)
        start = sol.x[:, col]
        X_hat = start[:, None] + half * F @ integration_matrix(tau, at).T
        end = sol.x[:, col + n + 1]                      # the next interval's start, or X_f
        X_all = np.column_stack([X, end])
        defect = np.abs(X_hat - X_all)
        e = d = float(np.max(np.max(defect, axis=1) / (1.0 + np.max(np.abs(X_all), axis=1))))
        dense = np.linspace(-1.0, 1.0, 2 * n + 1)
        Xd = state(dense)
        Ud = control(dense) if sol.u.shape[0] else np.zeros((0, dense.size))
        values = [Xd, Ud]
        if path is not None:
            values.append(np.asarray(path.map(dense.size)(Xd, Ud, p, times(dense).reshape(1, -1)), float))
        for which, (v, (lo, hi)) in enumerate(zip(values, limits)):
            if v.size:
                over = np.maximum(lo[:, None] - v, 0.0) / (1.0 + np.abs(np.where(np.isfinite(lo), lo, 0.0)))[:, None]
                under = np.maximum(v - hi[:, None], 0.0) / (1.0 + np.abs(np.where(np.isfinite(hi), hi, 0.0)))[:, None]
                weight = 0.5 * (b[k + 1] - b[k]) if which == 1 else 1.0
                e = max(e, weight * float(np.max(over, initial=0.0)), weight * float(np.max(under, initial=0.0)))
        errors.append(e)
        smooth.append(e == d)
        col += n + 1
    return tuple(errors), tuple(smooth)


def _time_map(t0: float, tf: float, lo: float, hi: float) -> Callable[[np.ndarray], np.ndarray]:
    """t of the local tau of the interval [lo, hi] (global tau) of a phase on [t0, tf] (eq. 45 twice)."""
    return lambda tau: t0 + (tf - t0) * 0.5 * (lo + 0.5 * (hi - lo) * (np.asarray(tau) + 1.0) + 1.0)


def refine(mesh: Mesh, errors, tol: float, min_nodes: int = 3, max_nodes: int = 14, smooth=None) -> Mesh:
    """The next mesh of the ph method: each interval whose error exceeds ``tol`` gets P more
    nodes, or is split where n + P would exceed ``max_nodes`` or where ``smooth`` says it is
    not (module docstring)."""
    errors = tuple(float(e) for e in errors)
    smooth = (True,) * len(errors) if smooth is None else tuple(smooth)
    if len(errors) != mesh.intervals:
        raise ParameterError("one error estimate per mesh interval needed", value=len(errors), allowed=mesh.intervals)
    bounds, nodes = [mesh.boundaries[0]], []
    for lo, hi, n, e, ok in zip(mesh.boundaries, mesh.boundaries[1:], mesh.nodes, errors, smooth):
        if not e > tol:
            bounds.append(hi)
            nodes.append(n)
            continue
        more = max(1, math.ceil(math.log(e / tol) / math.log(max(n, 2))))
        if ok and n + more <= max_nodes:
            bounds.append(hi)
            nodes.append(n + more)
            continue
        parts = max(math.ceil((n + more) / min_nodes), 2)
        bounds.extend(np.linspace(lo, hi, parts + 1)[1:-1].tolist() + [hi])
        nodes.extend([min_nodes] * parts)
    return Mesh(tuple(bounds), tuple(nodes))
