"""Grid mathematics of the Legendre-Gauss pseudospectral method (paper Sec. 5): the LG points and
Gauss weights (eqs. 49, 55, 56), the differentiation matrix (eq. 52), barycentric Lagrange
interpolation (eqs. 48, 50), the integration matrix of the mesh error estimate, the Gauss
pseudospectral costate map and the :class:`Mesh` of intervals. Pure NumPy, no CasADi.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from phr_sim.errors import ParameterError

__all__ = ["lg_nodes", "differentiation_matrix", "integration_matrix", "Barycentric", "gauss_costates", "Mesh"]


# --------------------------------------------------------------------------------------------
# Legendre-Gauss nodes and the differentiation matrix
# --------------------------------------------------------------------------------------------
def _read_only(a: np.ndarray) -> np.ndarray:
    """``a``, made read-only: a cached array its callers share."""
    a.flags.writeable = False
    return a


@functools.lru_cache(maxsize=None)
def lg_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The n Legendre-Gauss points tau_1..tau_n in (-1, 1) and their Gauss weights w_k.

    The weights are those of eqs. (55) and (56): w_k = int_{-1}^{1} L*_k(tau) dtau with L*_k the
    Lagrange basis over the n LG points (not over tau_0..tau_n, see docs/gpm.md). Computed once
    per ``n`` (read-only arrays: a transcription asks for the same few sizes hundreds of times).
    """
    tau, w = np.polynomial.legendre.leggauss(int(n))
    return _read_only(tau), _read_only(w)


@functools.lru_cache(maxsize=None)
def differentiation_matrix(n: int) -> np.ndarray:
    """The n x (n+1) Gauss pseudospectral differentiation matrix D_ki = dL_i/dtau(tau_k), eq. (52),
    computed once per ``n`` (read-only, as :func:`lg_nodes`).

    Rows k = 1..n are the LG points, columns i = 0..n the state nodes (tau_0 = -1 first).
    With Y(tau) = (1 + tau) P_n(tau), whose roots are the n+1 nodes, eq. (52) reads
    D_ki = Y'(tau_k) / ((tau_k - tau_i) Y'(tau_i)) for i != k and D_kk = Y''(tau_k) / (2 Y'(tau_k)).
    """
    tau_lg, _ = lg_nodes(n)
    tau = np.concatenate(([-1.0], tau_lg))
    p = np.polynomial.legendre.Legendre.basis(n)
    dp, ddp = p.deriv(1), p.deriv(2)
    y1 = (1.0 + tau) * dp(tau) + p(tau)            # (1 + tau) P_n' + P_n
    y2 = (1.0 + tau) * ddp(tau) + 2.0 * dp(tau)    # (1 + tau) P_n'' + 2 P_n'
    d = np.empty((n, n + 1))
    for k in range(1, n + 1):
        for i in range(n + 1):
            if i == k:
                d[k - 1, i] = y2[k] / (2.0 * y1[k])
            else:
                d[k - 1, i] = y1[k] / ((tau[k] - tau[i]) * y1[i])
    return _read_only(d)


class Barycentric:
    """Barycentric Lagrange interpolation (the second form; Berrut & Trefethen 2004) of the rows
    of ``values`` (m, len(nodes)), its weights computed once. Deterministic: scipy's
    BarycentricInterpolator multiplies each weight's factors in a random order drawn anew on every
    construction, so the same solution interpolated twice could differ in its last bits."""

    def __init__(self, nodes: np.ndarray, values: np.ndarray):
        self.nodes = np.asarray(nodes, dtype=float)
        self.values = np.asarray(values, dtype=float)
        # scaled by the capacity of the interval, as scipy does, so the products neither over- nor underflow
        d = 4.0 / (np.max(self.nodes) - np.min(self.nodes)) * (self.nodes[:, None] - self.nodes[None, :])
        np.fill_diagonal(d, 1.0)
        self.weights = 1.0 / np.prod(d, axis=1)

    def __call__(self, tau) -> np.ndarray:
        m = self.values.shape[0]
        t = np.ravel(np.asarray(tau, dtype=float))
        diff = t[:, None] - self.nodes[None, :]
        hit = diff == 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            c = self.weights / diff
            out = (c @ self.values.T) / np.sum(c, axis=1)[:, None]         # (len, m)
        rows, cols = np.nonzero(hit)
        out[rows] = self.values[:, cols].T                                # at a node: its value
        return out.T.reshape((m,) + np.shape(tau))


