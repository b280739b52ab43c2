"""Matrix operators of the plane (paper eqs. 1 and 4): rotations, the skew operator, the p/q split.

Every function takes scalars or numpy arrays of angles; a rotation of an array of angles has shape
``(2, 2, *theta.shape)``, and :func:`apply` rotates 2-vectors stacked on the first axis.
"""

from __future__ import annotations

import numpy as np

#: Unit vectors e1, e2 of the plane.
E1 = np.array([1.0, 0.0])


E2 = np.array([0.0, 1.0])


#: S(1), the skew operator: ``S(w) = w S(1)``, ``dR/dt = R S(omega)`` (eq. 6).
S1 = np.array([[0.0, -1.0], [1.0, 0.0]])


def S(w=1.0) -> np.ndarray:
    """The skew matrix ``S(w) = [[0, -w], [w, 0]]``; stacked along the last axes for arrays."""
    w = np.asarray(w, dtype=float)
    z = np.zeros_like(w)
    return np.array([[z, -w], [w, z]])


def R(theta) -> np.ndarray:
    """The rotation ``R(theta) = [[cos, -sin], [sin, cos]]`` (eq. 1); ``R R^T = I``, ``det R = 1``."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def pq(theta) -> tuple[np.ndarray, np.ndarray]:
    """The split ``R(theta) = p I + q S(1)`` with ``p^2 + q^2 = 1`` (eq. 4): ``p = cos``, ``q = sin``."""
    theta = np.asarray(theta, dtype=float)
    return np.cos(theta), np.sin(theta)


def from_pq(p, q) -> np.ndarray:
    """``p I + q S(1)`` (eq. 4), the rotation whose cosine is ``p`` and sine ``q``."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return np.array([[p, -q], [q, p]])


def apply(rot: np.ndarray, vec) -> np.ndarray:
    """``rot @ vec`` for a rotation (stack) and a 2-vector (stack on the first axis), broadcast."""
    vec = np.asarray(vec, dtype=float)
    return np.einsum("ij...,j...->i...", rot, vec)


def angle(vec) -> np.ndarray:
    """The angle of the 2-vector(s) ``vec`` (first axis) from e1: the inverse of ``R(theta) e1``."""
    vec = np.asarray(vec, dtype=float)
    return np.arctan2(vec[1], vec[0])


def wrap(theta) -> np.ndarray:
    """``theta`` brought into (-pi, pi]."""
    theta = np.asarray(theta, dtype=float)
    return np.pi - np.mod(np.pi - theta, 2.0 * np.pi)
