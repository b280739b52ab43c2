"""Benchmark of the gait-stage optimiser: the Gauss pseudospectral NLP against trapezoidal collocation.

Run ``python scripts/bench_gpm.py``. For each of the four gait stages (formulation ``paper``, with the
final time and pressure bounds that :func:`phr_sim.gait.optimise` picks) it prints

* the GPM's NLP build time (``stages._ocp`` + ``gpm.transcribe``, fresh) and the median solve time of
  the prebuilt transcription at N = 20 LG points, with IPOPT's iteration count;
* a trapezoidal-collocation baseline built here with ``casadi.nlpsol('ipopt')`` on the same
  dynamics, bounds, cost (int p^2 dt, trapezoidal quadrature), boundary conditions, scaling, guess
  and IPOPT options: the number of intervals it needs to reach the GPM's terminal accuracy and its
  solve time there.

Accuracy is the terminal error of an independent scipy replay (DOP853, rtol = atol = 1e-12) of each
method's own control: the GPM's Lagrange polynomial (eq. 50), the trapezoid's piecewise-linear
control through its nodes (integrated interval by interval, so no kink lies inside a step).
theta(tf) is fixed by the problem, so its error is |theta_replay(tf) - theta_end|; omega(tf) is
free, so its error is against the NLP's own omega(tf).
"""

from __future__ import annotations

import math
import statistics
import sys
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from phr_sim import params
from phr_sim.optimal import gpm, stages
from phr_sim.robot import strokes

MPA = params.MPA
NODES = 20
REPEAT_GPM = 20
BUILD_REPEAT = 3
REPEAT_TRAP = 5
TRAP_N = (10, 20, 40, 80, 160, 320, 640)
TARGET_STAGE_S = 0.030
TARGET_TOTAL_S = 0.150
REPLAY_TOL = dict(method="DOP853", rtol=1e-12, atol=1e-12)


# ----- replays ---------------------------------------------------------------------------------
def replay_gpm(st: strokes.Stage, sol: gpm.Solution) -> np.ndarray:
    """Terminal state under the GPM's polynomial control sol.control(t)."""
    out = solve_ivp(lambda t, x: st.model.rhs(x, MPA * float(np.asarray(sol.control(t)).ravel()[0])),
                    (0.0, sol.tf), [st.theta_start, 0.0], **REPLAY_TOL)
    return out.y[:, -1]


def replay_linear(st: strokes.Stage, t_nodes: np.ndarray, u_MPa: np.ndarray) -> np.ndarray:
    """Terminal state under the piecewise-linear control through (t_k, u_k), interval by interval."""
    x = np.array([st.theta_start, 0.0])
    for k in range(len(t_nodes) - 1):
        ta, tb, ua, ub = t_nodes[k], t_nodes[k + 1], u_MPa[k], u_MPa[k + 1]
        slope = (ub - ua) / (tb - ta)
        out = solve_ivp(lambda t, y: st.model.rhs(y, MPA * (ua + slope * (t - ta))), (ta, tb), x, **REPLAY_TOL)
        x = out.y[:, -1]
    return x


