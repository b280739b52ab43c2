"""Issue 17: the twin says only what it shows. Forces as the chambers make them (no clip at the
valve's rating, suction pulls), chambers above a limit reported, the valve rule checked on every
program."""

import numpy as np
import pytest

from phr_sim.analysis import acceptance
from phr_sim.optimal import stages as optimal_stages
from phr_sim.params import Params
from phr_sim.twin import chambers, walk
from phr_sim.twin.twin import Twin
from tests import factories

P = Params()


@pytest.fixture(scope="module")
def stages(paper_stages):
    """The session's four paper stages (tests/conftest.py)."""
    return paper_stages


class _Frames:
    """A recorder keeping, per frame, the chambers' gauge pressures and MuJoCo's actuator forces."""

    def __init__(self):
        self.gauge, self.force, self.names = [], [], None

    def frame(self, t, twin, pn, prediction):
        self.names = pn.names
        self.gauge.append(pn.gauge())
        self.force.append(twin.data.actuator_force.copy())


def _recorded(stages, params):
    rec = _Frames()
    g = walk.gait_replay(stages, 2, params=params, recorder=rec)
    return g, rec


@pytest.fixture(scope="module")
def gait(stages):
    return _recorded(stages, P)


@pytest.fixture(scope="module")
def heavy_gait():
    """The paper's robot read with the 30 kg as the trunk alone (`trunk_30kg`, 41.26 kg in all):
    the default before issue 20, and the robot whose landing overloads the knees."""
    return _recorded(factories.optimised(design="trunk_30kg"), factories.robot(design="trunk_30kg"))


@pytest.mark.parametrize("gauge", [1.0e6, -20e3])
def test_mujoco_applies_any_chamber_pressure(gauge):
    """With the chamber model in charge (lag=False) the actuator force is gauge x area, whatever
    the gauge: 1 MPa (above the 0.8 MPa rating; clipped to 0.8 MPa before issue 17) and -20 kPa
    (suction pulls; 0 N before). Tolerance 1e-9 relative: MuJoCo multiplies ctrl by the gain."""
    twin = Twin(rig="single_leg", lag=False)
    i = twin.actuator_index["lf_thigh_cap"]
    twin.data.ctrl[i] = gauge
    twin.forward(force=True)
    assert twin.data.actuator_force[i] == pytest.approx(gauge * P.cylinder.cap_area_m2, rel=1e-9)


def test_the_gait_force_is_the_chamber_force_and_overpressure_is_reported(gait, heavy_gait):
    """The 30 kg trunk alone (`trunk_30kg`; the default robot until issue 20): the trunk dropping
    onto the knees drives knee cap chambers above the 0.8 MPa rating (0.98 MPa in 2 steps).
    MuJoCo's force is p A in every frame (1e-9 relative), the chambers above the rating are named
    with their peak and time, and the verdict fails. The default robot since issue 20 (the whole
    machine 30 kg, 11.3 kg lighter) lands on its knees below the rating (0.69 MPa): its force is
    p A as well, nothing is reported above the rating and the 2-step verdict passes."""
    g, rec = gait
    gauge, force = np.array(rec.gauge), np.array(rec.force)
    area = np.array([P.cylinder.cap_area_m2 if n.endswith("_cap") else -P.cylinder.rod_area_m2 for n in rec.names])
    np.testing.assert_allclose(force, gauge * area, rtol=1e-9, atol=1e-9)
    assert 0.6e6 < gauge.max() < P.valve.p_max_Pa
    assert gauge.min() < 0.0  # a chamber below atmosphere pulls
    assert not g.over_valve_rating
    assert g.metrics()["chambers_over_valve_rating"] == 0 and acceptance.gait_passes(g)

    g, rec = heavy_gait
    gauge, force = np.array(rec.gauge), np.array(rec.force)
    area = np.array([P.cylinder.cap_area_m2 if n.endswith("_cap") else -P.cylinder.rod_area_m2 for n in rec.names])
    np.testing.assert_allclose(force, gauge * area, rtol=1e-9, atol=1e-9)
    assert gauge.max() > P.valve.p_max_Pa + 0.1e6
    assert gauge.min() < 0.0  # a chamber below atmosphere pulls
    over = g.over_valve_rating
    assert over, "no chamber reported above the valve's rating"
    worst = max(over, key=lambda e: e.peak_Pa)
    k = int(np.argmax(gauge.max(axis=0)))
    assert worst.chamber == rec.names[k]
    assert worst.peak_Pa == pytest.approx(gauge[:, k].max(), abs=0.02e6)  # frames are 10 ms apart, the watch every step
    assert 0.0 < worst.t_first_s <= worst.t_peak_s and worst.time_above_s > 0.0
    m = g.metrics()
    assert m["chambers_over_valve_rating"] == len(over)
    assert {"chamber", "limit", "peak_MPa", "t_peak_s"} <= set(m["over_pressure"][0])
    assert not acceptance.gait_passes(g)


