"""The simulation loop (phr_sim.twin.loop): the chambers' mass balance over a step, the watchdog, NaN states."""


import pytest

from phr_sim.gait import layout as gait_layout
from phr_sim.twin import chambers, loop
from tests import factories


def test_pneumatics_mass_balance(paper_stages):
    """Every chamber's stored gas change equals what entered minus what left (1e-9 relative)."""
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="free", lag=False)
    pn = chambers.Pneumatics(twin)
    m0 = pn.bank.m.copy()
    layout, program = factories.gait_program(steps=1)  # gait_layout(paper_stages), one step of it
    assert layout.step_s == gait_layout.gait_layout(paper_stages).step_s
    loop.run(twin, pn, program, layout.step_s, None, None, None)
    for m, start, m_in, m_out in zip(pn.bank.m, m0, pn.bank.m_in, pn.bank.m_out):
        assert m - start == pytest.approx(m_in - m_out, rel=1e-9, abs=1e-15)


def test_watchdog_catches_an_open_loop_and_a_sunk_trunk(in_tmp):
    from phr_sim.errors import UnstableSimulation
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="free", lag=False)
    loop.watchdog(twin)  # home is sound
    twin.data.qpos[twin.qpos_adr["lf_thigh_stroke"]] -= 0.01  # the rod 10 mm off its pin
    twin.forward(force=True)  # the state was written directly, as a crash would leave it
    with pytest.raises(UnstableSimulation, match="lf_thigh"):
        loop.watchdog(twin)
    twin.reset()
    twin.data.qpos[twin.root_qpos + 2] = -0.1
    twin.forward(force=True)
    with pytest.raises(UnstableSimulation, match="below the ground"):
        loop.watchdog(twin)


def test_nan_state_is_unstable(in_tmp):  # MuJoCo logs the NaN to ./MUJOCO_LOG.TXT
    from phr_sim.errors import UnstableSimulation
    from phr_sim.twin.twin import Twin

    twin = Twin(rig="free", lag=False)
    twin.data.qvel[0] = float("nan")
    with pytest.raises(UnstableSimulation):
        twin.step()


def test_a_recorder_gets_mj_forward_unless_it_reads_positions_only(monkeypatch):
    """One ``mj_forward`` per frame before a recorder (it may read forces from ``twin.data``), none
    for one with ``positions_only`` (the walk's bottle account), nor for a FanOut of only such."""
    import mujoco

    from phr_sim.twin.twin import Twin

    calls = []
    forward = mujoco.mj_forward
    monkeypatch.setattr(mujoco, "mj_forward", lambda m, d: (calls.append(d.time), forward(m, d)))

    class Frames:
        def __init__(self, positions_only: bool):
            self.positions_only = positions_only

        def frame(self, t, twin, pn, prediction):
            twin.trunk_pose()

    _, program = factories.gait_program(steps=1)
    counts = []
    for recorder in (Frames(False), Frames(True), loop.FanOut(Frames(True), None), loop.FanOut(Frames(True), Frames(False))):
        twin = Twin(rig="free", lag=False)
        calls.clear()
        loop.run(twin, chambers.Pneumatics(twin), program, 0.05, None, recorder, None)
        counts.append(len(calls))
    assert counts == [5, 0, 0, 5]
