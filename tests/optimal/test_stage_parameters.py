"""The stage NLPs take the models' numbers as inputs (issue #14): one NLP per model structure, no
rebuild after a parameter change, and the same stage results as the previous path, where each
parameter set had NLPs of its own (the reference values below were computed with phr_sim at
4198d97, before the change)."""

import json
import math
from dataclasses import replace

import pytest

from phr_sim import cli, params
from phr_sim.optimal import gpm, stages
from phr_sim.params import Params
from phr_sim.robot import strokes

DEFAULT = Params()
VARIANTS = {
    "default": DEFAULT,
    "trunk_mass": replace(DEFAULT, trunk=replace(DEFAULT.trunk, mass_kg=DEFAULT.trunk.mass_kg * 1.2)),
    "geometry": replace(DEFAULT, thigh_pendulum=replace(DEFAULT.thigh_pendulum, r1_m=(0.113, 0.05825)),
                        shank=replace(DEFAULT.shank, length_m=0.26, mass_kg=0.5)),
}
ACTUATION = {"paper": "single", "rest-to-rest": "double", "min-time": "single"}

#: (variant, formulation, stage): (tf s, objective, theta(tf) rad, omega(tf) rad/s) at 4198d97.
REFERENCE = {
    ('default', 'paper', 1): (0.05073438513457978, 0.0011437122053848804, -1.3922706561447908, -13.72240510691433),
    ('default', 'paper', 2): (0.08950317812986901, 0.002017894496607467, -1.4932559372374907, -9.102848757712142),
    ('default', 'paper', 3): (0.041479720105046025, 0.0009354096282735595, -1.0497311515256946, 16.185873644534524),
    ('default', 'paper', 4): (0.3, 0.051466596000185244, -1.0855883227851262, 1.8394488881530418),
    ('default', 'rest-to-rest', 1): (0.08, 0.0006990138672693284, -1.3922706561447908, 0.0),
    ('default', 'rest-to-rest', 2): (0.1, 0.0036551184376350564, -1.4932559372374907, 0.0),
    ('default', 'rest-to-rest', 3): (0.1, 0.00028859317140907017, -1.0497311515256946, 0.0),
    ('default', 'rest-to-rest', 4): (0.3, 0.08609730493489151, -1.0855883227851262, 0.0),
    ('default', 'min-time', 1): (0.02129811228422748, 0.02129811228422748, -1.3922706561447908, -32.83286455490449),
    ('default', 'min-time', 2): (0.038171588971413935, 0.038171588971413935, -1.4932559372374907, -21.692806868936888),
    ('default', 'min-time', 3): (0.01866606359537781, 0.01866606359537781, -1.0497311515256946, 36.01251262317799),
    ('default', 'min-time', 4): (0.19849449606459987, 0.19849449606459987, -1.0855883227851262, 4.28768048635075),
    ('trunk_mass', 'paper', 1): (0.05073438513457978, 0.0011437122053848804, -1.3922706561447908, -13.72240510691433),
    ('trunk_mass', 'paper', 2): (0.08950317812986901, 0.002017894496607467, -1.4932559372374907, -9.102848757712142),
    ('trunk_mass', 'paper', 3): (0.041479720105046025, 0.0009354096282735595, -1.0497311515256946, 16.185873644534524),
    ('trunk_mass', 'paper', 4): (0.3, 0.06631065291937333, -1.0855883227851262, 1.8210257058910282),
    ('trunk_mass', 'rest-to-rest', 1): (0.08, 0.0006990138672693284, -1.3922706561447908, 0.0),
    ('trunk_mass', 'rest-to-rest', 2): (0.1, 0.0036551184376350564, -1.4932559372374907, 0.0),
    ('trunk_mass', 'rest-to-rest', 3): (0.1, 0.00028859317140907017, -1.0497311515256946, 0.0),
    ('trunk_mass', 'rest-to-rest', 4): (0.3, 0.11839206269419726, -1.0855883227851262, 0.0),
    ('trunk_mass', 'min-time', 1): (0.02129811228422748, 0.02129811228422748, -1.3922706561447908, -32.83286455490449),
    ('trunk_mass', 'min-time', 2): (0.038171588971413935, 0.038171588971413935, -1.4932559372374907, -21.692806868936888),
    ('trunk_mass', 'min-time', 3): (0.01866606359537781, 0.01866606359537781, -1.0497311515256946, 36.01251262317799),
    ('trunk_mass', 'min-time', 4): (0.21850726055236847, 0.21850726055236847, -1.0855883227851262, 3.937406570538844),
    ('geometry', 'paper', 1): (0.04151109151268261, 0.0009358415503207322, -1.3922706561447908, -16.799840345992717),
    ('geometry', 'paper', 2): (0.07273429755565652, 0.0016398784896785245, -1.4874175682144921, -11.114222776926873),
    ('geometry', 'paper', 3): (0.03501958491206296, 0.0007896676004265635, -1.0497311515256946, 19.17331857208052),
    ('geometry', 'paper', 4): (0.3, 0.024572959474275995, -1.0847295986948762, 2.0707120196050637),
    ('geometry', 'rest-to-rest', 1): (0.08, 0.00033175723079587684, -1.3922706561447908, 0.0),
    ('geometry', 'rest-to-rest', 2): (0.1, 0.0016527771389010064, -1.4874175682144921, 0.0),
    ('geometry', 'rest-to-rest', 3): (0.1, 0.00013543667512125727, -1.0497311515256946, 0.0),
    ('geometry', 'rest-to-rest', 4): (0.3, 0.04175279098732957, -1.0847295986948762, 0.0),
    ('geometry', 'min-time', 1): (0.017638469760526604, 0.017638469760526604, -1.3922706561447908, -39.658559039538936),
    ('geometry', 'min-time', 2): (0.03126329631281619, 0.03126329631281619, -1.4874175682144921, -26.16120336906565),
    ('geometry', 'min-time', 3): (0.015550401087654722, 0.015550401087654722, -1.0497311515256946, 43.227452465828094),
    ('geometry', 'min-time', 4): (0.15492031396658995, 0.15492031396658995, -1.0847295986948762, 5.355064362666052),
}
#: The closed-gait design's four stages (paper formulation) at 4198d97, as ``REFERENCE``.
CLOSED_GAIT_REFERENCE = {
    1: (0.04970987870234169, 0.0011207115709258803, -1.3922706561447908, -13.977724339962652),
    2: (0.08547958539933853, 0.0019275620058138191, -1.163316785582781, -9.533326535282763),
    3: (0.0417802748603161, 0.0009421601140127597, -1.0497311515256946, 16.03966533504004),
    4: (0.7000000000000001, 0.019736187536045197, -0.7556469631355918, 1.7338991748203127),
}
#: ``phr optimise --stage all --json`` at 4198d97, the stage fields ``CLI_KEYS`` of each stage.
CLI_KEYS = ('tf_s', 'p_min_MPa', 'p_max_MPa', 'p_mean_MPa', 'objective', 'theta_end_deg', 'omega_end_rad_s', 'arrival_speed_m_s')
CLI_REFERENCE = {
    1: (0.05073438513457978, 0.149999999014126, 0.15656315644275157, 0.15014137922814724, 0.0011437122053848804, -79.77123253700638, -13.72240510691433, 2.116260234394479),
    2: (0.08950317812986901, 0.14999999901427746, 0.15669428947313996, 0.15014912340850764, 0.002017894496607467, -85.55726293656036, -9.102848757712142, 1.1444992368601143),
    3: (0.041479720105046025, 0.14999999901378586, 0.15659050353105153, 0.1501673856264328, 0.0009354096282735595, -60.14516460583021, 16.185873644534524, 2.214380902664275),
    4: (0.3, 0.14999999923696308, 0.774783400078596, 0.3634846149188088, 0.051466596000185244, -62.199629184273434, 1.8394488881530418, 0.2114506891936434),
}