# ----- the trapezoidal baseline ----------------------------------------------------------------
class Trapezoid:
    """Trapezoidal collocation of a stage's ``paper`` problem with N intervals and a fixed tf.

    w = [X_0 .. X_N (column by column), U_0 .. U_N], scaled like the GPM (``x_scale``, ``u_scale``
    of ``stages._ocp``); defects X_{k+1} - X_k - h/2 (f_k + f_{k+1}) = 0 divided by x_scale;
    J = sum h/2 (u_k^2 + u_{k+1}^2) with u in MPa (the GPM's cost), divided by a cost scale
    passed as a parameter (|J| at the guess, as the GPM does).
    """

    def __init__(self, st: strokes.Stage, n: int, tf: float, p_bounds_Pa: tuple[float, float]):
        t_start = time.perf_counter()
        ocp = stages._ocp(st, "paper", tf, p_bounds_Pa[0], p_bounds_Pa[1], None)
        self.st, self.n, self.tf, self.ocp = st, n, tf, ocp
        self.xs = np.asarray(ocp.x_scale, float)
        self.us = float(ocp.u_scale[0])
        nx = 2
        w = ca.SX.sym("w", nx * (n + 1) + (n + 1))
        cscale = ca.SX.sym("c")
        X = ca.reshape(w[:nx * (n + 1)], nx, n + 1) * ca.repmat(ca.DM(self.xs), 1, n + 1)
        U = ca.reshape(w[nx * (n + 1):], 1, n + 1) * self.us
        h = tf / n
        F = st.model.f.map(n + 1)(X, MPA * U)                          # (2, n+1)
        defects = (X[:, 1:] - X[:, :-1] - h / 2.0 * (F[:, 1:] + F[:, :-1])) / ca.repmat(ca.DM(self.xs), 1, n)
        U2 = U ** 2
        J = h / 2.0 * ca.sum2(U2[:, 1:] + U2[:, :-1])
        nlp = {"x": w, "p": cscale, "f": J / cscale, "g": ca.vec(defects)}
        self.solver = ca.nlpsol("trap", "ipopt", nlp, gpm.SolverOptions().casadi_options())
        self.J = ca.Function("J", [w], [J])
        self.t = np.linspace(0.0, tf, n + 1)
        # bounds: x in [x_lb, x_ub], x(0) fixed, theta(tf) fixed, omega(tf) free; u in [p_lo, p_hi]
        Xl = np.tile(np.array(ocp.x_lb)[:, None], (1, n + 1))
        Xu = np.tile(np.array(ocp.x_ub)[:, None], (1, n + 1))
        Xl[:, 0] = Xu[:, 0] = ocp.x0
        Xl[0, -1] = Xu[0, -1] = ocp.xf[0]
        self.lbw = self._pack(Xl, np.full(n + 1, ocp.u_lb[0]))
        self.ubw = self._pack(Xu, np.full(n + 1, ocp.u_ub[0]))
        # the GPM's default guess: states linear from x0 to xf (free components held), u mid-bound
        a = np.array(ocp.x0)
        b = np.array([ocp.xf[0], a[1]])
        s = self.t / tf
        self.w0 = np.clip(self._pack(a[:, None] + (b - a)[:, None] * s[None, :],
                                     np.full(n + 1, 0.5 * (ocp.u_lb[0] + ocp.u_ub[0]))), self.lbw, self.ubw)
        self.cost_scale = abs(float(self.J(self.w0))) or 1.0
        self.build_time = time.perf_counter() - t_start

    def _pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        return np.concatenate([(X / self.xs[:, None]).ravel(order="F"), U / self.us])

    def solve(self):
        """(X (2, n+1), U (n+1,) in MPa, seconds in the IPOPT call, iterations, status)."""
        t0 = time.perf_counter()
        res = self.solver(x0=self.w0, lbx=self.lbw, ubx=self.ubw, lbg=0.0, ubg=0.0, p=self.cost_scale)
        dt = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.asarray(res["x"], float).ravel()
        n = self.n
        X = w[:2 * (n + 1)].reshape((2, n + 1), order="F") * self.xs[:, None]
        U = w[2 * (n + 1):] * self.us
        return X, U, dt, int(stats.get("iter_count", 0)), str(stats.get("return_status", "?"))


# ----- the benchmark -------------------------------------------------------------------------
def _median_gpm_solve(tr: gpm.Transcription, tf: float, bounds: tuple[float, float]):
    walls, ipopt = [], []
    sol = None
    for _ in range(REPEAT_GPM):
        t0 = time.perf_counter()
        sol = tr.solve(None, tf=tf, u_lb=[bounds[0] / MPA], u_ub=[bounds[1] / MPA])
        walls.append(time.perf_counter() - t0)
        ipopt.append(sol.solve_time)
    return sol, statistics.median(walls), statistics.median(ipopt)


