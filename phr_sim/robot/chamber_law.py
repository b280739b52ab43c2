"""The chamber's physics written once for two backends: numpy (the twin) and CasADi (the optimiser).

ISO 6358 flow through a valve port and the polytropic energy balance of a chamber behind it
(``docs/pneumatics.md`` sections 3 and 4 derive both). Each function takes a backend namespace
``m`` first (:data:`NUMPY` or :data:`CASADI`, as :mod:`phr_sim.robot.kinematics` does with its
scalar and array namespaces), so the expression the optimiser differentiates is the expression the
twin evaluates. The twin keeps its float and numba fast paths (:mod:`phr_sim.pneumatics.chamber`,
:mod:`phr_sim.pneumatics.chamber_kernel`); tests hold them equal to this law to 1e-12.

No branch is smoothed. Every branch is an exact ``where`` (CasADi ``if_else``), and the law is
continuous through all of them: the choked/subsonic switch at ``r = b`` is C1 (both slopes
vanish there), the laminar stretch at ``r = r_lam`` joins with a slope jump, and at flow reversal
(``p_port = p``) both directions give ``C rho_0 sqrt(T0 / T_up) k_lam |p_port - p|``, so only the
upstream temperature's square root changes the slope there. IPOPT handles these kinks without a
blend (measured in ``docs/gpm.md``, "The valve-true stage").

It lives in the robot layer (the chamber is part of the robot) because the optimiser, which sits
below the pneumatics package, must evaluate it too.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np

# ISO 6358 reference conditions: the standard reference atmosphere ANR of ISO 8778
# (100 kPa, 20 degC, 65 % relative humidity), at which air has this density.
RHO_ANR_KG_M3 = 1.185


T_ANR_K = 293.15


P_ANR_PA = 100e3


# Above this downstream/upstream ratio the ISO 6358 subsonic law (slope -> infinity at r = 1) is
# replaced by a straight line to zero flow at r = 1, as in Simscape's "laminar flow pressure
# ratio". It keeps the ODE Lipschitz near equilibrium; it changes the flow only within 0.1 % of
# equilibrium.
LAMINAR_RATIO = 0.999  # a numerical regularisation, not a property of the valve


#: numpy backend (arrays or floats).
NUMPY = SimpleNamespace(sqrt=np.sqrt, where=np.where, fmax=np.maximum, fmin=np.minimum)


#: CasADi backend (SX/MX expressions): the same operations, branches as ``if_else``.
CASADI = SimpleNamespace(sqrt=ca.sqrt, where=ca.if_else, fmax=ca.fmax, fmin=ca.fmin)


def laminar_gain(b: float) -> float:
    """``g_lam = sqrt(1 - s_lam^2)``, ``s_lam = (r_lam - b) / (1 - b)``: the subsonic factor at the
    start of the laminar stretch."""
    s = (LAMINAR_RATIO - b) / (1.0 - b)
    return math.sqrt(1.0 - s * s)


def iso6358(m, p_up, p_down, T_up, C: float, b: float):
    """ISO 6358 mass flow (kg/s) from ``p_up`` to ``p_down <= p_up`` (Pa abs), upstream at ``T_up``::

        qm = k,                                  r <= b        (choked)
        qm = k sqrt(1 - ((r - b) / (1 - b))^2),  b < r <= r_lam (subsonic)
        qm = k g_lam (1 - r) / (1 - r_lam),      r > r_lam     (laminar stretch)

    with ``k = C p_up rho_0 sqrt(T0 / T_up)`` and ``r = p_down / p_up``.
    """
    k = C * p_up * RHO_ANR_KG_M3 * m.sqrt(T_ANR_K / T_up)
    r = p_down / p_up
    s = m.fmax((m.fmin(r, LAMINAR_RATIO) - b) / (1.0 - b), 0.0)
    subsonic = k * m.sqrt(1.0 - s * s)
    laminar = k * laminar_gain(b) * (1.0 - r) / (1.0 - LAMINAR_RATIO)
    return m.where(r <= b, k, m.where(r <= LAMINAR_RATIO, subsonic, laminar))


def port_flows(m, p_port, p, T_supply, T_chamber, C: float, b: float):
    """``(qm_in, qm_out)`` (kg/s, each >= 0) of a chamber at ``p`` behind a port at ``p_port`` (Pa
    abs): inflow from the port at ``T_supply`` when ``p_port >= p``, else outflow at the chamber's
    own ``T_chamber``."""
    inflow = p_port >= p
    hi, lo = m.fmax(p_port, p), m.fmin(p_port, p)
    q = iso6358(m, hi, lo, m.where(inflow, T_supply, T_chamber), C, b)
    return m.where(inflow, q, 0.0), m.where(inflow, 0.0, q)


def chamber_rates(p, mass, V, dV, q_in, q_out, *, n: float, R: float, T_supply: float):
    """``(dp/dt, dm/dt)`` of the polytropic chamber (any backend: only arithmetic)::

        dp/dt = n (R (T_s qm_in - T_ch qm_out) - p dV/dt) / V,   T_ch = p V / (m R)
        dm/dt = qm_in - qm_out
    """
    T_ch = p * V / (mass * R)
    return n * (R * (T_supply * q_in - T_ch * q_out) - p * dV) / V, q_in - q_out


def piston_travel(l, l_min: float, l_max: float, cap):
    """A chamber's piston travel from its closed end at cylinder length ``l`` (m): ``l - l_min`` on
    the cap side (``cap`` True), ``l_max - l`` on the rod side; ``cap`` a bool (``l`` any backend's
    expression) or a boolean array as ``l`` broadcasts (numpy)."""
    if isinstance(cap, (bool, np.bool_)):
        return l - l_min if cap else l_max - l
    return np.where(cap, l - l_min, l_max - l)


def chamber_volume(area, travel, dead: float):
    """The chamber's volume ``V = A x + V_dead`` (m^3) at piston travel ``x`` (:func:`piston_travel`):
    the swept part and the dead volume left at the end of the stroke (any backend: only arithmetic)."""
    return area * travel + dead

