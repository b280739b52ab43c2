"""The ISO 6358 flow law of a valve port: mass flow from the upstream and downstream pressures,
sonic conductance ``C`` and critical ratio ``b`` (ANR reference conditions).
"""

from __future__ import annotations

import numpy as np

from phr_sim.params import DEFAULT, Params
from phr_sim.robot.chamber_law import (  # noqa: F401 - the law's constants, re-exported
    LAMINAR_RATIO,
    NUMPY,
    P_ANR_PA,
    RHO_ANR_KG_M3,
    T_ANR_K,
    iso6358,
)


def mass_flow(p_up_abs, p_down_abs, T_up_K, *, params: Params = DEFAULT) -> np.ndarray:
    """ISO 6358 mass flow (kg/s) through the valve from ``p_up_abs`` to ``p_down_abs`` (Pa abs).

    ``qm = C p_up rho_0 sqrt(T0 / T_up)`` when choked (``p_down / p_up <= b``), times
    ``sqrt(1 - ((r - b) / (1 - b))^2)`` when subsonic, with ``rho_0 = 1.185 kg/m^3`` and
    ``T0 = 293.15 K`` (ISO 8778 ANR). Above ``r = LAMINAR_RATIO`` the flow falls linearly to zero
    at ``r = 1``. Zero where ``p_down >= p_up`` (this function is one-directional). Vectorised;
    the expression is :func:`phr_sim.robot.chamber_law.iso6358`, the one the optimiser uses.
    """
    C, b = params.valve.sonic_conductance_m3_s_Pa, params.valve.critical_ratio
    p_up, p_down, T_up = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p_up_abs, p_down_abs, T_up_K)))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = iso6358(NUMPY, p_up, p_down, T_up, C, b)
    return np.where((p_up > 0.0) & (p_down < p_up), q, 0.0)