def _close(a: float, b: float) -> bool:
    """Equal to 1e-9 relative (absolute below 1): the issue's tolerance for unchanged stage results;
    measured differences are below 3e-14."""
    return abs(a - b) <= 1e-9 * max(1.0, abs(b))


@pytest.mark.parametrize("formulation", list(ACTUATION))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_stage_results_equal_the_previous_path(variant, formulation):
    """tf, J, theta(tf) and omega(tf) of every stage equal the values of the previous path to 1e-9;
    a fixed tf to the last bit (a walk's valve program is cut at it: one ulp moves a step boundary)."""
    for n in (1, 2, 3, 4):
        r = stages.optimise(n, formulation, ACTUATION[formulation], params=VARIANTS[variant])
        got = (r.tf_s, r.objective, r.theta_end(), r.omega_end())
        want = REFERENCE[(variant, formulation, n)]
        assert r.feasible
        assert all(_close(a, b) for a, b in zip(got, want)), (n, got, want)
        assert formulation == "min-time" or r.tf_s == want[0], (n, r.tf_s, want[0])


def test_closed_gait_stages_equal_the_previous_path():
    """The closed-gait design (stage 4 takes 0.7 s, not the paper's 0.3 s): as above, tf to the
    last bit (its README walk moved by 0.6 % when tf came out one ulp lower)."""
    p = params.load("closed_gait")
    for n, want in CLOSED_GAIT_REFERENCE.items():
        r = stages.optimise(n, params=p)
        got = (r.tf_s, r.objective, r.theta_end(), r.omega_end())
        assert all(_close(a, b) for a, b in zip(got, want)) and r.tf_s == want[0], (n, got, want)


def test_a_parameter_change_rebuilds_no_nlp():
    """After the four stages are solved once, changing the trunk mass (a number the stance model
    reads) or the geometry (every model's) builds no NLP (gpm.build_count stays), and the results
    move with the parameters: stage 4's J changes by more than 1 %."""
    base = stages.optimise_gait(DEFAULT)
    builds = gpm.build_count()
    for name in ("trunk_mass", "geometry"):
        res = stages.optimise_gait(VARIANTS[name])
        assert gpm.build_count() == builds, name
        assert abs(res[4].objective / base[4].objective - 1.0) > 0.01


def test_stages_of_one_structure_share_one_nlp():
    """Stages 1 and 3 (the shank swings, driven by the rod and by the cap) are one structure: one
    NLP; the thigh swing and the stance are others; a geometry change keeps every structure."""
    one, three = strokes.stage(1), strokes.stage(3)
    assert one.model.structure == three.model.structure
    assert stages.transcription(one, "paper") is stages.transcription(three, "paper")
    assert len({strokes.stage(n).model.structure for n in (1, 2, 3, 4)}) == 3
    moved = strokes.stage(1, params=VARIANTS["geometry"])
    assert moved.model.structure == one.model.structure and moved.model.constants != one.model.constants


def test_cli_optimise_all_json_is_unchanged(capsys):
    """``phr optimise --stage all --json``: every stage's numbers as at 4198d97 to 1e-9."""
    assert cli.main(["optimise", "--stage", "all", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for row in out["stages"]:
        got = tuple(row[k] for k in CLI_KEYS)
        assert all(_close(a, b) for a, b in zip(got, CLI_REFERENCE[row["stage"]])), (row["stage"], got)
        assert math.isfinite(row["solve_time_s"])
