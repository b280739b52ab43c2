"""Tests of phr_sim.analysis.sweep: the spec, the cases, and a small sweep on a local Dask cluster."""

from __future__ import annotations

import json

import pytest

from phr_sim.analysis import sweep
from phr_sim.errors import ParameterError
from phr_sim.params import Params


def spec(**sweep_table):
    return sweep.parse_spec({"sweep": sweep_table})


def test_grid_and_draws_make_the_cases():
    s = spec(**{"trunk.mass_kg": [25, 30], "foot.friction": {"dist": "uniform", "low": 0.5, "high": 0.9},
                "samples": 3, "seed": 4, "steps": 1})
    cases = sweep.cases(s)
    assert len(cases) == 6 and [c["trunk.mass_kg"] for c in cases] == [25.0] * 3 + [30.0] * 3
    assert all(0.5 <= c["foot.friction"] <= 0.9 for c in cases) and len({c["foot.friction"] for c in cases}) == 6
    assert sweep.cases(s) == cases  # seeded
    assert len({sweep.case_id(c, s) for c in cases}) == 6
    p = sweep.case_params(Params(), {"trunk.mass_kg": 25.0, "cylinder.bore_mm": 20.0})
    assert p.trunk.mass_kg == 25.0 and p.cylinder.bore_m == pytest.approx(0.02)
    # the floor's friction does not change the stages, the mass does
    a, b = (sweep.case_params(Params(), {"foot.friction": f}) for f in (0.5, 0.9))
    assert sweep.stage_params(params=a) == sweep.stage_params(params=b) != sweep.stage_params(params=sweep.case_params(Params(), cases[0]))


def test_integer_draws_and_the_hardware_errors_do_not_change_the_stages():
    """Seeds are whole numbers in [low, high); the hardware's errors act only in the walk."""
    s = spec(**{"valve.error_seed": {"dist": "integers", "low": 0, "high": 1000}, "samples": 50})
    seeds = [c["valve.error_seed"] for c in sweep.cases(s)]
    assert all(v.is_integer() and 0 <= v < 1000 for v in seeds) and len(set(seeds)) > 40
    p = sweep.case_params(Params(), {"valve.error_seed": 7.0, "valve.level_error_std_MPa": 0.01,
                                     "valve.switch_jitter_std_ms": 5.0, "foot.friction": 0.5})
    assert p.valve.error_seed == 7 and p.valve.switch_jitter_std_s == pytest.approx(0.005)
    assert sweep.stage_params(params=p) == Params()


def test_the_spec_names_its_robot_and_plan():
    s = spec(**{"trunk.mass_kg": [25.0], "params": "closed_gait", "plan": "nominal"})
    assert sweep.base_params(s) == Params.load("closed_gait") and s.plan == "nominal"
    assert sweep.case_id(sweep.cases(s)[0], s) != sweep.case_id(sweep.cases(s)[0], spec(**{"trunk.mass_kg": [25.0]}))


@pytest.mark.parametrize("table, fragment", [
    ({}, "names no parameter"),
    ({"trunk.mass": [25]}, "unknown key"),
    ({"trunk.mass_kg": [-1]}, "mass_kg"),
    ({"trunk.mass_kg": []}, "non-empty list"),
    ({"trunk.mass_kg": {"dist": "beta", "low": 1, "high": 2}}, "unknown distribution"),
    ({"trunk.mass_kg": {"dist": "uniform", "low": 3, "high": 2}}, "bad bounds"),
    ({"trunk.mass_kg": [25], "step": 2}, "unknown sweep option"),
    ({"trunk.mass_kg": [25], "chamber": "ideal"}, "unknown chamber model"),
    ({"trunk.mass_kg": [25], "plan": "each"}, "unknown sweep plan"),
    ({"trunk.mass_kg": [25], "params": "no_such_design"}, "no such parameter file"),
    ({"valve.error_seed": {"dist": "integers", "low": 0.5, "high": 2}}, "bad bounds"),
])
def test_bad_specs(table, fragment):
    with pytest.raises(ParameterError, match=fragment):
        sweep.parse_spec({"sweep": table})
    with pytest.raises(ParameterError, match=r"\[sweep\]"):
        sweep.parse_spec({})