def gauss_costates(lam_g: np.ndarray, D: np.ndarray, w: np.ndarray, nx: int, n: int, scale: float,
              x_scale: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss pseudospectral costate mapping (Benson 2006, Garg et al. 2010).

    CasADi's Lagrangian is J/s + lam_g^T g with g the row-scaled constraints, so the
    multipliers of the unscaled constraints C_k = D X - (tf-t0)/2 f_k (eq. 53) and
    E = X_f - X_0 - (tf-t0)/2 sum w_k f_k (eq. 55) are mu_k = s lam_k / x_scale and
    nu = s lam_E / x_scale. Stationarity in U_k then gives H_u = 0 with
    lambda(tau_k) = -(mu_k / w_k + nu), in X_f lambda(tf) = -nu = dPhi/dx_f (+ bound
    multiplier), and in X_0 lambda(t0) = sum_k D_k0 mu_k - nu.
    """
    mu = (scale * lam_g[:nx * n].reshape((nx, n), order="F")) / x_scale[:, None]
    nu = scale * lam_g[nx * n:] / x_scale
    lam = -(mu / w[None, :] + nu[:, None])
    lam_t0 = mu @ D[:, 0] - nu
    return lam, lam_t0, -nu


def integration_matrix(nodes: np.ndarray, at: np.ndarray) -> np.ndarray:
    """I (len(at), len(nodes)) with I_jl = int_{-1}^{at_j} L_l(s) ds, L_l the Lagrange basis over
    ``nodes``: ``I @ f(nodes)`` integrates the interpolating polynomial of f from -1 to each
    ``at_j``. Built in the Legendre basis (well conditioned at Gauss points)."""
    nodes = np.asarray(nodes, dtype=float)
    m = nodes.size
    vander = np.polynomial.legendre.legvander(nodes, m - 1)          # f(nodes) = V c
    coeff_of_values = np.linalg.inv(vander)                          # c = V^-1 f
    out = np.empty((np.size(at), m))
    for col in range(m):
        c = np.polynomial.legendre.legint(coeff_of_values[:, col], lbnd=-1.0)
        out[:, col] = np.polynomial.legendre.legval(np.asarray(at, dtype=float), c)
    return out


@dataclass(frozen=True)
class Mesh:
    """A mesh of one phase in normalised time tau in [-1, 1] (eq. 45): interval k spans
    ``boundaries[k]..boundaries[k+1]`` and carries ``nodes[k]`` LG points. After a refinement,
    ``errors`` holds each interval's relative error estimate, ``iterations`` the refinement
    iterations done, ``tol`` the target and ``converged`` whether every error met it."""

    boundaries: tuple[float, ...]
    nodes: tuple[int, ...]
    errors: tuple[float, ...] | None = None
    iterations: int = 0
    tol: float | None = None
    converged: bool | None = None

    def __post_init__(self) -> None:
        b = tuple(float(v) for v in self.boundaries)
        n = tuple(int(v) for v in self.nodes)
        if len(b) != len(n) + 1 or not n:
            raise ParameterError("Mesh needs one more boundary than intervals", value=(len(b), len(n)),
                                 allowed="len(boundaries) == len(nodes) + 1 >= 2")
        if b[0] != -1.0 or b[-1] != 1.0 or any(not hi > lo for lo, hi in zip(b, b[1:])):
            raise ParameterError("Mesh boundaries must rise from -1 to 1", value=b,
                                 allowed="-1 = b_0 < b_1 < ... < b_K = 1")
        if any(not 1 <= k <= 400 for k in self.nodes) or any(k != v for k, v in zip(n, self.nodes)):
            raise ParameterError("Mesh node counts out of range", value=self.nodes, allowed="integers in [1, 400]")
        object.__setattr__(self, "boundaries", b)
        object.__setattr__(self, "nodes", n)

    @classmethod
    def uniform(cls, intervals: int, nodes: int) -> "Mesh":
        """``intervals`` equal intervals of ``nodes`` LG points each."""
        return cls(tuple(np.linspace(-1.0, 1.0, int(intervals) + 1)), (int(nodes),) * int(intervals))

    @property
    def intervals(self) -> int:
        return len(self.nodes)

    @property
    def total_nodes(self) -> int:
        return int(sum(self.nodes))

    @property
    def max_error(self) -> float:
        """The largest interval error estimate (NaN before any estimate)."""
        return max(self.errors) if self.errors else math.nan
