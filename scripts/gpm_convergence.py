"""Convergence of the Gauss pseudospectral transcription (phr_sim.gpm) with the node count.

Writes docs/figures/gpm_convergence.png and prints the markdown tables of docs/gpm.md, plus
build and solve times of the 2-state nonlinear benchmark problem at N = 20.

    python scripts/gpm_convergence.py [--out docs/figures/gpm_convergence.png] [--no-timing]
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from phr_sim.optimal.gpm import OCP, solve, transcribe

NODES = (4, 6, 8, 10, 12, 16, 20, 24, 32)
FLOOR = 1e-16   # errors of exactly 0 are plotted here


# ---- problems with their references ------------------------------------------------------
def riccati():
    """x' = u, min int x^2 + u^2, x(0) = 1, x(1) free: x = cosh(1-t)/cosh 1, lambda = 2 sinh(1-t)/cosh 1."""
    ocp = OCP(dynamics=lambda x, u, t: [u[0]], n_x=1, n_u=1, tf=1.0, x0=[1.0], xf=[None],
              running_cost=lambda x, u, t: x[0] ** 2 + u[0] ** 2)
    ref = dict(J=math.tanh(1.0),
               x=lambda t: np.atleast_2d(np.cosh(1 - t) / math.cosh(1.0)),
               lam=lambda t: np.atleast_2d(2 * np.sinh(1 - t) / math.cosh(1.0)))
    return ocp, ref


def pendulum(tf=2.0, xf=2.0):
    """x1' = x2, x2' = -sin x1 + u, (0,0) -> (2,0) in 2 s, min int u^2/2; shooting reference."""
    def rhs(t, y):
        x1, x2, l1, l2, _ = y
        return [x2, -math.sin(x1) - l2, l2 * math.cos(x1), -l1, 0.5 * l2 ** 2]

    def run(l0, dense=False):
        return solve_ivp(rhs, (0.0, tf), [0.0, 0.0, *l0, 0.0], method="DOP853", rtol=1e-13,
                         atol=1e-13, dense_output=dense)

    l0 = fsolve(lambda l0: run(l0).y[:2, -1] - [xf, 0.0], [-1.0, -3.0], xtol=1e-14)
    r = run(l0, dense=True)
    ocp = OCP(dynamics=lambda x, u, t: [x[1], -ca.sin(x[0]) + u[0]], n_x=2, n_u=1, tf=tf,
              x0=[0.0, 0.0], xf=[xf, 0.0], running_cost=lambda x, u, t: 0.5 * u[0] ** 2)
    return ocp, dict(J=float(r.y[4, -1]), x=lambda t: r.sol(t)[:2], lam=lambda t: r.sol(t)[2:4])


def brachistochrone(xf=1.0, yf=0.65, g=9.81):
    """min tf to (1, 0.65), v free; cycloid reference (theta = omega t)."""
    phi = brentq(lambda p: (p - math.sin(p)) / (1 - math.cos(p)) - xf / yf, 1e-3, 2 * math.pi - 1e-3)
    r = yf / (1 - math.cos(phi))
    tf, thf, w = phi * math.sqrt(r / g), phi / 2, 0.5 * math.sqrt(g / r)
    vf = math.sqrt(2 * g * yf)

    def x_ref(t):
        p = 2 * w * np.asarray(t)
        v = 2 * math.sqrt(g * r) * np.sin(w * np.asarray(t))
        return np.array([r * (p - np.sin(p)), r * (1 - np.cos(p)), v])

    def lam_ref(t):
        th = w * np.asarray(t)
        return np.array([np.full_like(th, -math.sin(thf) / vf), np.full_like(th, -math.cos(thf) / vf),
                         -np.sin(thf - th) / (g * math.sin(thf))])

    ocp = OCP(dynamics=lambda x, u, t: [x[2] * ca.sin(u[0]), x[2] * ca.cos(u[0]), g * ca.cos(u[0])],
              n_x=3, n_u=1, tf=(0.05, 3.0), x0=[0.0, 0.0, 0.0], xf=[xf, yf, None],
              u_lb=[-0.5], u_ub=[math.pi], terminal_cost=lambda x0, x_f, t0, t_f: t_f)
    return ocp, dict(J=tf, x=x_ref, lam=lam_ref, tf=tf)