def test_sweep_on_dask_resumes(tmp_path):
    """Three one-step walks (floor friction only: one set of stages) on an in-process cluster;
    interrupted after the first case, the second run walks only the two left."""
    import distributed  # noqa: F401 - a dependency: the sweep runs on a local Dask cluster
    import pyarrow.parquet as pq
    from distributed import Client, LocalCluster

    s = spec(**{"foot.friction": [0.7, 0.85, 1.0], "steps": 1})
    seen = []

    def interrupt(case, row):
        seen.append(row)
        raise KeyboardInterrupt

    with Client(LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)) as client:
        with pytest.raises(KeyboardInterrupt):
            sweep.run(s, tmp_path, client, on_case=interrupt)
        assert len(list((tmp_path / "cases").glob("*.json"))) == 1
        r = sweep.run(s, tmp_path, client)
    assert (r.cases, r.walked, r.skipped, r.failed, r.stage_sets) == (3, 2, 1, 0, 1)
    rows = pq.read_table(r.parquet).to_pylist()
    assert [row["foot.friction"] for row in rows] == [0.7, 0.85, 1.0]
    assert all(row["error"] is None and row["distance_m"] > 0.0 and row["range_m"] > 0.0 for row in rows)
    assert all(row["gas_per_m_kg"] == pytest.approx(row["gas_kg"] / row["distance_m"]) for row in rows)
    assert json.loads((tmp_path / "cases" / f"{seen[0]['case']}.json").read_text()) == seen[0]
    assert r.as_dict()["files"]["parquet"] == str(tmp_path / "sweep.parquet")


def test_a_nominal_plan_optimises_once_and_perturbs_only_the_twin(tmp_path):
    """Two trunk masses planned on the nominal robot: one stage optimisation; each case is the walk
    of its own robot on the nominal program (``cruise.walk(..., plan=nominal)``), the same numbers."""
    import pyarrow.parquet as pq
    from distributed import Client, LocalCluster

    from phr_sim.analysis import cruise
    from phr_sim.optimal.stages import optimise_gait

    s = spec(**{"trunk.mass_kg": [18.0, 21.0], "steps": 1, "plan": "nominal"})
    with Client(LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)) as client:
        r = sweep.run(s, tmp_path, client)
    assert (r.cases, r.stage_sets) == (2, 1)
    rows = pq.read_table(r.parquet).to_pylist()
    nominal = Params()
    w = cruise.walk(optimise_gait(nominal), 1, params=sweep.case_params(nominal, {"trunk.mass_kg": 21.0}), plan=nominal)
    assert rows[1]["distance_m"] == w.distance_m and rows[1]["heading_drift_deg"] == w.heading_drift_deg
    assert rows[1]["fell"] is False and rows[1]["distance_per_step_m"] == w.distance_m


def test_what_a_sweep_sends_its_process_workers_pickles(paper_stages):
    """Stage results travel to process workers (``--workers N`` on a local cluster): they pickle
    after their models have been evaluated (a model's CasADi call buffer does not pickle; it is
    rebuilt on the first call after unpickling) and evaluate the same afterwards."""
    import pickle

    model = paper_stages[2].stage.model
    before = model.rhs([0.0, 0.0], 2e5)
    back = pickle.loads(pickle.dumps(paper_stages))
    assert (back[2].stage.model.rhs([0.0, 0.0], 2e5) == before).all()


def test_a_case_that_ends_in_an_error_is_counted(tmp_path):
    """A case whose parameters are refused (a trunk of -1 kg, after a first one the spec check
    passes) is kept with its error and counted in ``failed``, beside the case that walked."""
    from distributed import Client, LocalCluster

    s = spec(**{"trunk.mass_kg": [18.0, -1.0], "steps": 1, "plan": "nominal"})
    with Client(LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)) as client:
        r = sweep.run(s, tmp_path, client)
    assert (r.cases, r.walked, r.failed) == (2, 2, 1) and r.as_dict()["failed"] == 1
