"""The paper's figures, regenerated as PNG files (matplotlib, headless)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from phr_sim.errors import RecordError  # noqa: E402

PAPER_FIGURE = {1: "Fig. 19", 2: "Fig. 20", 3: "Fig. 21", 4: "Fig. 22"}


def check_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and prove it writable before any work starts."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".phr-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise RecordError(f"cannot write to output folder {str(out)!r}: {exc.strerror}") from None
    return out


def stage_figures(results, out_dir: str | os.PathLike) -> list[str]:
    """One PNG per optimised stage: angle, angular velocity and pressure against time (Figs. 19-22)."""
    out = check_output_dir(out_dir)
    files = []
    for r in results:
        if not r.feasible:
            continue
        s = r.samples
        fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.2), sharex=True)
        fig.suptitle(f"{PAPER_FIGURE[r.stage.number]}: stage {r.stage.number}, {r.stage.name} ({r.formulation}, {r.actuation})")
        axes[0].plot(s["t"], np.degrees(s["theta"]), label="optimiser (GPM)")
        axes[0].axhline(math.degrees(r.stage.theta_end), color="grey", ls=":", label="end of stroke (stop)")
        axes[0].set_ylabel(f"{r.stage.joint} angle (deg)")
        axes[1].plot(s["t"], s["omega"])
        axes[1].set_ylabel("angular velocity (rad/s)")
        t_nodes = r.solution.t[1:-1]
        axes[2].plot(s["t"], r.pressure(s["t"]) / 1e6, label="polynomial (eq. 50)")
        axes[2].plot(t_nodes, s["p_Pa"] / 1e6, "o", ms=3, label="Legendre-Gauss nodes")
        lo, hi = r.p_bounds_Pa
        for bound in (lo, hi):
            axes[2].axhline(bound / 1e6, color="grey", ls="--", lw=0.8)
        axes[2].set_ylabel(f"{r.stage.drive}-side pressure (MPa)")
        axes[2].set_xlabel("time (s)")
        axes[0].legend(fontsize=8)
        axes[2].legend(fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f"stage{r.stage.number}_{r.formulation}_{r.actuation}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(str(path))
    return files
