"""Benchmark of the gait-stage optimiser: the Gauss pseudospectral NLP against trapezoidal collocation.

Run ``python scripts/bench_gpm.py``; ``python scripts/bench_gpm.py --textbook`` instead prints the
textbook problems of tests/optimal/test_mesh.py (known optima) on one interval and refined to a mesh
tolerance, the build time against the re-solve time after a parameter change, and rockit on five
of the problems when it is installed (the ``bench`` extra). For each of the four gait stages (formulation ``paper``, with the
final time and pressure bounds that :func:`phr_sim.optimal.stages.optimise` picks) it prints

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

import importlib.metadata
import json
import math
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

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
TARGET_COLD_S = 0.5
#: The last commit whose stage NLPs held the model's numbers as constants (one NLP per parameter set).
BASELINE_REV = "4198d97"
CHANGES = 3
ROUNDS = 3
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
    of ``stages._solved_ocp``, the problem ``stages.optimise`` solves); defects
    X_{k+1} - X_k - h/2 (f_k + f_{k+1}) = 0 divided by x_scale;
    J = sum h/2 (u_k^2 + u_{k+1}^2) with u in MPa (the GPM's cost), divided by a cost scale
    passed as a parameter (|J| at the guess, as the GPM does).
    """

    def __init__(self, st: strokes.Stage, n: int, tf: float, p_bounds_Pa: tuple[float, float]):
        t_start = time.perf_counter()
        ocp = stages._solved_ocp(st, "paper", tf, p_bounds_Pa, None)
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
def _median_gpm_solve(tr: gpm.Transcription, ocp: gpm.OCP):
    walls, ipopt = [], []
    sol = None
    for _ in range(REPEAT_GPM):
        t0 = time.perf_counter()
        sol = tr.solve_ocp(ocp)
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
        sol, wall, ipopt = _median_gpm_solve(tr, stages._solved_ocp(st, "paper", tf, bounds, None))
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
    print("  (solve = wall time of Transcription.solve_ocp(); ipopt = the IPOPT call alone, Solution.solve_time;"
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


# ----- textbook problems: one interval against mesh refinement, build once, rockit ---------------
TEXTBOOK_NODES = (10, 20, 40)
MESH_TOL = 1e-7
RESOLVE_REPEAT = 20
ROCKIT_N = (40, 160)


def _timed(fn, repeat: int = 1):
    """(result of the last call, median wall time of ``repeat`` calls)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def bench_textbook() -> None:
    """Accuracy and time of each textbook problem (tests/optimal/test_mesh.py's BENCHMARK, known optima) on
    one interval of 10/20/40 LG points and refined to MESH_TOL from one interval of 10 points."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    from tests.test_mesh import BENCHMARK

    print(f"textbook problems: relative objective error |J - J*| / |J*| and wall time (solve() from the default"
          f" guess, fresh build included; mesh: mesh_tol = {MESH_TOL:g} from 1 x 10 nodes)")
    head = "".join(f" {'N=' + str(n):>18}" for n in TEXTBOOK_NODES)
    print(f"  {'problem':<42}{head} {'refined':>18} {'intervals/nodes/iter':>21}")
    for name, (ocp, j) in BENCHMARK.items():
        cells = []
        for n in TEXTBOOK_NODES:
            gpm._CACHE.clear()
            sol, dt = _timed(lambda: gpm.solve(ocp, nodes=n))
            cells.append(f" {abs(sol.objective - j) / abs(j):9.1e} {dt * 1e3:6.1f} ms")
        gpm._MESH_CACHE.clear()
        sol, dt = _timed(lambda: gpm.solve(ocp, nodes=10, mesh_tol=MESH_TOL))
        m = sol.mesh
        cells.append(f" {abs(sol.objective - j) / abs(j):9.1e} {dt * 1e3:6.1f} ms")
        print(f"  {name:<42}{''.join(cells)} {m.intervals:>9}/{m.total_nodes}/{m.iterations}"
              + ("" if m.converged else " (not converged)"))


def bench_build_once() -> None:
    """Build against re-solve: a static parameter (fixed by its bounds) changed between solves."""
    ph = gpm.Phase(dynamics=lambda x, u, p, t: [x[1], u[0] + p[0]], n_x=2, n_u=1, tf=1.0,
                   x0=[0.0, 0.0], xf=[1.0, 0.0], running_cost=lambda x, u, p, t: u[0] ** 2)
    print()
    print(f"build once: x'' = u + p, p fixed by its bounds, min int u^2 (J = 12 + p^2); median of {RESOLVE_REPEAT}")
    print(f"  {'mesh':<18} {'build':>9} {'re-solve':>9} {'ratio':>6} {'builds during re-solves':>24}")
    for mesh in (gpm.Mesh((-1.0, 1.0), (20,)), gpm.Mesh.uniform(4, 10), gpm.Mesh.uniform(16, 6)):
        base = gpm.Problem([ph], n_p=1, p_lb=[0.0], p_ub=[0.0], p_scale=[1.0])
        _, build = _timed(lambda: gpm.MeshTranscription(base, [mesh]), 3)
        tr = gpm.transcribe_problem(base, [mesh])
        before = gpm.build_count()
        values = iter(np.linspace(-2.0, 2.0, RESOLVE_REPEAT))

        def resolve():
            c = float(next(values))
            sol = tr.solve(gpm.Problem([ph], n_p=1, p_lb=[c], p_ub=[c], p_scale=[1.0]))
            assert abs(sol.objective - 12 - c ** 2) < 1e-8 * (12 + c ** 2)
            return sol

        _, dt = _timed(resolve, RESOLVE_REPEAT)
        label = f"{mesh.intervals} x {mesh.nodes[0]}"
        print(f"  {label:<18} {build * 1e3:6.1f} ms {dt * 1e3:6.2f} ms {build / dt:5.0f}x {gpm.build_count() - before:>24}")


def _rockit_problems():
    """The rockit forms of five textbook problems: (name, builder(N) -> (ocp, objective expr), J*)."""
    from rockit import FreeTime, MultipleShooting, Ocp

    def di(ocp):
        x, v, u = ocp.state(), ocp.state(), ocp.control()
        ocp.set_der(x, v)
        ocp.set_der(v, u)
        return x, v, u

    def min_time(n):
        ocp = Ocp(T=FreeTime(1.0))
        x, v, u = di(ocp)
        ocp.subject_to(-1 <= (u <= 1))
        for e, a, b in ((x, 1, 0), (v, 0, 0)):
            ocp.subject_to(ocp.at_t0(e) == a)
            ocp.subject_to(ocp.at_tf(e) == b)
        ocp.add_objective(ocp.T)
        return ocp, ocp.T

    def bryson(n):
        ocp = Ocp(T=1.0)
        x, v, u = di(ocp)
        ocp.subject_to(x <= 1 / 9)
        for e, a, b in ((x, 0, 0), (v, 1, -1)):
            ocp.subject_to(ocp.at_t0(e) == a)
            ocp.subject_to(ocp.at_tf(e) == b)
        j = ocp.integral(0.5 * u ** 2)
        ocp.add_objective(j)
        return ocp, j

    def brach(n):
        ocp = Ocp(T=FreeTime(0.5))
        x, y, v, th = ocp.state(), ocp.state(), ocp.state(), ocp.control()
        ocp.set_der(x, v * ca.sin(th))
        ocp.set_der(y, v * ca.cos(th))
        ocp.set_der(v, 9.81 * ca.cos(th))
        ocp.subject_to(-0.5 <= (th <= math.pi))
        ocp.set_initial(th, 0.5)
        for e in (x, y, v):
            ocp.subject_to(ocp.at_t0(e) == 0)
        ocp.subject_to(ocp.at_tf(x) == 1.0)
        ocp.subject_to(ocp.at_tf(y) == 0.65)
        ocp.add_objective(ocp.T)
        return ocp, ocp.T

    def garg(n):
        ocp = Ocp(T=2.0)
        y, u = ocp.state(), ocp.control()
        ocp.set_der(y, 2.5 * (-y + y * u - u ** 2))
        ocp.subject_to(ocp.at_t0(y) == 1)
        ocp.add_objective(-ocp.at_tf(y))
        return ocp, -ocp.at_tf(y)

    def singular(n):
        ocp = Ocp(T=2.0)
        x, u = ocp.state(), ocp.control()
        ocp.set_der(x, u)
        ocp.subject_to(-1 <= (u <= 1))
        ocp.subject_to(ocp.at_t0(x) == 1)
        j = ocp.integral(x ** 2)
        ocp.add_objective(j)
        return ocp, j

    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    from tests.test_mesh import BENCHMARK
    names = ("min-time double integrator", "Bryson-Denham", "brachistochrone", "Garg et al. 2010", "singular arc")
    return MultipleShooting, [(nm, b, BENCHMARK[nm][1]) for nm, b in zip(names, (min_time, bryson, brach, garg, singular))]


def bench_rockit() -> None:
    """rockit (multiple shooting, RK4, N control intervals, the same IPOPT tolerance) on five textbook
    problems, one run each, against this solver refined to MESH_TOL."""
    print()
    try:
        import rockit  # noqa: F401
    except ImportError:
        print("rockit: not installed (pip install 'phr-sim[bench]' or rockit-meco); comparison skipped")
        return
    MultipleShooting, problems = _rockit_problems()
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    from tests.test_mesh import BENCHMARK
    print(f"rockit {importlib.metadata.version('rockit-meco')}: MultipleShooting(N, M=1, intg='rk'),"
          " IPOPT tol 1e-10, one run, build + solve; this solver: mesh_tol = 1e-7, one run, build + solve")
    head = "".join(f" {'rockit N=' + str(n):>22}" for n in ROCKIT_N)
    print(f"  {'problem':<30}{head} {'gpm refined':>22}")
    for name, builder, j in problems:
        cells = []
        for n in ROCKIT_N:
            def run():
                ocp, jexpr = builder(n)
                ocp.method(MultipleShooting(N=n, M=1, intg="rk"))
                ocp.solver("ipopt", {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10}})
                return ocp.solve().value(jexpr)
            try:
                val, dt = _timed(run)
                cells.append(f" {abs(val - j) / abs(j):9.1e} {dt * 1e3:8.1f} ms")
            except Exception as exc:  # noqa: BLE001 - report a failed rockit solve and go on
                cells.append(f" {'failed: ' + type(exc).__name__:>22}")
        gpm._MESH_CACHE.clear()
        sol, dt = _timed(lambda: gpm.solve(BENCHMARK[name][0], nodes=10, mesh_tol=MESH_TOL))
        cells.append(f" {abs(sol.objective - j) / abs(j):9.1e} {dt * 1e3:8.1f} ms")
        print(f"  {name:<30}{''.join(cells)}")


# ----- cold and after a parameter change, against the previous path ----------------------------
_CHILD = """
import json, time
t0 = time.perf_counter()
from dataclasses import replace
from phr_sim.optimal import gpm, stages
from phr_sim.params import Params
t1 = time.perf_counter()
p = Params()
stages.optimise_gait(p)
out = dict(imports=t1 - t0, cold=time.perf_counter() - t1, cold_builds=gpm.build_count(), changes={})
variants = dict(
    friction=lambda k: replace(p, foot=replace(p.foot, friction=0.6 + 0.1 * k)),
    trunk_mass=lambda k: replace(p, trunk=replace(p.trunk, mass_kg=p.trunk.mass_kg * (1.0 + 0.05 * (k + 1)))),
    geometry=lambda k: replace(p, shank=replace(p.shank, length_m=p.shank.length_m * (1.0 + 0.02 * (k + 1)))),
    shank_mass=lambda k: replace(p, shank=replace(p.shank, mass_kg=p.shank.mass_kg * (1.0 + 0.05 * (k + 1)))),
)
for name, make in variants.items():
    builds, runs = gpm.build_count(), []
    for k in range(CHANGES):
        q, times = make(k), []
        for n in (1, 2, 3, 4):
            start = time.perf_counter()
            stages.optimise(n, params=q)
            times.append(time.perf_counter() - start)
        runs.append(times)
    out["changes"][name] = dict(runs=runs, builds=gpm.build_count() - builds)
print(json.dumps(out))
"""


def _measure(tree: Path) -> dict:
    """:data:`_CHILD` in a fresh Python process on the ``phr_sim`` package under ``tree`` (its working
    directory too: ``python -c`` imports from there first)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = _CHILD.replace("CHANGES", str(CHANGES))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tree, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _baseline_tree(root: Path, into: Path) -> Path:
    """``phr_sim`` as it was at :data:`BASELINE_REV`, unpacked under ``into``."""
    archive = subprocess.run(["git", "-C", str(root), "archive", BASELINE_REV, "phr_sim"], check=True,
                             capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def _summary(run: dict) -> dict:
    """One process's figures: imports, cold, and per change the four stages' and the slowest stage's
    time (medians over the changes), with the NLP builds."""
    out = dict(imports=run["imports"], cold=run["cold"], cold_builds=run["cold_builds"])
    for name, x in run["changes"].items():
        out[name] = (statistics.median(sum(r) for r in x["runs"]), statistics.median(max(r) for r in x["runs"]),
                     x["builds"])
    return out


def _best(runs: list[dict]) -> dict:
    """The least of each time over the rounds (the machine is shared: the least is the one least
    disturbed); the build counts, which do not vary, from the first."""
    out = dict(runs[0])
    for key, value in runs[0].items():
        if isinstance(value, tuple):
            out[key] = (min(r[key][0] for r in runs), min(r[key][1] for r in runs), value[2])
        elif isinstance(value, float):
            out[key] = min(r[key] for r in runs)
    return out


def bench_parameters() -> None:
    """The four stages cold (imports apart, NLP builds included) and re-solved after a change of a
    parameter no stage model reads (friction), of one the stance model reads (trunk mass), of
    their geometry (shank length: the stance model reads it, the swing models' shank is its mass,
    inertia and centre) and of one all four models read (shank mass); this tree and :data:`BASELINE_REV` each in a fresh process, in
    :data:`ROUNDS` alternating rounds of this run."""
    root = Path(__file__).resolve().parents[1]
    olds, news, loads = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        baseline = _baseline_tree(root, Path(tmp))
        for _ in range(ROUNDS):
            olds.append(_summary(_measure(baseline)))
            news.append(_summary(_measure(root)))
            loads.append(os.getloadavg()[0])
    old, new = _best(olds), _best(news)
    print(f"four gait stages (paper, N = {NODES}): cold, then re-solved after {CHANGES} changes of a parameter "
          f"(median over the changes, least of {ROUNDS} rounds; a fresh process each, this run, 1-min load "
          f"{min(loads):.1f}-{max(loads):.1f} on {os.cpu_count()} cores)")
    print(f"  {'':<34} {'this tree':>14} {BASELINE_REV + ' (before)':>18} {'ratio':>7}")

    def row(label: str, a: float, b: float, unit: str = "s", scale: float = 1.0) -> None:
        print(f"  {label:<34} {a * scale:11.3f} {unit:<2} {b * scale:15.3f} {unit:<2} {b / a:6.1f}x")

    row("imports", new["imports"], old["imports"])
    row("cold: optimise_gait(Params())", new["cold"], old["cold"])
    print(f"  {'  NLP builds':<34} {new['cold_builds']:14d} {old['cold_builds']:18d}")
    names = (("friction", "friction changed"), ("trunk_mass", "trunk mass changed"), ("geometry", "shank length changed"),
             ("shank_mass", "shank mass changed"))
    for name, what in names:
        (four_a, slow_a, builds_a), (four_b, slow_b, builds_b) = new[name], old[name]
        row(f"{what}: four stages", four_a, four_b, "ms", 1e3)
        row("  slowest stage", slow_a, slow_b, "ms", 1e3)
        print(f"  {'  NLP builds':<34} {builds_a:14d} {builds_b:18d}")
    resolve = max(new[name][1] for name, _ in names)
    rebuilt = sum(new[name][2] for name, _ in names)
    print(f"  target: a stage re-solved after a parameter change <= {TARGET_STAGE_S * 1e3:.0f} ms with no rebuild: "
          f"{resolve * 1e3:.1f} ms, {rebuilt} rebuilds -> {'met' if resolve <= TARGET_STAGE_S and not rebuilt else 'NOT met'}")
    print(f"  target: four stages cold <= {TARGET_COLD_S:.1f} s: {new['cold']:.3f} s -> "
          f"{'met' if new['cold'] <= TARGET_COLD_S else 'NOT met'} ({old['cold'] / new['cold']:.1f}x faster than before)")


def main(argv: list[str]) -> int:
    """``bench_gpm.py`` runs the stage benchmarks, ``--textbook`` the textbook/mesh/build/rockit one,
    ``--parameters`` only the cold and re-solve one."""
    if "--textbook" in argv:
        bench_textbook()
        bench_build_once()
        bench_rockit()
    elif "--parameters" in argv:
        bench_parameters()
    else:
        bench_parameters()
        print()
        bench_gpm()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
