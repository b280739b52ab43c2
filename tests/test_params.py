"""Parameters: the paper's numbers in SI, TOML overrides with units, refusal of bad values."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from phr_sim import params
from phr_sim.errors import ParameterError


def test_paper_numbers_in_si():
    p = params.Params()
    assert p.thigh_pendulum.r1_m == (0.1115, 0.05825)  # Sec. 6, mm -> m
    assert p.thigh_pendulum.r2_m == (0.2725, 0.03175)
    assert p.shank_pendulum.r1_m == (0.1555, -0.05825)
    assert p.shank_pendulum.r2_m == (-0.1975, -0.05825)
    assert (p.thigh.length_m, p.shank.length_m) == (0.250, 0.338)
    assert (p.cylinder.length_min_m, p.cylinder.length_max_m) == (0.198, pytest.approx(0.248, abs=1e-15))
    assert p.cylinder.cap_area_m2 == pytest.approx(math.pi * 0.032**2 / 4, rel=1e-15)
    assert (p.valve.p_min_Pa, p.valve.p_max_Pa, p.valve.min_action_time_s) == (0.15e6, 0.8e6, 0.1)
    assert (p.supply.bottle_volume_m3, p.supply.bottle_pressure_Pa, p.supply.regulator_Pa) == (8e-3, 15e6, 1e6)
    assert p.paper.leg_com_hip_m == (0.2, -0.133)  # the corrected sign (errata)


def test_links_add_up_to_the_papers_leg_mass():
    p = params.Params()
    cyl = p.cylinder
    total = p.thigh.mass_kg + p.shank.mass_kg + cyl.tube_mass_kg + cyl.rod_mass_kg
    assert total == pytest.approx(p.paper.leg_mass_kg, abs=1e-12)
    # J_s about the knee (Sec. 7) = J about the centre + m r^2
    assert p.shank.inertia_kg_m2 + p.shank.mass_kg * 0.223**2 == pytest.approx(0.0492, abs=1e-15)


def write(tmp_path, text):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return f


def test_toml_override_with_edge_units(tmp_path):
    p = params.load(write(tmp_path, "[trunk]\nmass_kg = 25.0\n[cylinder]\nbore_mm = 40\n[valve]\np_max_MPa = 1.0\n[supply]\nbottle_volume_L = 10\n"))
    assert p.trunk.mass_kg == 25.0
    assert p.cylinder.bore_m == pytest.approx(0.040)
    assert p.valve.p_max_Pa == pytest.approx(1.0e6)
    assert p.supply.bottle_volume_m3 == pytest.approx(0.010)
    # The default is untouched: the conclusions' whole machine of 30 kg less six legs (issue #20).
    assert params.Params().trunk.mass_kg == pytest.approx(30.0 - 6 * 1.876, abs=1e-12)


def test_gait_stage_times_default_to_sec7_and_load_from_toml(tmp_path):
    assert params.Params().gait.stage_times_s == (0.08, 0.1, 0.1, 0.3)
    p = params.load(write(tmp_path, "[gait]\nstage_times_ms = [80, 100, 100, 700]\n"))
    assert p.gait.stage_times_s == pytest.approx((0.08, 0.1, 0.1, 0.7))


def test_middle_hips_default_to_the_rectangle(tmp_path):
    t = params.Params().trunk
    assert t.middle_hip_half_width_m == t.hip_half_width_m
    p = params.load(write(tmp_path, "[trunk]\nmiddle_hip_half_width_mm = 400\n"))
    assert p.trunk.middle_hip_half_width_m == pytest.approx(0.4) and p.trunk.hip_half_width_m == t.hip_half_width_m


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[gait]\nstage_times_s = [0.1, 0.1, 0.1]\n", "array of 4 numbers"),
        ("[gait]\nstage_times_s = [0.1, 0.1, 0.0, 0.3]\n", "[gait] stage_times_s is not physical"),
        ("[trunk]\nmas_kg = 1\n", "did you mean 'mass_kg'"),
        ("[trunkk]\nmass_kg = 1\n", "did you mean 'trunk'"),
        ("[trunk]\nmass_kg = -1\n", "[trunk] mass_kg is not physical"),
        ("[valve]\np_max_MPa = 20\n", "[valve] p_max_MPa is not physical (got 20.0, allowed (0, 10])"),
        ("[trunk]\nmass_kg = 'heavy'\n", "must be a number"),
        ("[trunk]\nmass_kg = true\n", "must be a number"),
        ("[cylinder]\nstroke_m = 0.3\n", "leaves the pendulum's reach"),
        ("[cylinder]\nrod_diameter_mm = 40\n", "smaller than the bore"),
        ("[valve]\np_min_MPa = 0.9\n", "below valve.p_max_Pa"),
        ("[thigh_pendulum]\nr1_m = [0.1]\n", "array of 2 numbers"),
        ("[thigh_pendulum]\nbranch = 0.5\n", "whole number"),
        ("[trunk]\nmass_kg = nan\n", "finite number"),
        ("[trunk]\nmass_kg = inf\n", "finite number"),
        ("trunk = 3\n", "must be a table"),
        ("[trunk\nmass_kg = 1\n", "not valid TOML"),
    ],
)
def test_bad_parameter_files_are_refused(tmp_path, text, fragment):
    with pytest.raises(ParameterError, match=None) as info:
        params.load(write(tmp_path, text))
    assert fragment in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="cannot read parameter file"):
        params.load(tmp_path / "absent.toml")


def test_error_names_value_and_range():
    with pytest.raises(ParameterError) as info:
        params.Trunk(mass_kg=-2.0)
    assert "-2.0" in str(info.value) and "(0, 1000]" in str(info.value)


@given(st.dictionaries(st.sampled_from(["mass_kg", "hip_pitch_m", "com_height_m", "bogus"]),
                       st.one_of(st.floats(allow_nan=True), st.text(max_size=3), st.booleans(), st.integers())))
def test_fuzzed_trunk_tables_load_or_raise_parameter_error(table):
    try:
        p = params.with_overrides(params.Params(), {"trunk": table})
    except ParameterError:
        return
    assert math.isfinite(p.trunk.mass_kg) and p.trunk.mass_kg > 0


@given(st.text(max_size=80))
def test_fuzzed_toml_text_loads_or_raises_parameter_error(tmp_path_factory, text):
    """Any text as a parameter file: the paper's robot with overrides, or one ParameterError."""
    f = tmp_path_factory.mktemp("toml") / "p.toml"
    f.write_text(text, encoding="utf-8")
    try:
        p = params.load(f)
    except ParameterError:
        return
    assert isinstance(p, params.Params)


