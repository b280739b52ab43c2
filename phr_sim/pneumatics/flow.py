"""The ISO 6358 flow law of a valve port: mass flow from the upstream and downstream pressures,
sonic conductance ``C`` and critical ratio ``b`` (ANR reference conditions).
"""

from __future__ import annotations

import math

import numpy as np

from phr_sim.params import DEFAULT, Params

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


def mass_flow(p_up_abs, p_down_abs, T_up_K, *, params: Params = DEFAULT) -> np.ndarray:
    """ISO 6358 mass flow (kg/s) through the valve from ``p_up_abs`` to ``p_down_abs`` (Pa abs).

    ``qm = C p_up rho_0 sqrt(T0 / T_up)`` when choked (``p_down / p_up <= b``), times
    ``sqrt(1 - ((r - b) / (1 - b))^2)`` when subsonic, with ``rho_0 = 1.185 kg/m^3`` and
    ``T0 = 293.15 K`` (ISO 8778 ANR). Above ``r = LAMINAR_RATIO`` the flow falls linearly to zero
    at ``r = 1``. Zero where ``p_down >= p_up`` (this function is one-directional). Vectorised.
    """
    C, b = params.valve.sonic_conductance_m3_s_Pa, params.valve.critical_ratio
    p_up, p_down, T_up = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p_up_abs, p_down_abs, T_up_K)))
    k = C * p_up * RHO_ANR_KG_M3 * np.sqrt(T_ANR_K / T_up)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(p_up > 0.0, p_down / p_up, 1.0)
    s = np.clip((np.minimum(r, LAMINAR_RATIO) - b) / (1.0 - b), 0.0, 1.0)
    g = np.sqrt(1.0 - s * s)
    s_lam = (LAMINAR_RATIO - b) / (1.0 - b)
    g_lam = math.sqrt(1.0 - s_lam * s_lam)
    g = np.where(r > LAMINAR_RATIO, g_lam * (1.0 - r) / (1.0 - LAMINAR_RATIO), g)
    return np.where(r < 1.0, k * g, 0.0)
