"""The paper's figures, regenerated as PNG files (matplotlib, headless)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from phr_sim.analysis.robustness import FACTORS, METRICS, metric  # noqa: E402
from phr_sim.errors import RecordError  # noqa: E402
from phr_sim.robot import kinematics  # noqa: E402


def plot_range_vs_mass(mass: dict, path, paper_m: float | None = 600.0) -> str:
    """Range against trunk mass (isothermal and adiabatic bottle) as a PNG at ``path``."""

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    m = mass["mass_kg"]
    ax.plot(m, mass["range_isothermal_m"], "o-", label="corrected, isothermal bottle")
    ax.plot(m, mass["range_adiabatic_m"], "s--", label="corrected, adiabatic bottle")
    ax.fill_between(m, mass["range_adiabatic_m"], mass["range_isothermal_m"], alpha=0.15,
                    label="a real discharge lies between")
    ax2 = ax.twinx()
    ax2.plot(m, np.asarray(mass["push_mean_Pa"]) / 1e6, ":", color="grey", label="push mean pressure (right axis)")
    ax2.set_ylabel("optimised push (stage 4) mean pressure (MPa)")
    ax.set_xlabel("trunk mass (kg)")
    ax.set_ylabel("range on one 8 L x 15 MPa bottle (m)")
    title = "Cruising range vs body mass (stage 4 re-optimised per mass)"
    if paper_m is not None:
        title += f"\nthe paper's arithmetic gives {paper_m:.0f} m at 30 kg (off this scale)"
    ax.set_title(title, fontsize=10)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)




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


def _swing_sequence(*, params):
    """The three swing actions one after another (Sec. 6): time, thigh and shank pendulum states."""
    motions = kinematics.sec6_motions(201, params=params)
    thigh_retracted, _ = kinematics.angle_range("thigh", params=params)
    shank_lifted, shank_stance = kinematics.angle_range("shank", params=params)
    parts, offset = [], 0.0
    for name in ("shank_lift", "thigh_swing", "shank_lower"):
        m = motions[name]
        parts.append((name, offset + m.stroke.t, m))
        offset += m.stroke.t[-1]
    return parts, motions


def kinematics_figures(out_dir: str | os.PathLike, *, params=None, overlay: dict | None = None) -> dict[str, str]:
    """Figs. 9-18 of the paper from the analytic kinematics under the Sec. 6 stroke profile.

    ``overlay`` maps a figure number to extra curves ``[(label, x, y), ...]`` (e.g. the MuJoCo
    twin's) drawn dashed over ours.
    """
    from phr_sim.params import Params

    params = params or Params()
    out = check_output_dir(out_dir)
    overlay = overlay or {}
    parts, motions = _swing_sequence(params=params)
    knee_stance = kinematics.stance_knee_angle(params=params)
    thigh_retracted, thigh_extended = kinematics.angle_range("thigh", params=params)
    files: dict[str, str] = {}
    colors = {"shank_lift": "black", "thigh_swing": "tab:blue", "shank_lower": "tab:red"}

    def save(fig, number, name):
        for label, x, y in overlay.get(number, []):
            fig.axes[0].plot(x, y, "--", label=label)
        for ax in fig.axes:
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"fig{number:02d}_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files[f"Fig. {number}"] = str(path)

    # Fig. 9: foot tip and shank joint relative to the hip during the swing
    fig, ax = plt.subplots(figsize=(5.6, 5.6))
    for name, _, m in parts:
        if m.joint == "shank":
            thigh = thigh_retracted if name == "shank_lift" else thigh_extended
            foot = kinematics.foot_position(thigh, m.pendulum.theta1, params=params) * 1e3
            knee = kinematics.knee_position(thigh, params=params)[:, None] * 1e3
        else:
            foot = kinematics.foot_position(m.pendulum.theta1, kinematics.angle_range("shank", params=params)[0], params=params) * 1e3
            knee = kinematics.knee_position(m.pendulum.theta1, params=params) * 1e3
        ax.plot(foot[0], foot[1], color=colors[name], label=f"foot, {name.replace('_', ' ')}")
        style = dict(ls="", marker="o") if m.joint == "shank" else dict(ls=":")
        ax.plot(knee[0, :1] if m.joint == "shank" else knee[0], knee[1, :1] if m.joint == "shank" else knee[1],
                color=colors[name], label=f"knee, {name.replace('_', ' ')}", **style)
    ax.set_aspect("equal")
    ax.set_xlabel("x relative to the hip (mm)")
    ax.set_ylabel("y relative to the hip (mm)")
    ax.set_title("Fig. 9: foot tip and shank joint during the swing")
    save(fig, 9, "foot_track")

    def series(number, title, ylabel, thigh_attr, shank_attr, scale=1.0, name="series"):
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for part, t, m in parts:
            values = getattr(m.pendulum, thigh_attr if m.joint == "thigh" else shank_attr) * scale
            ax.plot(t, values, color=colors[part], label=f"{m.joint} ({part.replace('_', ' ')})")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        save(fig, number, name)

    deg = 180.0 / np.pi
    series(10, "Fig. 10: joint angles", "joint angle (deg)", "theta1", "theta1", deg, "joint_angles")
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for part, t, m in parts:
        ax.plot(t, np.degrees(kinematics.cylinder_inclination(m.pendulum.theta2)), color=colors[part], label=f"{m.joint} cylinder ({part.replace('_', ' ')})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("cylinder inclination (deg)")
    ax.set_title("Fig. 11: drive cylinder angles")
    save(fig, 11, "cylinder_angles")
    series(12, "Fig. 12: joint angular velocities", "angular velocity (rad/s)", "omega1", "omega1", name="joint_rates")
    series(13, "Fig. 13: drive cylinder angular velocities", "angular velocity (rad/s)", "omega2", "omega2", name="cylinder_rates")
    series(14, "Fig. 14: joint angular accelerations", "angular acceleration (rad/s^2)", "alpha1", "alpha1", name="joint_accelerations")
    series(15, "Fig. 15: drive cylinder angular accelerations", "angular acceleration (rad/s^2)", "alpha2", "alpha2", name="cylinder_accelerations")

    push = motions["thigh_push"]
    body = kinematics.body_state(push.pendulum.theta1, push.pendulum.omega1, push.pendulum.alpha1, knee_stance, params=params)
    fig, ax = plt.subplots(figsize=(5.6, 5.0))
    ax.plot(body.p[0] * 1e3, body.p[1] * 1e3, label="hip relative to the stance foot")
    ax.plot([body.p[0, 0] * 1e3, body.p[0, -1] * 1e3], [body.p[1, 0] * 1e3, body.p[1, -1] * 1e3], "o")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("Fig. 16: track of the thigh joint as the body moves")
    save(fig, 16, "hip_track")
    for number, key, unit, title in ((17, "v", "m/s", "velocity"), (18, "a", "m/s^2", "acceleration")):
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        values = getattr(body, key)
        ax.plot(push.stroke.t, values[0], label="x")
        ax.plot(push.stroke.t, values[1], label="y")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{title} ({unit})")
        ax.set_title(f"Fig. {number}: {title} of the body")
        save(fig, number, f"body_{title}")
    return files


def robustness_figures(studies: dict[str, list[dict]], nominal: dict[str, dict], out_dir: str | os.PathLike) -> list[str]:
    """The robustness study's two figures in ``out_dir``: each measure of
    :data:`analysis.robustness.METRICS` against each perturbed factor (``robustness_factors.png``,
    one colour per robot; a walk with a regulator below the valve's minimum as a triangle, a fallen
    one as a cross; the nominal walk as a dashed line), and the
    distribution of distance per step (``robustness_distance.png``). ``studies``: robot -> the
    sweep's rows; ``nominal``: robot -> its nominal walk's row."""
    out = check_output_dir(out_dir)
    colours = dict(zip(studies, ("tab:blue", "tab:orange", "tab:green", "tab:red")))
    kinds = {}  # robot -> its finished walks by marker: as planned, a regulator below the valve's minimum, fell
    for robot, rows in studies.items():
        done = [r for r in rows if r.get("error") is None]
        kinds[robot] = {"": [r for r in done if not r["fell"] and not r["regulators_below_valve_min"]],
                        " (a regulator below the valve's minimum)": [r for r in done if not r["fell"] and r["regulators_below_valve_min"]],
                        " (fell)": [r for r in done if r["fell"]]}
    fig, axes = plt.subplots(len(METRICS), len(FACTORS), figsize=(13.0, 8.6), sharey="row")
    for i, (m, (name, unit, scale)) in enumerate(METRICS.items()):
        for j, (f, label) in enumerate(FACTORS.items()):
            ax = axes[i, j]
            for robot in studies:
                for (kind, sel), marker in zip(kinds[robot].items(), ("o", "^", "x")):
                    if sel:
                        ax.scatter([r[f] for r in sel], [scale * metric(r, m) for r in sel], s=9, marker=marker,
                                   color=colours[robot], alpha=0.55, label=robot + kind)
                ax.axhline(scale * metric(nominal[robot], m), color=colours[robot], ls="--", lw=0.8)
            ax.grid(alpha=0.3)
            if i == len(METRICS) - 1:
                ax.set_xlabel(label)
            if j == 0:
                ax.set_ylabel(f"{name} ({unit})")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=8, markerscale=2)
    fig.suptitle("Open-loop gait robustness: one program planned on the nominal robot, run on perturbed twins "
                 "(dashed: the nominal walk)", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.04, 1.0, 1.0))
    paths = [str(out / "robustness_factors.png")]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for robot, rows in studies.items():
        d = [1e3 * metric(r, "distance_per_step_m") for r in rows if r.get("error") is None]
        ax.hist(d, bins=30, alpha=0.6, color=colours[robot], label=f"{robot} ({len(d)} walks)")
        ax.axvline(1e3 * metric(nominal[robot], "distance_per_step_m"), color=colours[robot], ls="--", lw=1.0)
    ax.set_xlabel("distance per step (mm)")
    ax.set_ylabel("walks")
    ax.set_title("Distance per step of the perturbed walks (dashed: nominal)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(str(out / "robustness_distance.png"))
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths
