"""Figures (phr_sim.report.figures)."""

from __future__ import annotations

import numpy as np

from phr_sim.report import figures


def test_plot_writes_png(tmp_path):
    m = {"mass_kg": np.array([20.0, 30.0]), "push_mean_Pa": np.array([4e5, 5e5]),
         "range_isothermal_m": np.array([130.0, 120.0]), "range_adiabatic_m": np.array([120.0, 110.0])}
    out = figures.plot_range_vs_mass(m, tmp_path / "r.png")
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.endswith("r.png")