def test_a_chamber_compressed_above_its_regulator_is_reported():
    """A cap chamber connected to 0.2 MPa whose piston is pushed in: its pressure rises above the
    regulator's level, which is reported (limit "regulator") but does not fail the valve; one
    venting down from a higher level after a switch is not an excursion."""
    twin = Twin(rig="single_leg", lag=False)
    pn = chambers.Pneumatics(twin)
    names = list(pn.names)
    i = names.index("lf_thigh_cap")
    levels = np.zeros(len(names))
    levels[i] = 0.2e6
    pn._watch(np.where(np.arange(len(names)) == i, 0.2e6, 0.0), 0.001, 0.001, levels)
    pn._watch(np.where(np.arange(len(names)) == i, 0.25e6, 0.0), 0.002, 0.001, levels)
    (e,) = pn.excursions()
    assert (e.chamber, e.limit, e.limit_Pa, e.peak_Pa, e.t_first_s) == ("lf_thigh_cap", "regulator", 0.2e6, 0.25e6, 0.002)
    fresh = chambers.Pneumatics(Twin(rig="single_leg", lag=False))
    fresh._watch(np.where(np.arange(len(names)) == i, 0.5e6, 0.0), 0.001, 0.001, levels)  # still venting to 0.2
    assert fresh.excursions() == ()


# ----- item 2: one check of a valve program -----

from phr_sim import params as params_mod  # noqa: E402
from phr_sim.errors import ParameterError  # noqa: E402
from phr_sim.gait import layout as gait_layout  # noqa: E402
from phr_sim.pneumatics.program import Program, check_program  # noqa: E402
from phr_sim.twin import stage as twin_stage  # noqa: E402


def _dwells(program: Program) -> list[tuple[str, float, float]]:
    """Every segment between two switches of every actuator: (actuator, start, length), computed
    here without check_program."""
    out = []
    for name, times in program.times.items():
        switches = [t for k, t in enumerate(times) if program.levels[name][k] != (program.levels[name][k - 1] if k else 0.0)]
        out += [(name, a, b - a) for a, b in zip(switches[:-1], switches[1:])]
    return out


def test_the_closed_gait_with_a_25_kg_trunk_assembles_a_program_the_valve_can_run():
    """Issue 17: closed-gait design, 25 kg trunk. The push schedule's last segment (0.20 MPa) is cut
    to 88.8 ms by the end of its trace; the gait then switched the stance thigh-rod valve to the
    0.15 MPa hold: 0.15 -> 0.20 -> 0.15 with an 88.8 ms dwell, 12 times in 4 steps. Now no dwell
    between two switches is under the 0.1 s minimum action time (1e-9 s tolerance)."""
    p = params_mod.with_overrides(params_mod.load("closed_gait"), {"trunk": {"mass_kg": 25.0}})
    results = {n: optimal_stages.optimise(n, params=p) for n in (1, 2, 3, 4)}
    layout = gait_layout.gait_layout(results, params=p)
    s4 = layout.schedules[4]
    assert s4.durations[-1] == pytest.approx(0.0888, abs=1e-3)  # the cut segment is still in the stage's schedule
    short = [d for d in _dwells(gait_layout.gait_program(layout, 4, params=p)) if d[2] < p.valve.min_action_time_s - 1e-9]
    assert short == []


def test_check_program_names_the_chamber_the_instant_and_the_dwell():
    prog = Program()
    for t, lv in ((0.0, 0.15e6), (0.6112, 0.2e6), (0.7, 0.15e6)):
        prog.hold("lf_thigh_rod", t, lv)
    with pytest.raises(ParameterError, match=r"lf_thigh_rod: a dwell of 88\.8 ms at 0\.2 MPa, from t = 0\.6112 s"):
        check_program(prog, (0.15e6, 0.2e6))
    check_program(prog, (0.15e6, 0.2e6), end=0.7)  # the run's end cuts the last segment: allowed


@pytest.mark.parametrize("csv, fragment", [
    ("time_s,lf_shank_rod_MPa\n0,0.5\n0.02,0\n0.04,0.5\n", "dwell of 20.0 ms"),
    ("time_s,lf_shank_rod_MPa\n0,0.37\n", "0.37 MPa is no supply level"),
    ("time_s,lf_shank_rod_MPa\n0,0.1\n", "outside the valve's range"),
])
def test_a_replayed_csv_the_valve_cannot_run_is_refused(stages, csv, fragment):
    """phr replay --schedule: 20 ms dwells, a 0.37 MPa level no regulator gives and a 0.1 MPa
    command (below p_min, silently vented) were replayed before issue 17; now refused."""
    with pytest.raises(ParameterError, match=fragment):
        twin_stage.stage_replay(stages[1], program=Program.from_csv(csv))
    with pytest.raises(ParameterError, match=fragment):
        walk.gait_replay(stages, 1, program=Program.from_csv(csv))


