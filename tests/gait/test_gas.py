"""The gas a gait's program draws by the optimiser's model (phr_sim.gait.gas), against the twin."""

from __future__ import annotations

import pytest

from phr_sim.analysis import cruise
from phr_sim.gait import layout as gait_layout
from phr_sim.gait.gas import predicted_gas_per_step
from phr_sim.optimal.valve_gait import optimise_valve_gait


@pytest.mark.slow
def test_the_valve_true_gaits_gas_is_predicted_within_3_percent_of_the_twins(closed_gait):
    """Issue 15's gas target on the design that walks: over the steady steps of a 10-step walk the
    twin draws within 3 % of what the optimiser's model predicts for the same program (measured
    0.8 %); the prediction exceeds the stages' own gas by the holds and the fills after the actions'
    ends, which the stage objectives leave out."""
    gait = optimise_valve_gait(params=closed_gait)
    lay = gait_layout.valve_gait_layout(gait, params=closed_gait)
    w = cruise.walk(gait.stages, 10, params=closed_gait, layout=lay, predict_gas=True)
    assert w.formulation == "valve" and w.distance_m > 0.9 * 10 * w.kinematic_step_m
    assert w.gas_predicted_per_step_kg == pytest.approx(w.gas_per_step_steady_kg, rel=0.03)
    assert w.gas_predicted_per_step_kg > gait.gas_per_step_kg * 1.2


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