def bryson_denham():
    """x'' = u, (0,1) -> (0,-1), x <= 1/9, min int u^2/2: J = 4 (non-smooth: a boundary arc)."""
    ocp = OCP(dynamics=lambda x, u, t: [x[1], u[0]], n_x=2, n_u=1, tf=1.0, x0=[0.0, 1.0],
              xf=[0.0, -1.0], x_ub=[1 / 9, math.inf], running_cost=lambda x, u, t: 0.5 * u[0] ** 2)
    return ocp, dict(J=4.0)


# ---- measurement ----------------------------------------------------------------------------
def errors(ocp, ref, n):
    """(objective error, error of the free components of X_f, max state error at the LG times,
    max costate error at the LG times); NaN where not defined."""
    sol = solve(ocp, nodes=n)
    e_j = abs(sol.objective - ref["J"])
    if "x" not in ref:
        return e_j, math.nan, math.nan, math.nan
    # the reference is evaluated on the reference time axis (tf exact for free-tf problems)
    t_ref = sol.t * (ref["tf"] / sol.tf) if "tf" in ref else sol.t
    x_ref = ref["x"](t_ref)
    free = [i for i, v in enumerate(ocp.xf) if v is None]      # fixed components are exact
    e_xf = float(np.max(np.abs(sol.x_f[free] - x_ref[free, -1]))) if free else math.nan
    e_x = float(np.max(np.abs(sol.x[:, 1:-1] - x_ref[:, 1:-1])))
    e_l = float(np.max(np.abs(sol.costate - ref["lam"](t_ref[1:-1]))))
    return e_j, e_xf, e_x, e_l


def fmt(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.1e}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/gpm_convergence.png")
    ap.add_argument("--no-timing", action="store_true")
    args = ap.parse_args(argv)

    problems = {"Scalar LQ (Riccati)": riccati(), "Pendulum (nonlinear)": pendulum(),
                "Brachistochrone (free tf)": brachistochrone(),
                "Bryson-Denham (x <= 1/9)": bryson_denham()}
    table = {name: [errors(ocp, ref, n) for n in NODES] for name, (ocp, ref) in problems.items()}

    heads = ("objective", "free x(tf)", "x(t_k)", "costate")
    for name, rows in table.items():
        cols = [c for c in range(4) if not all(math.isnan(r[c]) for r in rows)]
        print(f"\n**{name}**\n")
        print("| N | " + " | ".join(heads[c] for c in cols) + " |")
        print("|---:|" + "---:|" * len(cols))
        for n, r in zip(NODES, rows):
            print(f"| {n} | " + " | ".join(fmt(r[c]) for c in cols) + " |")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True, sharey=True)
    kinds = [(0, "objective  |J - J*|"), (1, "free terminal state  max |X_f - x*(tf)|"),
             (2, "state at the LG times  max |X_k - x*(t_k)|"),
             (3, "costate at the LG times  max |lambda_k - lambda*(t_k)|")]
    style = {name: dict(marker=m, color=c) for name, m, c in
             zip(table, "osD^", ("tab:blue", "tab:orange", "tab:green", "tab:red"))}
    for ax, (col, label) in zip(axes.flat, kinds):
        for name, rows in table.items():
            vals = np.array([r[col] for r in rows], float)
            if np.all(np.isnan(vals)):
                continue
            ax.semilogy(NODES, np.maximum(vals, FLOOR), label=name, **style[name])
        ax.set_title(label, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("number of Legendre-Gauss points N")
    for ax in axes[:, 0]:
        ax.set_ylabel("absolute error")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=9, frameon=False)
    axes[0, 1].annotate("pendulum: x(tf) fixed; Bryson-Denham: objective only;\n"
                        "brachistochrone v(tf) is exact at every N (Gauss collocation\n"
                        "conserves the quadratic invariant v^2/2 - g y)", (0.03, 0.80),
                        xycoords="axes fraction", fontsize=8)
    fig.suptitle("Gauss pseudospectral transcription (paper Sec. 5): error vs number of nodes\n"
                 "(IPOPT tol 1e-10; errors of 0 drawn at 1e-16)", fontsize=11)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"\nwrote {out}")

    if not args.no_timing:
        ocp, _ = pendulum()
        t = time.perf_counter()
        tr = transcribe(ocp, 20)
        build = time.perf_counter() - t
        times = []
        for k in range(50):
            t = time.perf_counter()
            tr.solve(x0=[0.01 * (k % 5), 0.0])
            times.append(time.perf_counter() - t)
        print(f"\npendulum N=20: build {1e3 * build:.1f} ms, solve median {1e3 * np.median(times):.2f} ms "
              f"(min {1e3 * min(times):.2f}, max {1e3 * max(times):.2f}) over {len(times)} solves")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