# ----- items 4 and 6: the range counts the holding charge; a stance the valve cannot hold is refused -----

from dataclasses import replace  # noqa: E402

from phr_sim.analysis import cruise as analysis_cruise  # noqa: E402
from phr_sim.pneumatics import supply  # noqa: E402
from phr_sim.robot import statics  # noqa: E402


def test_the_corrected_range_counts_the_stance_holding_charge():
    """The landed knees must be raised from stage 3's 0.15 MPa to the stance's static need
    (0.360 MPa on the paper's robot, the whole machine 30 kg since issue 20; 0.500 MPa on the
    30 kg trunk alone, `trunk_30kg`, 41.26 kg in all): three cap chambers, counted. Before issue
    17 the corrected range left it out (125.69 m, either reading: Sec. 7's fixed stage pressures
    do not see the mass); with it 106.80 m isothermal, 96.59 m adiabatic (97.08 and 87.79 m on
    the 30 kg trunk; 0.01 m tolerance: the printed digits)."""
    cr = supply.corrected_range()
    assert statics.stance_knee_need_Pa() == pytest.approx(0.3600e6, abs=0.001e6)
    gap = cr.line("stance_hold").gas_per_step_kg - cr.line("dead_volume").gas_per_step_kg
    assert gap == pytest.approx(supply.stance_hold_kg(0.15e6), rel=1e-12)
    assert gap == pytest.approx(3 * supply.charge_mass("cap", 0.15e6, statics.stance_knee_need_Pa()), rel=1e-12)
    assert cr.line("dead_volume").range_m == pytest.approx(125.69, abs=0.01)
    assert cr.range_m == pytest.approx(96.59, abs=0.01) and cr.line("mass_isothermal").range_m == pytest.approx(106.80, abs=0.01)
    heavy = factories.robot(design="trunk_30kg")
    assert statics.stance_knee_need_Pa(params=heavy) == pytest.approx(0.5002e6, abs=0.001e6)
    cr = supply.corrected_range(params=heavy)
    assert cr.range_m == pytest.approx(87.79, abs=0.01) and cr.line("mass_isothermal").range_m == pytest.approx(97.08, abs=0.01)


def test_a_stance_the_valve_cannot_hold_is_refused():
    """A 35 kg trunk on the paper's robot: the knee needs 0.85 MPa, above the 0.8 MPa valve. The
    range is refused naming the joint, the pressure and the limit; the mass sweep reports NaN."""
    heavy = replace(P, trunk=replace(P.trunk, mass_kg=35.0))
    with pytest.raises(ParameterError, match=r"shank cylinder on its stop \(knee\).*0\.850 MPa.*<= 0\.8 MPa"):
        supply.corrected_range(params=heavy)
    with pytest.raises(ParameterError, match="0.850 MPa"):
        supply.cruising_range(params=heavy)
    m = analysis_cruise.range_vs_mass([35.0])
    assert np.isnan(m["range_isothermal_m"][0]) and "0.850 MPa" in m["notes"][0]


def _stance_knees_after(knee_Pa: float, *, params=P, duration_s: float = 1.5) -> dict[str, float]:
    """The stance tripod of stage 4's rig (the other tripod lifted and carried) with every stance knee's
    cap chamber held at ``knee_Pa`` for ``duration_s``: each knee's angle at the end (rad)."""
    from phr_sim.pneumatics.program import Program
    from phr_sim.robot.actions import TRIPOD_A
    from phr_sim.robot.statics import tripod_holds
    from phr_sim.twin import loop
    from phr_sim.twin.chambers import Pneumatics
    from phr_sim.twin.stage import stage_rig

    twin, _, _ = stage_rig(4, params=params)
    pn = Pneumatics(twin)
    program, holds = Program(), tripod_holds(params=params)
    for leg in TRIPOD_A:
        program.hold(f"{leg}_thigh_cap", 0.0, holds[f"{leg}_thigh_cap"])
        program.hold(f"{leg}_shank_cap", 0.0, knee_Pa)
    loop.run(twin, pn, program, duration_s, None, None, None)
    angles = twin.joint_angles()
    return {leg: angles[f"{leg}_shank"] for leg in TRIPOD_A}


def test_the_static_holding_need_is_what_holds_the_twins_stance():
    """The knee's static need (statics.stance_knee_need_Pa, the charge the corrected range counts) holds
    all three stance knees of the twin on their stops (within 2 mrad after 1.5 s); 15 % less lets the
    most loaded knee (the middle foot carries half the weight) fold off its stop by more than 10 mrad."""
    from phr_sim.robot import kinematics

    need = statics.stance_knee_need_Pa(params=P)
    stop = kinematics.stance_knee_angle(params=P)
    held = _stance_knees_after(need)
    assert all(abs(a - stop) < 2e-3 for a in held.values()), held
    short = _stance_knees_after(0.85 * need)
    assert max(abs(a - stop) for a in short.values()) > 10e-3, short