def bench_gpm() -> None:
    t_bench = time.perf_counter()
    rows = []
    print(f"gait stages, formulation 'paper', GPM with N = {NODES} LG points "
          f"(median of {REPEAT_GPM} prebuilt solves; build = stages._ocp + gpm.transcribe, median of {BUILD_REPEAT})")
    print(f"  {'stage':<16} {'tf [s]':>8} {'p [MPa]':>10} {'build':>9} {'solve':>9} {'ipopt':>9} {'iter':>5}"
          f" {'|d theta(tf)|':>14} {'|d omega(tf)|':>14} {'u range [MPa]':>17}")
    for number in (1, 2, 3, 4):
        r = stages.optimise(number, "paper")
        st = r.stage
        tf, bounds = float(r.tf_s), tuple(float(v) for v in r.p_bounds_Pa)
        builds = []
        for _ in range(BUILD_REPEAT):
            t0 = time.perf_counter()
            tr = gpm.transcribe(stages._ocp(st, "paper", st.claim.tf_s, 0.0, MPA, None), NODES)
            builds.append(time.perf_counter() - t0)
        tr = stages.transcription(st, "paper", NODES)   # the prebuilt one stages.optimise uses
        sol, wall, ipopt = _median_gpm_solve(tr, tf, bounds)
        xr = replay_gpm(st, sol)
        e_th, e_om = abs(xr[0] - st.theta_end), abs(xr[1] - sol.x[1, -1])
        rows.append(dict(number=number, st=st, tf=tf, bounds=bounds, build=statistics.median(builds),
                         wall=wall, ipopt=ipopt, iters=sol.iterations, e_th=e_th, e_om=e_om, status=sol.status))
        print(f"  {number} {st.name:<14} {tf:8.4f} {bounds[0] / MPA:4.2f}-{bounds[1] / MPA:4.2f} "
              f"{rows[-1]['build'] * 1e3:6.1f} ms {wall * 1e3:6.1f} ms {ipopt * 1e3:6.1f} ms {sol.iterations:5d}"
              f" {e_th:14.3e} {e_om:14.3e} {sol.u.min():8.5f}-{sol.u.max():.5f}" + ("" if sol.success else f"  ({sol.status})"))
    tot_wall = sum(r["wall"] for r in rows)
    tot_ipopt = sum(r["ipopt"] for r in rows)
    tot_build = sum(r["build"] for r in rows)
    worst = max(rows, key=lambda r: r["wall"])
    print(f"  {'four stages':<16} {'':>8} {'':>10} {tot_build * 1e3:6.1f} ms {tot_wall * 1e3:6.1f} ms "
          f"{tot_ipopt * 1e3:6.1f} ms {sum(r['iters'] for r in rows):5d}")
    ok1 = worst["wall"] <= TARGET_STAGE_S
    ok4 = tot_wall <= TARGET_TOTAL_S
    print(f"  target: one stage <= {TARGET_STAGE_S * 1e3:.0f} ms median solve: slowest is stage {worst['number']} "
          f"at {worst['wall'] * 1e3:.1f} ms -> {'met' if ok1 else 'NOT met'}")
    print(f"  target: four stages <= {TARGET_TOTAL_S * 1e3:.0f} ms: {tot_wall * 1e3:.1f} ms -> {'met' if ok4 else 'NOT met'}")
    pinned = [r["number"] for r in rows if r["tf"] >= 0.999999 * stages.optimise(r["number"]).window.slowest.t_s]
    if pinned:
        print(f"  note: stage(s) {pinned} are solved at the window edge tf = slowest p_min stroke, so the only feasible"
              " control is p = p_min throughout; there the theta(tf) error also reflects how exactly tf was located")
    print("  (solve = wall time of Transcription.solve(); ipopt = the IPOPT call alone, Solution.solve_time;"
          " errors = scipy replay of the polynomial control vs the NLP's terminal state)")

    print()
    print("baseline: trapezoidal collocation (casadi nlpsol 'ipopt', same dynamics/bounds/cost/scaling/guess/options)")
    print(f"  N intervals tried: {', '.join(map(str, TRAP_N))}, until |d theta(tf)| of its replay <= the GPM's;"
          f" times: median of {REPEAT_TRAP} solves of the IPOPT call")
    print(f"  {'stage':<16} {'N':>5} {'build':>9} {'ipopt':>9} {'iter':>5} {'|d theta(tf)|':>14} "
          f"{'|d omega(tf)|':>14} {'vs GPM':>8} {'ipopt trap/GPM':>15}")
    trap_total = 0.0
    ok_status = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    sweeps = []
    for row in rows:
        st = row["st"]
        best, tried, prev = None, [], None
        i = 0
        while i < len(TRAP_N):
            n = TRAP_N[i]
            tz = Trapezoid(st, n, row["tf"], row["bounds"])
            X, U, dt, iters, status = tz.solve()
            xr = replay_linear(st, tz.t, U)
            e_th, e_om = abs(xr[0] - st.theta_end), abs(xr[1] - X[1, -1])
            ok = status in ok_status
            tried.append(f"{n}:{e_th:.1e}" + ("" if ok else f"({status})"))
            if not ok:
                i += 1
                continue
            cand = dict(n=n, tz=tz, dt=dt, iters=iters, status=status, e_th=e_th, e_om=e_om)
            if best is None or e_th < best["e_th"]:
                best = cand
            if e_th <= row["e_th"]:
                best = cand
                break
            # trapezoid error ~ h^p (p = 2 asymptotically): fit p to the last two successful points
            # (from N = 40 on), estimate the N it needs and jump straight to the largest N when even
            # that would not reach the GPM's error (saves the costly SX builds in between)
            if prev is not None and e_th < prev[1] and n >= 40:
                order = min(max(math.log(prev[1] / e_th) / math.log(n / prev[0]), 1.0), 4.0)
                need = n * (e_th / max(row["e_th"], 1e-300)) ** (1.0 / order)
                row["need"] = (need, order)
                if need > TRAP_N[-1] and i < len(TRAP_N) - 2:
                    tried.append("..")
                    i = len(TRAP_N) - 1
                    prev = (n, e_th)
                    continue
            prev = (n, e_th)
            i += 1
        sweeps.append((row, tried))
        if best is None:
            print(f"  {row['number']} {st.name:<14} no trapezoid solve succeeded: {' '.join(tried)}")
            continue
        tz = best["tz"]
        times = [best["dt"]] + [tz.solve()[2] for _ in range(REPEAT_TRAP - 1)]
        dt = statistics.median(times)
        trap_total += dt
        matched = best["e_th"] <= row["e_th"]
        print(f"  {row['number']} {st.name:<14} {best['n']:5d} {tz.build_time * 1e3:6.1f} ms {dt * 1e3:6.1f} ms "
              f"{best['iters']:5d} {best['e_th']:14.3e} {best['e_om']:14.3e} {'matched' if matched else 'best':>8} "
              f"{dt / row['ipopt']:14.1f}x")
    print(f"  {'four stages':<16} {'':>5} {'':>9} {trap_total * 1e3:6.1f} ms {'':>5} {'':>14} {'':>14} {'':>8} "
          f"{trap_total / tot_ipopt:14.1f}x")
    print("  sweeps (N:|d theta(tf)|; '..' = skipped, the O(h^p) fit of the last two points needs more than the largest N):")
    for row, tried in sweeps:
        need = row.get("need")
        extra = f"   fit: p = {need[1]:.2f}, N needed ~ {need[0]:.3g}" if need else ""
        print(f"    stage {row['number']}: {' '.join(tried)}{extra}")
    print(f"  (ratio: trapezoid IPOPT call / GPM IPOPT call at N = {NODES}; 'best' = GPM accuracy not reached,"
          f" best N shown)")
    print(f"total benchmark time {time.perf_counter() - t_bench:.1f} s")


def main(argv: list[str]) -> int:
    bench_gpm()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