def test_the_whole_machine_weighs_the_conclusions_30_kg():
    """Issue #20: the default robot is the conclusions' "mass of whole machine being 30 kg"; the
    other reading (Sec. 7's m_b = 30 kg as the trunk alone) is the packaged design trunk_30kg."""
    from phr_sim.robot.mass import leg_mass, machine_mass

    assert machine_mass() == pytest.approx(30.0, abs=1e-12)
    assert params.DEFAULT.trunk.mass_kg == pytest.approx(30.0 - 6 * leg_mass(), abs=1e-12)
    other = params.load("trunk_30kg")
    assert other.trunk.mass_kg == 30.0
    assert machine_mass(params=other) == pytest.approx(30.0 + 6 * 1.876, abs=1e-12)


def test_thigh_is_the_fit_of_scripts_fit_links():
    """The thigh's centre and inertia in params.py are what scripts/fit_links.py chooses (issue #20),
    and the links then lump to the paper's J1 and r_m1 within 3 %, J_ts within 5.2 % (the floor the
    known shank and cylinder set: the script's `why`)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("fit_links", Path(__file__).resolve().parents[1] / "scripts" / "fit_links.py")
    fit_links = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fit_links)
    chosen, _ = fit_links.fit(params.DEFAULT)
    th = params.DEFAULT.thigh
    assert (th.com_m[0], th.com_m[1], th.inertia_kg_m2) == (chosen["com_x_m"], chosen["com_y_m"], chosen["inertia_kg_m2"])
    rows = {r["quantity"]: r["error"] for r in fit_links.table(params.DEFAULT)}
    assert max(abs(rows[k]) for k in ("J1", "r_m1 x", "r_m1 y")) < 0.03
    assert 0.03 < rows["J_ts"] < 0.052
    assert fit_links.why(params.DEFAULT)["known_share"] > 0.97


def test_a_variable_length_array_takes_any_length_but_none(tmp_path):
    """``[valve] levels_MPa`` (``tuple[float, ...]``) takes as many settings as given; a fixed-size
    array (a pendulum's point) keeps its length."""
    assert params.load(write(tmp_path, "[valve]\nlevels_MPa = [0.2, 0.4, 0.6]\n")).valve.levels_Pa == (0.2e6, 0.4e6, 0.6e6)
    with pytest.raises(ParameterError, match="array of one or more numbers"):
        params.load(write(tmp_path, "[valve]\nlevels_MPa = []\n"))
    with pytest.raises(ParameterError, match="array of 2 numbers"):
        params.load(write(tmp_path, "[thigh_pendulum]\nr1_m = [0.1]\n"))
