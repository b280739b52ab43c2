"""The paper's claims, as printed: every number phr paper checks (Secs. 6-7), and Sec. 7's stage
claims beside constant-pressure strokes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from phr_sim.params import DEFAULT, MPA, Params
from phr_sim.robot.strokes import constant_stroke, stage

_P6, _S7B = "Sec. 6, parameters", "Sec. 7, stage boundaries"


@dataclass(frozen=True)
class StageClaimCheck:
    """One of the paper's stage claims beside what our model gives."""

    stage: int
    claim: str
    ours: str
    verdict: str
    reason: str


def paper_comparison(*, params: Params = DEFAULT, inertia: str = "links") -> list[StageClaimCheck]:
    """Sec. 7's stage results (0.15 MPa / 0.08 s, ..., 0.5 MPa / 0.3 s) beside constant-pressure strokes."""
    out = []
    for number in (1, 2, 3, 4):
        st = stage(number, params=params, inertia=inertia)
        claim = st.claim
        stroke = constant_stroke(st, claim.p_MPa * MPA)
        t = stroke.t_s
        close = math.isfinite(t) and abs(t - claim.tf_s) <= 0.1 * claim.tf_s
        out.append(StageClaimCheck(
            number, f"{claim.p_MPa:g} MPa, {claim.tf_s:g} s",
            f"a constant {claim.p_MPa:g} MPa stroke reaches the stop in {t:.4g} s at {abs(stroke.omega_end):.3g} rad/s",
            "reproduced" if close else "not reproduced",
            "within 10 % of the paper's time" if close else
            f"the stroke ends on its stop at {t:.3g} s; to take {claim.tf_s:g} s the pressure would have to be below the valve's {params.valve.p_min_Pa / MPA:g} MPa" if t < claim.tf_s else
            f"our stage is {t / claim.tf_s:.2f} x slower (inertia='{inertia}')",
        ))
    fastest = constant_stroke(stage(4, params=params, inertia=inertia), params.valve.p_max_Pa).t_s
    extra = [(1, 0.1e6, 0.1, "0.1 MPa if 0.1 s"), (4, 0.6e6, 0.1, "0.6 MPa in 0.1 s (not smooth)")]
    for number, p, tf, text in extra:
        st = stage(number, params=params, inertia=inertia)
        t = constant_stroke(st, p).t_s
        out.append(StageClaimCheck(number, text, f"a constant {p / MPA:g} MPa stroke takes {t:.4g} s",
                         "reproduced" if math.isfinite(t) and abs(t - tf) <= 0.1 * tf else "not reproduced",
                         "below the valve's minimum it does not act at all" if p < params.valve.p_min_Pa else
                         f"{t / tf:.2g} x the claimed time: even {params.valve.p_max_Pa / MPA:g} MPa needs {fastest:.3g} s"))
    return out


@dataclass(frozen=True)
class PaperClaim:
    """One number the paper prints: what it is, where, the value as printed, its unit."""

    quantity: str
    section: str
    printed: str
    unit: str


def _c(quantity, section, printed, unit):
    return PaperClaim(quantity, section, printed, unit)


