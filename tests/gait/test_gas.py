"""The gas a gait's program draws by the optimiser's model (phr_sim.gait.gas), against the twin."""

from __future__ import annotations

import pytest

from phr_sim.analysis import acceptance, cruise
from phr_sim.errors import ParameterError
from phr_sim.gait import layout as gait_layout
from phr_sim.gait.gas import predicted_gas_by_step, predicted_gas_per_step
from phr_sim.optimal.valve_gait import optimise_valve_gait
from phr_sim.twin import walk as twin_walk


@pytest.fixture(scope="module")
def closed_valve_gait(closed_gait):
    """The closed-gait design's valve-true gait and its step's layout (as ``phr run`` and ``phr walk`` lay it out)."""
    gait = optimise_valve_gait(params=closed_gait)
    return gait, gait_layout.valve_gait_layout(gait, params=closed_gait)


@pytest.mark.slow
def test_the_valve_true_gaits_gas_is_predicted_within_3_percent_of_the_twins(closed_gait, closed_valve_gait):
    """Issue 15's gas target on the design that walks: over the steady steps of a 10-step walk the
    twin draws within 3 % of what the optimiser's model predicts for the same program; and the
    search's own step gas (the stages' and the landing knees' charge to their hold, which it
    minimises) is the whole program's to 1 % (measured 0.2 %): the fills after the actions' ends
    are all it leaves out."""
    gait, lay = closed_valve_gait
    w = cruise.walk(gait.stages, 10, params=closed_gait, layout=lay, predict_gas=True)
    assert w.formulation == "valve" and w.distance_m > 0.9 * 10 * w.kinematic_step_m
    assert w.gas_predicted_per_step_kg == pytest.approx(w.gas_per_step_steady_kg, rel=acceptance.GAS_PREDICTED_TOLERANCE)
    assert gait.gas_per_step_kg == pytest.approx(w.gas_predicted_per_step_kg, rel=0.01)


@pytest.mark.slow
def test_phr_runs_gait_from_home_is_predicted_within_3_percent(closed_gait, closed_valve_gait):
    """``phr run --params closed_gait``'s gait, four steps from home, against the prediction from
    the twin's gas at home (the keyframe's holding pressures in the home pose's volumes), within
    3 % (measured: 8.926 g predicted, 9.104 g drawn, -2.0 %), and so are steps 2-4 (6.544 against
    6.607 g, -1.0 %). The first step is the farthest (2.382 against 2.497 g, -4.6 %): at home the
    swinging tripod's thighs stand extended, where the prediction has them retracted for their
    swing."""
    gait, lay = closed_valve_gait
    four = twin_walk.gait_replay(gait.stages, 4, params=closed_gait, layout=lay, predict=False)
    first = twin_walk.gait_replay(gait.stages, 1, params=closed_gait, layout=lay, predict=False)
    predicted = predicted_gas_by_step(gait.stages, lay, params=closed_gait, steps=4, start="home")
    assert acceptance.gas_predicted_agrees(float(sum(predicted)) / four.gas_kg - 1.0)
    assert sum(predicted[1:]) == pytest.approx(four.gas_kg - first.gas_kg, rel=acceptance.GAS_PREDICTED_TOLERANCE)
    assert predicted[0] < first.gas_kg


def test_the_start_changes_only_the_first_steps_count(paper_stages):
    """From home the chambers start charged (the keyframe's holding pressures), so the first step
    draws less than from atmosphere; by its end the program has set every chamber, and the steps
    after it are the steady count of :func:`predicted_gas_per_step`: to 1e-6 from atmosphere, to
    2e-5 from home (a rod that starts below atmosphere, opened wider than at home, is a hair short
    of it when it is next connected)."""
    lay = gait_layout.gait_layout(paper_stages)
    home = predicted_gas_by_step(paper_stages, lay, steps=2, start="home")
    atmosphere = predicted_gas_by_step(paper_stages, lay, steps=2)
    assert 0.0 < home[0] < atmosphere[0]
    steady = predicted_gas_per_step(paper_stages, lay, warmup=1, steps=1)
    assert home[1] == pytest.approx(steady, rel=2e-5) and atmosphere[1] == pytest.approx(steady, rel=1e-6)


@pytest.mark.parametrize("bad", [{"start": "rest"}, {"steps": 0}, {"steps": 1.5}])
def test_a_count_that_cannot_start_is_refused(paper_stages, bad):
    lay = gait_layout.gait_layout(paper_stages)
    with pytest.raises(ParameterError):
        predicted_gas_by_step(paper_stages, lay, **{"steps": 1, **bad})


def test_a_tripods_legs_count_as_one_chamber_each(paper_stages):
    """The count groups chambers under the same commands and motion: counting every one of the 24
    chambers on its own gives the same gas (to the solver's tolerance)."""
    lay = gait_layout.gait_layout(paper_stages)
    grouped = predicted_gas_per_step(paper_stages, lay, warmup=1, steps=1)
    assert grouped > 0.0
    assert predicted_gas_per_step(paper_stages, lay, warmup=1, steps=1, group=False) == pytest.approx(grouped, rel=1e-6)


def test_a_prediction_past_a_stop_by_round_off_is_counted_on_the_stop():
    """The coordinated push's interpolated thigh passes its stop by 6e-4 deg: the count puts the
    piston on the stop (it raised OutOfReach, and ``phr walk --params coordinated_push`` with it)."""
    from phr_sim.optimal.stages import optimise_gait
    from phr_sim.params import Params

    params = Params.load("coordinated_push")
    results = optimise_gait(params)
    lay = gait_layout.gait_layout(results, params=params)
    assert predicted_gas_per_step(results, lay, params=params, warmup=1, steps=1) > 0.0


def test_a_long_count_repeats_its_last_simulated_step(closed_gait, closed_valve_gait):
    """predicted_gas_kg simulates SIMULATED_STEPS steps (phr run's four: their sum, exactly) and
    counts each later one as the last simulated step: on the closed-gait design, whose chambers
    settle slowly (steps 2-6 within 0.3 % of each other), six steps so counted are within 0.1 %
    of six simulated."""
    import numpy as np

    from phr_sim.gait import gas

    gait, lay = closed_valve_gait
    six = predicted_gas_by_step(gait.stages, lay, params=closed_gait, steps=6, start="home")
    assert np.ptp(six[1:]) < 3e-3 * six[1]
    by4 = predicted_gas_by_step(gait.stages, lay, params=closed_gait, steps=4, start="home")
    four = gas.predicted_gas_kg(gait.stages, lay, params=closed_gait, steps=gas.SIMULATED_STEPS, start="home")
    assert gas.SIMULATED_STEPS == 4 and four == pytest.approx(float(np.sum(by4)), rel=1e-12)
    long = gas.predicted_gas_kg(gait.stages, lay, params=closed_gait, steps=6, start="home")
    assert long == pytest.approx(float(np.sum(by4) + 2 * by4[-1]), rel=1e-12)
    assert long == pytest.approx(float(np.sum(six)), rel=1e-3)
