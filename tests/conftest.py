"""Test-wide settings and the shared, expensive objects.

Hypothesis runs derandomised (repeatable in CI) and without deadlines (the first call of a CasADi
or MuJoCo function compiles, which is not what we test). MuJoCo renders headless through EGL
unless ``MUJOCO_GL`` says otherwise (set before it is imported).

Session fixtures: the paper's four stages optimised once (``paper_stages``, paper formulation,
``stages.optimise(n, params=Params())``), their open-loop replays (``paper_replays``), the
closed-gait design (``closed_gait``, ``closed_gait_stages``). They come from the cached factories
of ``tests/factories.py``; with pytest-xdist each worker computes them once.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402 - after MUJOCO_GL
from hypothesis import settings  # noqa: E402

from tests import factories

settings.register_profile("phr", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("phr")


@pytest.fixture(scope="session")
def paper_stages():
    """``{n: stages.optimise(n, params=Params())}`` for n = 1..4 (the paper's formulation): read only."""
    results = factories.optimised(design="paper")
    assert all(r.feasible for r in results.values())
    return results


@pytest.fixture(scope="session")
def paper_replays(paper_stages):
    """``{n: twin.stage.stage_replay(paper_stages[n])}``: each stage replayed open loop in MuJoCo."""
    return {n: factories.replayed(n, design="paper") for n in paper_stages}


@pytest.fixture(scope="session")
def closed_gait():
    """The closed-gait design: ``Params`` loaded from the closed_gait design."""
    return factories.robot(design="closed_gait")


@pytest.fixture(scope="session")
def closed_gait_stages(closed_gait):
    """The closed-gait design's four stages, paper formulation (as ``analysis.cruise.stages``)."""
    results = factories.optimised(design="closed_gait")
    assert all(r.feasible for r in results.values())
    return results


@pytest.fixture(scope="session")
def doc_inputs(paper_stages, closed_gait_stages):
    """What the docs' cheap tables are computed from (``report.doc_tables.cheap_inputs``): both
    robots' ``phr cruise``, the sensitivities, the design check, the design's ``phr run``."""
    from phr_sim.report import doc_tables

    return doc_tables.cheap_inputs(paper_stages, closed_gait_stages)


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run the test in its own folder: MuJoCo appends warnings to ./MUJOCO_LOG.TXT, and CLI
    defaults write to ./out; neither may land in the checkout (or collide between xdist workers)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