#: Every numeric claim of Secs. 6 and 7 (paper.txt), extracted once. A number the paper repeats with
#: the same meaning (the cylinder lengths in Sec. 7, the valve's 0.15 MPa and 0.1 s, the 0.2 m step
#: in both conclusions) has one row where it is first stated, except where the repetition is a
#: claim of its own. Each row of the report is one claim: the simulated and corrected rows of the
#: range are separate claims of the same printed number.
CLAIMS_PAPER: tuple[PaperClaim, ...] = (
    # Sec. 6: the structure parameters and the stroke profile
    _c("thigh r1 x", _P6, "111.5", "mm"), _c("thigh r1 y", _P6, "58.25", "mm"),
    _c("thigh r2 x", _P6, "272.5", "mm"), _c("thigh r2 y", _P6, "31.75", "mm"),
    _c("thigh length", _P6, "250", "mm"),
    _c("shank r1 x", _P6, "155.5", "mm"), _c("shank r1 y", _P6, "-58.25", "mm"),
    _c("shank r2 x", _P6, "-197.5", "mm"), _c("shank r2 y", _P6, "-58.25", "mm"),
    _c("hip in the leg-unit frame r_f x", _P6, "463", "mm"), _c("hip in the leg-unit frame r_f y", _P6, "216.5", "mm"),
    _c("shank length", _P6, "338", "mm"),
    _c("thigh cylinder initial length", _P6, "198", "mm"), _c("shank cylinder initial length", _P6, "248", "mm"),
    _c("cylinder stroke", _P6, "50", "mm"), _c("cylinder acceleration", _P6, "10000", "mm/s^2"),
    _c("valve minimum action time", _P6, "0.1", "s"), _c("stroke time at 10 m/s^2", _P6, "0.1", "s"),
    # Sec. 6, Figs. 9-18 (sec6.rows)
    _c("foot x, start of swing", "Sec. 6, Fig. 9", "-65", "mm"), _c("foot y, start of swing", "Sec. 6, Fig. 9", "506", "mm"),
    _c("foot x, end of swing", "Sec. 6, Fig. 9", "-255.8", "mm"), _c("foot y, end of swing", "Sec. 6, Fig. 9", "-445.5", "mm"),
    _c("step forward, foot", "Sec. 6, Fig. 9", "190", "mm"), _c("foot height change", "Sec. 6, Fig. 9", "60", "mm"),
    _c("thigh angle, start of swing", "Sec. 6, Fig. 10", "-62.2", "deg"),
    _c("thigh angle, end of swing", "Sec. 6, Fig. 10", "-85.56", "deg"),
    _c("thigh angle range", "Sec. 6, Fig. 10", "23.36", "deg"),
    _c("shank angle, stance", "Sec. 6, Fig. 10", "-60", "deg"),
    _c("shank angle, lifted", "Sec. 6, Fig. 10", "-79.64", "deg"),
    _c("shank angle range", "Sec. 6, Fig. 10", "19.64", "deg"),
    _c("thigh cylinder angle, start", "Sec. 6, Fig. 11", "31.42", "deg"),
    _c("thigh cylinder angle, end", "Sec. 6, Fig. 11", "33.92", "deg"),
    _c("thigh cylinder angle range", "Sec. 6, Fig. 11", "2.5", "deg"),
    _c("shank cylinder angle, stance", "Sec. 6, Fig. 11", "-25.15", "deg"),
    _c("shank cylinder angle, lifted", "Sec. 6, Fig. 11", "-32.03", "deg"),
    _c("shank cylinder angle range", "Sec. 6, Fig. 11", "6.87", "deg"),
    _c("thigh angular velocity, end of swing", "Sec. 6, Fig. 12", "7.552", "rad/s"),
    _c("shank angular velocity, end of lift", "Sec. 6, Fig. 12", "6.192", "rad/s"),
    _c("shank angular velocity, end of lowering", "Sec. 6, Fig. 12", "6.898", "rad/s"),
    _c("thigh cylinder angular velocity, max", "Sec. 6, Fig. 13", "0.6729", "rad/s"),
    _c("shank cylinder angular velocity, end of lift", "Sec. 6, Fig. 13", "1.958", "rad/s"),
    _c("shank cylinder angular velocity, end of lowering", "Sec. 6, Fig. 13", "2.063", "rad/s"),
    _c("thigh angular acceleration, start", "Sec. 6, Fig. 14", "-86.99", "rad/s^2"),
    _c("thigh angular acceleration, end", "Sec. 6, Fig. 14", "-80.26", "rad/s^2"),
    _c("shank angular acceleration, start of lift", "Sec. 6, Fig. 14", "-73.17", "rad/s^2"),
    _c("shank angular acceleration, end of lift", "Sec. 6, Fig. 14", "-54.33", "rad/s^2"),
    _c("shank angular acceleration, start of lowering", "Sec. 6, Fig. 14", "64.88", "rad/s^2"),
    _c("shank angular acceleration, end of lowering", "Sec. 6, Fig. 14", "92.57", "rad/s^2"),
    _c("thigh cylinder angular acceleration, start", "Sec. 6, Fig. 15", "22.45", "rad/s^2"),
    _c("thigh cylinder angular acceleration, end", "Sec. 6, Fig. 15", "-29.38", "rad/s^2"),
    _c("shank cylinder angular acceleration, start of lift", "Sec. 6, Fig. 15", "-27.79", "rad/s^2"),
    _c("shank cylinder angular acceleration, end of lift", "Sec. 6, Fig. 15", "0", "rad/s^2"),
    _c("shank cylinder angular acceleration, start of lowering", "Sec. 6, Fig. 15", "20.22", "rad/s^2"),
    _c("shank cylinder angular acceleration, end of lowering", "Sec. 6, Fig. 15", "41.47", "rad/s^2"),
    _c("hip over foot x, start of push", "Sec. 6, Fig. 16", "258.5", "mm"),
    _c("hip over foot y, start of push", "Sec. 6, Fig. 16", "440.9", "mm"),
    _c("hip over foot x, end of push", "Sec. 6, Fig. 16", "52.4", "mm"),
    _c("hip over foot y, end of push", "Sec. 6, Fig. 16", "508.4", "mm"),
    _c("forward displacement of one push", "Sec. 6, Fig. 16", "206.1", "mm"),
    _c("vertical displacement of one push", "Sec. 6, Fig. 16", "675", "mm"),
    _c("body velocity x, max", "Sec. 6, Fig. 17", "4.48", "m/s"),
    _c("body velocity y, extreme", "Sec. 6, Fig. 17", "-0.461", "m/s"),
    _c("body velocity ratio x / y", "Sec. 6, Fig. 17", "10", "1"),
    _c("body acceleration x, max", "Sec. 6, Fig. 18", "72.98", "m/s^2"),
    _c("body acceleration y, max", "Sec. 6, Fig. 18", "32.37", "m/s^2"),
    # Sec. 6, conclusion (4)
    _c("step length", "Sec. 6, conclusion 4", "0.2", "m"),
    _c("cylinder strokes per step", "Sec. 6, conclusion 4", "4", "1"),
    _c("low-pressure (swing) strokes per step", "Sec. 6, conclusion 4", "3", "1"),
    # Sec. 7: boundary values and bounds of the four stages (sec6.rows has the four magnitudes)
    _c("boundary magnitude, stage 1/3 shank, stance (pi/3)", _S7B, "60", "deg"),
    _c("boundary magnitude, stage 1/3 shank, lifted (0.44 pi)", _S7B, "79.2", "deg"),
    _c("boundary magnitude, stage 2/4 thigh, retracted (0.346 pi)", _S7B, "62.28", "deg"),
    _c("boundary magnitude, stage 2/4 thigh, extended (0.475 pi)", _S7B, "85.5", "deg"),
    _c("stage 1 start angle (text)", _S7B, "60", "deg"), _c("stage 1 end angle (text)", _S7B, "79.64", "deg"),
    _c("stage 2 start angle (text)", _S7B, "62.2", "deg"), _c("stage 2 end angle (text)", _S7B, "85.56", "deg"),
    _c("stage 2/4 thigh bound, lower (0.34 pi)", _S7B, "61.2", "deg"),
    _c("stage 2/4 thigh bound, upper (0.48 pi)", _S7B, "86.4", "deg"),
    _c("stage 1 angular velocity bound", _S7B, "10", "rad/s"), _c("stage 2 angular velocity bound", _S7B, "10", "rad/s"),
    _c("stage 3 angular velocity bound", _S7B, "10", "rad/s"), _c("stage 4 angular velocity bound", _S7B, "10", "rad/s"),
    _c("stage 1 final angular velocity", _S7B, "0", "rad/s"), _c("stage 2 final angular velocity", _S7B, "0", "rad/s"),
    _c("stage 3 final angular velocity", _S7B, "0", "rad/s"), _c("stage 4 final angular velocity", _S7B, "0", "rad/s"),
    _c("valve minimum pressure", _S7B, "0.15", "MPa"), _c("valve maximum pressure", _S7B, "0.8", "MPa"),
    # Sec. 7: bodies
    _c("shank mass m_s", "Sec. 7, bodies", "0.8154", "kg"),
    _c("shank inertia about the knee J_s", "Sec. 7, bodies", "0.0492", "kg m^2"),
    _c("shank centre of mass r_ms x", "Sec. 7, bodies", "0.223", "m"),
    _c("shank centre of mass r_ms y", "Sec. 7, bodies", "0", "m"),
    _c("thigh+shank mass m_ts", "Sec. 7, bodies", "1.576", "kg"),
    _c("thigh+shank inertia about the hip J_ts", "Sec. 7, bodies", "0.1276", "kg m^2"),
    _c("thigh+shank centre of mass x", "Sec. 7, bodies", "0.2", "m"),
    _c("thigh+shank centre of mass y", "Sec. 7, bodies", "0.133", "m"),
    _c("body mass m_b", "Sec. 7, bodies", "30", "kg"),
    _c("leg mass m_l", "Sec. 7, bodies", "1.576", "kg"),
    _c("leg inertia about the foot tip J1", "Sec. 7, bodies", "0.1247", "kg m^2"),
    _c("leg centre of mass r_m1 x", "Sec. 7, bodies", "0.227", "m"),
    _c("leg centre of mass r_m1 y", "Sec. 7, bodies", "0.059", "m"),
    _c("cylinder tube mass m1", "Sec. 7, bodies", "0.257", "kg"),
    _c("cylinder tube inertia J1", "Sec. 7, bodies", "5.3e-4", "kg m^2"),
    _c("cylinder tube centre l_m1", "Sec. 7, bodies", "0.069", "m"),
    _c("cylinder rod mass m2", "Sec. 7, bodies", "0.043", "kg"),
    _c("cylinder rod inertia J2", "Sec. 7, bodies", "2.15e-4", "kg m^2"),
    _c("cylinder rod centre l_m2", "Sec. 7, bodies", "0.058", "m"),
    # Sec. 7: the stage results (Figs. 19-22)
    _c("stage 1 pressure", "Sec. 7, Fig. 19", "0.15", "MPa"), _c("stage 1 control time", "Sec. 7, Fig. 19", "0.08", "s"),
    _c("stage 1 pressure for a 0.1 s stroke", "Sec. 7, Fig. 19", "0.1", "MPa"),
    _c("stage 1 time at 0.1 MPa", "Sec. 7, Fig. 19", "0.1", "s"),
    _c("stage 2 pressure", "Sec. 7, Fig. 20", "0.15", "MPa"), _c("stage 2 control time", "Sec. 7, Fig. 20", "0.1", "s"),
    _c("stage 3 pressure", "Sec. 7, Fig. 21", "0.15", "MPa"),
    _c("stage 4 pressure", "Sec. 7, Fig. 22", "0.5", "MPa"), _c("stage 4 control time", "Sec. 7, Fig. 22", "0.3", "s"),
    _c("stage 4 pressure for a 0.1 s stroke", "Sec. 7, Fig. 22", "0.6", "MPa"),
    _c("stage 4 time at 0.6 MPa", "Sec. 7, Fig. 22", "0.1", "s"),
    # Sec. 7: conclusions
    _c("whole machine mass", "Sec. 7, conclusion 1", "30", "kg"),
    _c("gas pressure stages needed", "Sec. 7, conclusion 2", "2", "1"),
    _c("pressure sum 0.15 x 3 x 3 + 0.5", "Sec. 7, conclusion 3", "1.85", "MPa"),
    _c("gas per step, paper's own count", "Sec. 7, conclusion 3", "0.04", "MPa L"),
    _c("gas per step, corrected", "Sec. 7, conclusion 3", "0.04", "MPa L"),
    _c("gas per step, simulated walk", "Sec. 7, conclusion 3", "0.04", "MPa L"),
    _c("cylinder bore", "Sec. 7, conclusion 3", "32", "mm"),
    _c("bottle volume", "Sec. 7, conclusion 3", "8", "L"),
    _c("bottle pressure", "Sec. 7, conclusion 3", "15", "MPa"),
    _c("steps per bottle, paper's arithmetic", "Sec. 7, conclusion 3", "3000", "1"),
    _c("steps per bottle, corrected", "Sec. 7, conclusion 3", "3000", "1"),
    _c("steps per bottle, simulated walk", "Sec. 7, conclusion 3", "3000", "1"),
    _c("step length", "Sec. 7, conclusion 3", "0.2", "m"),
    _c("step length, simulated walk", "Sec. 7, conclusion 3", "0.2", "m"),
    _c("cruising range, paper's arithmetic", "Sec. 7, conclusion 3", "600", "m"),
    _c("cruising range, corrected", "Sec. 7, conclusion 3", "600", "m"),
    _c("cruising range, simulated walk", "Sec. 7, conclusion 3", "600", "m"),
)


#: The order of the report's sections (the paper's order); figures sit under their own section.
SECTION_ORDER = (
    _P6, *(f"Sec. 6, Fig. {n}" for n in range(9, 19)), "Sec. 6, conclusion 4",
    _S7B, "Sec. 7, bodies", *(f"Sec. 7, Fig. {n}" for n in range(19, 23)),
    "Sec. 7, conclusion 1", "Sec. 7, conclusion 2", "Sec. 7, conclusion 3",
)
