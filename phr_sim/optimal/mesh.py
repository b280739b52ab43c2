"""Mesh refinement for the Gauss pseudospectral transcription: the ph method of Patterson,
Hager and Rao (2015; GPOPS-II, Liu, Hager and Rao 2015).

Each mesh interval k carries its own Lagrange polynomial of degree n_k (eq. 48 on the
interval). Its error estimate compares that polynomial with an accurate integration of the
dynamics: on M = n_k + 1 Legendre-Gauss points of the interval the interpolated state and
control give f, the polynomial through those M values of f is integrated from the interval's
start (integration matrix, exact for degree M - 1), and the relative defect

    e_k = max_i max_j |X_hat_i(tau_j) - X_i(tau_j)| / (1 + max_j |X_i(tau_j)|)

is taken over the M points and the interval's end. An interval with e_k > tol needs
P = ceil(log(e_k / tol) / log(n_k)) more nodes (the polynomial's error falls by about a factor
n_k per degree where the solution is smooth). Where n_k + P stays within ``max_nodes`` the
solution is taken as smooth and the degree is raised; otherwise it is not, and the interval is
split into max(ceil((n_k + P) / min_nodes), 2) equal intervals of ``min_nodes`` points.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np

from phr_sim.errors import ParameterError
from phr_sim.optimal.nodes import Mesh, integration_matrix, lg_nodes

__all__ = ["interval_errors", "refine"]


def interval_errors(sol, dynamics: ca.Function) -> tuple[float, ...]:
    """Relative error estimate of each mesh interval of ``sol`` (a phase's Solution) under
    ``dynamics`` f(x, u, p, t) (a CasADi Function); see the module docstring."""
    mesh = sol.mesh
    p = sol.parameters if sol.parameters is not None else np.zeros(0)
    b = np.asarray(mesh.boundaries)
    errors, col = [], 0
    for k, n in enumerate(mesh.nodes):
        m = n + 1
        tau, _ = lg_nodes(m)
        at = np.concatenate((tau, [1.0]))
        state, control = sol._pieces[k]
        X = state(tau)                                   # (n_x, M)
        U = control(tau) if sol.u.shape[0] else np.zeros((0, m))
        half = 0.5 * (sol.tf - sol.t0) * 0.5 * (b[k + 1] - b[k])
        t = sol.t0 + (sol.tf - sol.t0) * 0.5 * (b[k] + 0.5 * (b[k + 1] - b[k]) * (tau + 1.0) + 1.0)
        F = np.asarray(dynamics.map(m)(X, U, p, t.reshape(1, -1)), float)
        start = sol.x[:, col]
        X_hat = start[:, None] + half * F @ integration_matrix(tau, at).T
        end = sol.x[:, col + n + 1]                      # the next interval's start, or X_f
        X_all = np.column_stack([X, end])
        defect = np.abs(X_hat - X_all)
        errors.append(float(np.max(np.max(defect, axis=1) / (1.0 + np.max(np.abs(X_all), axis=1)))))
        col += n + 1
    return tuple(errors)


def refine(mesh: Mesh, errors, tol: float, min_nodes: int = 3, max_nodes: int = 14) -> Mesh:
    """The next mesh of the ph method: each interval whose error exceeds ``tol`` gets P more
    nodes, or is split where n + P would exceed ``max_nodes`` (module docstring)."""
    errors = tuple(float(e) for e in errors)
    if len(errors) != mesh.intervals:
        raise ParameterError("one error estimate per mesh interval needed", value=len(errors), allowed=mesh.intervals)
    bounds, nodes = [mesh.boundaries[0]], []
    for lo, hi, n, e in zip(mesh.boundaries, mesh.boundaries[1:], mesh.nodes, errors):
        if not e > tol:
            bounds.append(hi)
            nodes.append(n)
            continue
        more = max(1, math.ceil(math.log(e / tol) / math.log(max(n, 2))))
        if n + more <= max_nodes:
            bounds.append(hi)
            nodes.append(n + more)
            continue
        parts = max(math.ceil((n + more) / min_nodes), 2)
        bounds.extend(np.linspace(lo, hi, parts + 1)[1:-1].tolist() + [hi])
        nodes.extend([min_nodes] * parts)
    return Mesh(tuple(bounds), tuple(nodes))
