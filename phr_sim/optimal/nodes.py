"""Grid mathematics of the Legendre-Gauss pseudospectral method (paper Sec. 5): the LG points and
Gauss weights (eqs. 49, 55, 56), the differentiation matrix (eq. 52), barycentric Lagrange
interpolation (eqs. 48, 50) and the Gauss pseudospectral costate map. Pure NumPy, no CasADi.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lg_nodes", "differentiation_matrix", "Barycentric", "gauss_costates"]


# --------------------------------------------------------------------------------------------
# Legendre-Gauss nodes and the differentiation matrix
# --------------------------------------------------------------------------------------------
def lg_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The n Legendre-Gauss points tau_1..tau_n in (-1, 1) and their Gauss weights w_k.

    The weights are those of eqs. (55) and (56): w_k = int_{-1}^{1} L*_k(tau) dtau with L*_k the
    Lagrange basis over the n LG points (not over tau_0..tau_n, see docs/gpm.md).
    """
    tau, w = np.polynomial.legendre.leggauss(int(n))
    return tau, w


def differentiation_matrix(n: int) -> np.ndarray:
    """The n x (n+1) Gauss pseudospectral differentiation matrix D_ki = dL_i/dtau(tau_k), eq. (52).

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
    return d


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
