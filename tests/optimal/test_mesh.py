"""Tests of the mesh, phase, parameter and constraint layer of phr_sim.optimal.gpm and of
phr_sim.optimal.mesh: a benchmark of textbook problems with known optima, solved from the default
guess at 10-40 nodes and refined to mesh_tol = 1e-7, then phases, static parameters, path and
event constraints, costates on a mesh, the failure classes and building once.

Tolerances: a refined solution meets mesh_tol = 1e-7 in every interval, and each optimum is
checked to 1e-5 relative, the brief's target (measured 1e-12 .. 2e-9, see docs/gpm.md). On one
interval the non-smooth problems converge algebraically; there only "solved, near the optimum"
is checked, to the measured error at 10 nodes times about 2.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from phr_sim.errors import Infeasible, NotConverged, ParameterError
from phr_sim.optimal import gpm, mesh
from phr_sim.optimal.gpm import (
    OCP,
    Phase,
    PhaseLink,
    Problem,
    solve,
    solve_problem,
    transcribe_problem,
)
from phr_sim.optimal.nodes import Mesh, integration_matrix, lg_nodes


def _di(x, u, t):
    return [x[1], u[0]]


def _min_tf(x0, xf, t0, tf):
    return tf


G = 9.81
V0 = 0.3


def _garg_lambda(t):
    """Garg et al. (2010), Sec. 6: costate of min -y(2), y' = 5/2 (-y + y u - u^2), y(0) = 1."""
    return -np.exp(2 * np.log(1 + 3 * np.exp(5 * t / 2)) - 5 * t / 2) / (np.exp(-5) + 6 + 9 * np.exp(5))


def _brach_tf(xf=1.0, yf=0.65):
    from scipy.optimize import brentq
    phi = brentq(lambda p: (p - math.sin(p)) / (1 - math.cos(p)) - xf / yf, 1e-3, 2 * math.pi - 1e-3)
    return phi * math.sqrt(yf / (1 - math.cos(phi)) / G)


BENCHMARK = {
    # x'' = u, |u| <= 1, (1, 0) -> (0, 0), min tf: bang-bang, tf = 2 (switch at 1, mid-phase)
    "min-time double integrator": (OCP(dynamics=_di, n_x=2, n_u=1, tf=(0.1, 10.0), x0=[1.0, 0.0], xf=[0.0, 0.0],
                                       u_lb=[-1.0], u_ub=[1.0], terminal_cost=_min_tf), 2.0),
    # same from (1, 0.3): u = -1 until t1 = v0 + sqrt(v0^2/2 + 1), tf = v0 + 2 sqrt(v0^2/2 + 1) (switch at 0.564 tf)
    "min-time double integrator, moving start": (
        OCP(dynamics=_di, n_x=2, n_u=1, tf=(0.1, 10.0), x0=[1.0, V0], xf=[0.0, 0.0],
            u_lb=[-1.0], u_ub=[1.0], terminal_cost=_min_tf), V0 + 2 * math.sqrt(V0 ** 2 / 2 + 1)),
    # max x(2), x'' = u, |u| <= 1, v(2) = 0: u = +1 then -1, x(2) = 1
    "bang-bang, fixed time": (OCP(dynamics=_di, n_x=2, n_u=1, tf=2.0, x0=[0.0, 0.0], xf=[None, 0.0],
                                  u_lb=[-1.0], u_ub=[1.0], terminal_cost=lambda x0, xf, t0, tf: -xf[0]), -1.0),
    # Bryson-Denham, x <= l = 1/9: J = 4 / (9 l) = 4 (boundary arc on [3l, 1 - 3l])
    "Bryson-Denham": (OCP(dynamics=_di, n_x=2, n_u=1, tf=1.0, x0=[0.0, 1.0], xf=[0.0, -1.0], x_ub=[1 / 9, math.inf],
                          running_cost=lambda x, u, t: 0.5 * u[0] ** 2), 4.0),
    # brachistochrone to (1, 0.65): the cycloid's time
    "brachistochrone": (OCP(dynamics=lambda x, u, t: [x[2] * ca.sin(u[0]), x[2] * ca.cos(u[0]), G * ca.cos(u[0])],
                            n_x=3, n_u=1, tf=(0.05, 3.0), x0=[0.0, 0.0, 0.0], xf=[1.0, 0.65, None],
                            u_lb=[-0.5], u_ub=[math.pi], terminal_cost=_min_tf), _brach_tf()),
    # Garg et al. 2010: J = -y(2) = -4 / (1 + 3 e^5)
    "Garg et al. 2010": (OCP(dynamics=lambda x, u, t: [2.5 * (-x[0] + x[0] * u[0] - u[0] ** 2)], n_x=1, n_u=1,
                             tf=2.0, x0=[1.0], terminal_cost=lambda x0, xf, t0, tf: -xf[0]),
                         -4 / (1 + 3 * math.exp(5))),
    # singular arc: x' = u, |u| <= 1, x(0) = 1, min int_0^2 x^2: u = -1 to t = 1, then the
    # singular arc x = u = 0; J = 1/3
    "singular arc": (OCP(dynamics=lambda x, u, t: [u[0]], n_x=1, n_u=1, tf=2.0, x0=[1.0], u_lb=[-1.0], u_ub=[1.0],
                         running_cost=lambda x, u, t: x[0] ** 2), 1.0 / 3.0),
}


@pytest.mark.parametrize("name", list(BENCHMARK))
@pytest.mark.parametrize("nodes", [10, 20, 40])
def test_benchmark_default_guess_solves(name, nodes):
    """From the default guess every benchmark problem solves on one interval of 10, 20 and 40
    nodes (the retry ladder may be used) and lands within 1e-2 relative of its optimum
    (measured worst: 8e-3, the moving-start min-time problem at 10 nodes)."""
    ocp, j = BENCHMARK[name]
    sol = solve(ocp, nodes=nodes)
    assert sol.success
    assert abs(sol.objective - j) <= 1e-2 * abs(j)


@pytest.mark.parametrize("name", list(BENCHMARK))
def test_benchmark_refined_reaches_optimum(name):
    """mesh_tol = 1e-7 from one interval of 10 nodes: the refinement converges (every interval's
    estimate <= 1e-7, within the iteration limit) and the objective matches the known optimum to
    1e-5 relative (measured <= 2e-9)."""
    ocp, j = BENCHMARK[name]
    sol = solve(ocp, nodes=10, mesh_tol=1e-7)
    assert sol.success and sol.mesh.converged
    assert sol.mesh.max_error <= 1e-7 and len(sol.mesh.errors) == sol.mesh.intervals
    assert abs(sol.objective - j) <= 1e-5 * abs(j)


def test_refinement_splits_at_a_switch_and_raises_degree_where_smooth():
    """The moving-start min-time problem's switch (t1 = 1.3222) ends inside a short interval
    (under 5 % of the phase, measured 0.04 %) and the refinement took several iterations; the
    smooth Garg problem is refined by degree only (one interval, more than 10 nodes)."""
    ocp, _ = BENCHMARK["min-time double integrator, moving start"]
    sol = solve(ocp, nodes=10, mesh_tol=1e-7)
    t1 = V0 + math.sqrt(V0 ** 2 / 2 + 1)
    b = (np.asarray(sol.mesh.boundaries) + 1) / 2 * sol.tf
    k = int(np.searchsorted(b, t1)) - 1
    assert (b[k + 1] - b[k]) / sol.tf < 0.05
    assert sol.mesh.iterations >= 3 and sol.mesh.intervals > 3
    garg, _ = BENCHMARK["Garg et al. 2010"]
    g = solve(garg, nodes=10, mesh_tol=1e-7)
    assert g.mesh.intervals == 1 and g.mesh.nodes[0] > 10 and g.mesh.iterations >= 1


def test_without_mesh_tol_is_one_interval():
    """No mesh_tol: today's single interval, the mesh says so and carries no estimate."""
    ocp, _ = BENCHMARK["Garg et al. 2010"]
    sol = solve(ocp, nodes=12)
    assert sol.mesh.intervals == 1 and sol.mesh.nodes == (12,) and sol.mesh.errors is None


def test_mesh_iteration_limit_is_reported():
    """mesh_max_iter = 1 on the moving-start problem (it needs more): the result says it did not
    converge, after 1 iteration, with an error above the tolerance."""
    ocp, _ = BENCHMARK["min-time double integrator, moving start"]
    sol = solve(ocp, nodes=10, mesh_tol=1e-7, mesh_max_iter=1)
    assert sol.mesh.iterations == 1 and sol.mesh.converged is False and sol.mesh.max_error > 1e-7


def test_costates_on_a_mesh_garg():
    """Garg et al.'s costate on three intervals of 8 nodes each: lambda at every LG point and at
    both ends to 1e-7 (the problem is smooth: spectral accuracy, floor set by IPOPT's tol)."""
    ocp, j = BENCHMARK["Garg et al. 2010"]
    ph = replace(gpm.phase_of(ocp), mesh=Mesh.uniform(3, 8))
    sol = solve_problem(Problem([ph]))
    s = sol.phases[0]
    assert s.mesh.intervals == 3 and s.costate.shape == (1, 24)
    assert abs(sol.objective - j) < 1e-9
    assert np.max(np.abs(s.costate[0] - _garg_lambda(s.costate_times))) < 1e-7
    assert abs(s.costate_t0[0] - _garg_lambda(0.0)) < 1e-7 and abs(s.costate_tf[0] - _garg_lambda(2.0)) < 1e-7
    # state interpolation is piecewise and passes every column (start of each interval, nodes)
    assert np.max(np.abs(s.state(s.t[:-1]) - s.x[:, :-1])) < 1e-12
    assert abs(s.state(s.tf)[0] - s.x_f[0]) < 1e-9


# --------------------------------------------------------------------------------------------
# Phases, parameters, path and event constraints
# --------------------------------------------------------------------------------------------
def _di_p(x, u, p, t):
    return [x[1], u[0]]


def _u2_p(x, u, p, t):
    return u[0] ** 2


def test_two_phases_make_one_double_integrator():
    """x'' = u, (0, 0) -> (1, 0) in 1 s, min int u^2, as two phases joined at a free t1 in
    (0.2, 0.8) by state and time continuity: J = 12, u = 6 - 12 t and the costate
    lambda_v = 24 t - 12 in both phases (to 1e-8: cubic, exact at 6 nodes)."""
    p1 = Phase(dynamics=_di_p, n_x=2, n_u=1, t0=0.0, tf=(0.2, 0.8), x0=[0.0, 0.0], running_cost=_u2_p)
    p2 = Phase(dynamics=_di_p, n_x=2, n_u=1, t0=(0.2, 0.8), tf=1.0, xf=[1.0, 0.0], running_cost=_u2_p)
    sol = solve_problem(Problem([p1, p2]), nodes=6)
    assert abs(sol.objective - 12.0) < 1e-8
    a, b = sol.phases
    assert abs(a.tf - b.t0) < 1e-12 and np.max(np.abs(a.x_f - b.x[:, 0])) < 1e-10
    for s in sol.phases:
        assert np.max(np.abs(s.u[0] - (6 - 12 * s.costate_times))) < 1e-8
        assert np.max(np.abs(s.costate[1] - (24 * s.costate_times - 12))) < 1e-8
    assert abs(a.objective + b.objective - 12.0) < 1e-8


def test_phase_duration_bounds_and_no_link():
    """Two unlinked rest-to-rest moves (of 1 and 2), each min int u^2 over a free duration T in
    [0.5, 2]: J = 12 d^2 / T^3 falls with T, so each phase takes T = 2 (J = 12/8 and 4 * 12/8).
    IPOPT relaxes the duration bound by 1e-8 relative (tf = 2 + 1e-8 measured), so T to 2e-8
    and J to 1e-7."""
    ph = Phase(dynamics=_di_p, n_x=2, n_u=1, t0=0.0, tf=(0.1, 10.0), duration=(0.5, 2.0),
               x0=[0.0, 0.0], xf=[1.0, 0.0], running_cost=_u2_p)
    sol = solve_problem(Problem([ph, replace(ph, x0=[1.0, 0.0], xf=[3.0, 0.0])], links=()), nodes=6)
    assert abs(sol.phases[0].tf - 2.0) < 2e-8 and abs(sol.phases[1].tf - 2.0) < 2e-8
    assert abs(sol.phases[0].objective - 12 / 8) < 1e-7 and abs(sol.phases[1].objective - 4 * 12 / 8) < 1e-7


def test_static_parameter_as_final_time():
    """Min-time double integrator with the duration as a static parameter p in [0.5, 5] on a
    fixed tau in [0, 1]: x' = p v, v' = p u, J = p. The optimum p = 2 (tf of the benchmark)
    is reached to 1e-5 relative after refinement, and Solution.parameters reports it."""
    ph = Phase(dynamics=lambda x, u, p, t: [p[0] * x[1], p[0] * u[0]], n_x=2, n_u=1, t0=0.0, tf=1.0,
               x0=[1.0, 0.0], xf=[0.0, 0.0], u_lb=[-1.0], u_ub=[1.0],
               terminal_cost=lambda x0, xf, t0, tf, p: p[0])
    sol = solve_problem(Problem([ph], n_p=1, p_lb=[0.5], p_ub=[5.0]), nodes=10, mesh_tol=1e-7)
    assert abs(sol.parameters[0] - 2.0) < 2e-5 and abs(sol.objective - 2.0) < 2e-5
    assert sol.phases[0].parameters[0] == sol.parameters[0]


def test_parameter_change_does_not_rebuild():
    """x'' = u + p with p fixed by its bounds, (0, 0) -> (1, 0), min int u^2: u = 6 - 12 t - p,
    J = 12 + p^2 (to 1e-9). Re-solving for other p values reuses the NLP: the build count
    does not move (and the cached transcription is the same object)."""
    ph = Phase(dynamics=lambda x, u, p, t: [x[1], u[0] + p[0]], n_x=2, n_u=1, tf=1.0,
               x0=[0.0, 0.0], xf=[1.0, 0.0], running_cost=_u2_p)
    base = Problem([ph], n_p=1, p_lb=[0.0], p_ub=[0.0], p_scale=[1.0])
    solve_problem(base, nodes=8)
    tr = transcribe_problem(base, [Mesh((-1.0, 1.0), (8,))])
    builds = gpm.build_count()
    for c in (0.5, -2.0, 3.0):
        sol = solve_problem(replace(base, p_lb=[c], p_ub=[c]), nodes=8)
        assert abs(sol.objective - (12 + c ** 2)) < 1e-9 * (12 + c ** 2)
    assert gpm.build_count() == builds
    assert transcribe_problem(base, [Mesh((-1.0, 1.0), (8,))]) is tr
    # a new x0 or tf bound is a re-solve too; a new node count is a build
    solve_problem(replace(base, phases=[replace(ph, x0=[0.2, 0.0])]), nodes=8)
    assert gpm.build_count() == builds
    solve_problem(base, nodes=9)
    assert gpm.build_count() == builds + 1


def test_other_solver_options_reuse_the_transcription():
    """A problem transcribed for one set of solver options is solved with others (IPOPT's own:
    tolerances, barrier, bound push) on the same NLP and derivatives, without a build, to the same
    answer (J = 12); options that ask for another kind of Hessian are a build."""
    ph = Phase(dynamics=lambda x, u, p, t: [x[1], u[0] + p[0]], n_x=2, n_u=1, tf=1.0,
               x0=[0.0, 0.0], xf=[1.0, 0.0], running_cost=_u2_p)
    base = Problem([ph], n_p=1, p_lb=[0.0], p_ub=[0.0], p_scale=[1.0])
    solve_problem(base, nodes=7)
    builds = gpm.build_count()
    other = gpm.SolverOptions(tol=1e-9, ipopt={"mu_strategy": "adaptive", "bound_push": 1e-8, "bound_frac": 1e-8})
    sol = solve_problem(base, nodes=7, options=other)
    assert gpm.build_count() == builds and abs(sol.objective - 12.0) < 1e-8
    assert transcribe_problem(base, [Mesh((-1.0, 1.0), (7,))], other).options is other
    lbfgs = gpm.SolverOptions(ipopt={"hessian_approximation": "limited-memory"})
    assert abs(solve_problem(base, nodes=7, options=lbfgs).objective - 12.0) < 1e-6
    assert gpm.build_count() == builds + 1


def test_path_constraint_bryson_denham():
    """Bryson-Denham with x <= 1/9 as a path constraint c = x - 1/9 <= 0 (not a state bound):
    J = 4 to 1e-5 relative after refinement, and c <= 1e-8 at every LG point (the collocation
    points; an interval's start is not one)."""
    ph = Phase(dynamics=_di_p, n_x=2, n_u=1, tf=1.0, x0=[0.0, 1.0], xf=[0.0, -1.0],
               running_cost=lambda x, u, p, t: 0.5 * u[0] ** 2,
               path=lambda x, u, p, t: [x[0] - 1 / 9], n_path=1)
    sol = solve_problem(Problem([ph]), nodes=10, mesh_tol=1e-7)
    assert abs(sol.objective - 4.0) < 4e-5
    s = sol.phases[0]
    assert np.max(s.state(s.costate_times)[0]) <= 1 / 9 + 1e-8


def test_path_constraint_on_the_control():
    """Min-time double integrator with |u| <= 1 written as the path constraint u^2 <= 1: tf = 2
    to 1e-5 relative after refinement."""
    ph = Phase(dynamics=_di_p, n_x=2, n_u=1, tf=(0.1, 10.0), x0=[1.0, 0.0], xf=[0.0, 0.0],
               terminal_cost=lambda x0, xf, t0, tf, p: tf,
               path=lambda x, u, p, t: [u[0] ** 2], n_path=1, path_lb=[-math.inf], path_ub=[1.0], u_scale=[1.0])
    sol = solve_problem(Problem([ph]), nodes=10, mesh_tol=1e-7)
    assert abs(sol.phases[0].tf - 2.0) < 2e-5


def test_event_constraints_equality_and_inequality():
    """min int u^2, x'' = u from rest, x(1) free but the events x(1) + v(1) = 1 (equality) and
    x(1) in [0.5, 0.8] (inequality). Reaching (x, v) costs 12 x^2 - 12 x v + 4 v^2, on the
    line v = 1 - x that is 28 x^2 - 20 x + 4, least at x = 5/14 < 0.5: the inequality is active
    at its lower bound, x(1) = v(1) = 0.5, and J equals the fixed-end problem's, 3. IPOPT
    relaxes the inequality's bound by about 1e-8 (measured J 6e-9 low), so both to 2e-8."""
    ev = Phase(dynamics=_di_p, n_x=2, n_u=1, tf=1.0, x0=[0.0, 0.0], running_cost=_u2_p,
               events=lambda x0, xf, t0, tf, p: [xf[0] + xf[1], xf[0]], n_events=2,
               event_lb=[1.0, 0.5], event_ub=[1.0, 0.8])
    sol = solve_problem(Problem([ev]), nodes=6)
    fixed = solve(OCP(dynamics=_di, n_x=2, n_u=1, tf=1.0, x0=[0.0, 0.0], xf=[0.5, 0.5],
                      running_cost=lambda x, u, t: u[0] ** 2), nodes=6)
    assert abs(sol.phases[0].x_f[0] - 0.5) < 2e-8 and abs(sol.phases[0].x_f[1] - 0.5) < 2e-8
    assert abs(sol.objective - fixed.objective) < 2e-8 and abs(fixed.objective - (28 / 4 - 10 + 4)) < 1e-9


# --------------------------------------------------------------------------------------------
# Failure classes, guesses, periodic controls, grid maths, argument checks
# --------------------------------------------------------------------------------------------
def test_infeasible_problem_raises_infeasible():
    """x' = u, |u| <= 1 cannot reach 5 in 1 s: Infeasible (IPOPT's Infeasible_Problem_Detected)
    from the mesh solver too, with the attempts listed."""
    ph = Phase(dynamics=lambda x, u, p, t: [u[0]], n_x=1, n_u=1, tf=1.0, x0=[0.0], xf=[5.0], u_lb=[-1.0],
               u_ub=[1.0], running_cost=_u2_p)
    with pytest.raises(Infeasible) as info:
        solve_problem(Problem([ph]), nodes=8)
    assert info.value.status == "Infeasible_Problem_Detected" and info.value.attempts


def test_not_converged_problem_raises_not_converged():
    """max x(1) with x' = u, u unbounded, has no minimum: NotConverged (not Infeasible: IPOPT
    proves no infeasibility), status Maximum_Iterations_Exceeded, three attempts (the ladder)."""
    ocp = OCP(dynamics=lambda x, u, t: [u[0]], n_x=1, n_u=1, tf=1.0, x0=[0.0],
              terminal_cost=lambda x0, xf, t0, tf: -xf[0])
    with pytest.raises(NotConverged) as info:
        solve(ocp, nodes=6, mesh_tol=1e-7, max_iter=50)
    assert not isinstance(info.value, Infeasible)
    assert info.value.status == "Maximum_Iterations_Exceeded" and len(info.value.attempts) == 3


def test_retry_ladder_rescues_a_bad_first_attempt():
    """The brachistochrone with v = sqrt(2 g y): a given guess with y < 0 makes the dynamics NaN
    (Invalid_Number_Detected); the ladder's integrated guess then solves it, to the same tf as
    from the default guess (1e-9; the sqrt at y = 0 keeps both 7e-3 from the cycloid at 16
    nodes)."""
    ph = Phase(dynamics=lambda x, u, p, t: [ca.sqrt(2 * G * x[1]) * ca.sin(u[0]), ca.sqrt(2 * G * x[1]) * ca.cos(u[0])],
               n_x=2, n_u=1, tf=(0.05, 3.0), x0=[0.0, 0.0], xf=[1.0, 0.65], u_lb=[0.0], u_ub=[math.pi],
               terminal_cost=lambda x0, xf, t0, tf, p: tf)
    sol = solve_problem(Problem([ph]), nodes=16, guess=lambda t: ([0.5, -5.0], [3.0]))
    assert sol.attempts[0].startswith("given guess") and not sol.attempts[0].endswith("Succeeded")
    assert sol.success and abs(sol.objective - solve_problem(Problem([ph]), nodes=16).objective) < 1e-9


def test_integrated_guess_is_dynamically_consistent():
    """The default guess integrates the dynamics from x0 under the mid-bound control: for
    x' = 1 + 0 u on [0, 2] from 0 with a free end, x(t) = t at every column (RK4 is exact)."""
    ph = Phase(dynamics=lambda x, u, p, t: [1.0 + 0 * u[0]], n_x=1, n_u=1, tf=2.0, x0=[0.0],
               u_lb=[-1.0], u_ub=[1.0], running_cost=_u2_p)
    tr = transcribe_problem(Problem([ph]), [Mesh.uniform(2, 5)])
    X, _, t0, tf = tr._phase_guess(tr.problem, 0, "integrated", None, None)
    t = t0 + (tf - t0) * (gpm._mesh_taus(tr.meshes[0])[0] + 1) / 2
    assert np.max(np.abs(X[0] - t)) < 1e-12


def test_periodic_control_is_unwrapped():
    """A heading wrapped into (-pi, pi] that crosses pi: with u_periodic the interpolant follows
    the unwrapped angle (a straight line: 1e-9), without it it swings through zero."""
    ocp = OCP(dynamics=lambda x, u, t: [u[0]], n_x=1, n_u=1, tf=1.0, x0=[0.0],
              running_cost=lambda x, u, t: (u[0] - (2.5 + 1.5 * t)) ** 2)
    sol = solve(ocp, nodes=8)
    wrapped = (sol.u + math.pi) % (2 * math.pi) - math.pi
    assert np.max(wrapped) > 2.5 and np.min(wrapped) < -2.0        # it does cross pi
    periodic = replace(sol, u=wrapped, u_periodic=(True,))
    t = np.linspace(0.1, 0.9, 9)
    assert np.max(np.abs(periodic.control(t)[0] - (2.5 + 1.5 * t))) < 1e-9
    assert np.max(np.abs(replace(sol, u=wrapped).control(t)[0] - (2.5 + 1.5 * t))) > 1.0


def test_integration_matrix_exact_on_polynomials():
    """integration_matrix integrates a degree m-1 polynomial exactly (1e-13)."""
    tau, _ = lg_nodes(7)
    at = np.array([-1.0, -0.3, 0.4, 1.0])
    p = np.polynomial.Polynomial([0.3, -1.0, 2.0, 0.5, -0.7, 1.1, 0.2])
    exact = p.integ(lbnd=-1.0)(at)
    assert np.max(np.abs(integration_matrix(tau, at) @ p(tau) - exact)) < 1e-13


def test_refine_rule():
    """ph rule: error 1e-3 at n = 10, tol 1e-7: P = ceil(4 / 1) = 4, 14 <= 14 nodes, raised;
    at n = 12 P = 4 would give 16 > 14: split into ceil(16/3) = 6 intervals of 3; an interval
    that meets tol is kept; a non-smooth one is split whatever P."""
    m = Mesh((-1.0, 0.0, 1.0), (10, 12))
    r = mesh.refine(m, (1e-3, 1e-3), 1e-7, 3, 14)
    assert r.nodes == (14,) + (3,) * 6 and r.boundaries[1] == 0.0
    assert mesh.refine(m, (1e-8, 1e-3), 1e-7, 3, 14, smooth=(True, True)).nodes[0] == 10
    assert mesh.refine(m, (1e-3, 1e-8), 1e-7, 3, 14, smooth=(False, True)).nodes == (3,) * 5 + (12,)


@pytest.mark.parametrize("kw", [dict(n_x=0), dict(tf=(2.0, 1.0)), dict(x0=[0.0]), dict(n_path=1),
                                dict(duration=(-1.0, 1.0)), dict(u_periodic=(1,)), dict(x_lb=[1.0, 0.0], x_ub=[0.0, 1.0])])
def test_phase_parameter_errors(kw):
    """Each bad Phase argument raises ParameterError naming Phase.<field> with its value."""
    base = dict(dynamics=_di_p, n_x=2, n_u=1, tf=1.0, running_cost=_u2_p)
    base.update(kw)
    with pytest.raises(ParameterError, match="Phase"):
        Phase(**base)


def test_problem_parameter_errors():
    """Bad Problem arguments: no phases, a link to a missing phase, p bounds crossed, bad mesh_tol."""
    ph = Phase(dynamics=_di_p, n_x=2, n_u=1, tf=1.0, running_cost=_u2_p)
    for kw in (dict(phases=[]), dict(phases=[ph], links=[PhaseLink(0, 3)]), dict(phases=[ph], n_p=1, p_lb=[1.0], p_ub=[0.0])):
        with pytest.raises(ParameterError, match="Problem"):
            Problem(**kw)
    with pytest.raises(ParameterError, match="mesh_tol"):
        solve_problem(Problem([ph]), mesh_tol=2.0)
    with pytest.raises(ParameterError, match="Mesh"):
        Mesh((-1.0, 0.5), (4,))


def test_phase_guess_sets_the_phase_times_and_states():
    """A PhaseGuess (GPOPS-II's time/state/control arrays) guesses the phase times too: on the
    two-phase double integrator, the exact solution as PhaseGuesses (t1 = 0.35, the optimum of
    J = 12 for any split) starts IPOPT there: after one iteration the split is near the
    guessed 0.35 and the constraints hold to 1e-3, where a callable guess starts from the bounds'
    midpoint 0.5 (the flat objective lets IPOPT centre the split later). A guess of other sizes
    is refused with the sizes."""
    p1 = Phase(dynamics=_di_p, n_x=2, n_u=1, t0=0.0, tf=(0.2, 0.8), x0=[0.0, 0.0], running_cost=_u2_p)
    p2 = Phase(dynamics=_di_p, n_x=2, n_u=1, t0=(0.2, 0.8), tf=1.0, xf=[1.0, 0.0], running_cost=_u2_p)
    problem = Problem([p1, p2])

    def exact(t0, tf):
        t = np.linspace(t0, tf, 50)
        return gpm.PhaseGuess(t, np.vstack([3 * t**2 - 2 * t**3, 6 * t - 6 * t**2]), (6 - 12 * t)[None, :])

    guess = [exact(0.0, 0.35), exact(0.35, 1.0)]
    assert abs(solve_problem(problem, nodes=6, guess=guess).objective - 12.0) < 1e-8
    one = gpm.SolverOptions(max_iter=1, fallbacks=False)
    first = solve_problem(problem, nodes=6, guess=guess, options=one, raise_on_failure=False)
    default = solve_problem(problem, nodes=6, guess=lambda t: ([0.0, 0.0], [0.0]), options=one, raise_on_failure=False)
    assert abs(first.phases[0].tf - 0.35) < 0.02 and first.max_violation < 1e-3
    assert abs(default.phases[0].tf - 0.5) < 0.05
    with pytest.raises(ParameterError, match="other state/control sizes"):
        solve_problem(problem, nodes=6, guess=[gpm.PhaseGuess([0.0, 0.35], np.zeros((3, 2))), exact(0.35, 1.0)])
    with pytest.raises(ParameterError, match="rising"):
        gpm.PhaseGuess([0.0, 0.0], np.zeros((2, 2)))


def test_without_fallbacks_one_attempt_is_made():
    """SolverOptions(fallbacks=False): a failed attempt from the given guess is reported as it is,
    with no retry from other guesses (the ladder of a caller that has its own)."""
    ph = Phase(dynamics=_di_p, n_x=2, n_u=1, t0=0.0, tf=1.0, x0=[0.0, 0.0], xf=[1.0, 0.0], running_cost=_u2_p)
    options = gpm.SolverOptions(max_iter=1, fallbacks=False)
    with pytest.raises(NotConverged) as exc:
        solve_problem(Problem([ph]), nodes=6, guess=lambda t: ([0.0, 0.0], [0.0]), options=options)
    assert exc.value.attempts == ("given guess: Maximum_Iterations_Exceeded",)


def _whole_graph_derivatives(tr):
    """The Jacobian of the constraints and the Hessian of the Lagrangian of ``tr``'s NLP, each taken
    of the whole expression at once: the reference for its node-by-node derivatives."""
    nlp = tr._nlp
    w, P, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    return (ca.Function("whole_jacobian", [w, P], [ca.jacobian(g, w)]),
            ca.Function("whole_hessian", [w, P, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), w)[0])]))


def _rich_problem() -> tuple[Problem, list[Mesh]]:
    """Two phases with controls, a static parameter, running and terminal costs, a path
    constraint, events and a link, on meshes of two and three intervals."""
    f = lambda x, u, p, t: [x[1] * ca.cos(x[0]) + p[0] * t, u[0] * x[0] ** 2 - ca.sin(u[1] * x[1])]  # noqa: E731
    run = lambda x, u, p, t: u[0] ** 2 + ca.exp(0.1 * x[1] * u[1]) + p[0] ** 2 * t  # noqa: E731
    a = Phase(dynamics=f, n_x=2, n_u=2, t0=0.0, tf=(0.2, 0.8), x0=[0.1, 0.0], running_cost=run,
              path=lambda x, u, p, t: [x[0] * u[1] + t ** 2, ca.sqrt(1.0 + x[1] ** 2)], n_path=2,
              path_lb=[-5.0, 0.0], path_ub=[5.0, 4.0])
    b = Phase(dynamics=f, n_x=2, n_u=2, t0=(0.2, 0.8), tf=(1.0, 2.0), running_cost=run,
              terminal_cost=lambda x0, xf, t0, tf, p: xf[0] ** 2 * tf + p[0] * x0[1],
              events=lambda x0, xf, t0, tf, p: [xf[0] * xf[1] + p[0], ca.sin(xf[1]) * tf], n_events=2,
              event_lb=[-1.0, -1.0], event_ub=[1.0, 1.0])
    meshes = [Mesh((-1.0, 0.0, 1.0), (3, 4)), Mesh((-1.0, -0.5, 0.2, 1.0), (3, 3, 5))]
    return Problem([a, b], n_p=1, p_lb=[-1.0], p_ub=[1.0], links=[PhaseLink(0, 1)]), meshes


def test_node_derivatives_are_the_whole_graphs():
    """The mesh NLP's Jacobian and Hessian, taken node by node (``MeshTranscription``: one LG
    point's derivatives mapped over the points, summed into place), have the sparsity and the
    values of those taken of the whole expression (to 1e-12 of the largest entry; not a number
    where they are not) at random points, multipliers and parameters: on a two-phase problem with everything a phase can have,
    and on the paper's robot's passive push (the valve-true stage's three phases)."""
    from phr_sim.optimal import valve_stage as vs

    problem, meshes = _rich_problem()
    st = vs._stage(4, params=vs.DEFAULT, inertia="links")
    push = vs._problem(vs._rig(st, params=vs.DEFAULT, passive=("f",)), "gas", 0.3, [0.79], params=vs.DEFAULT)
    rng = np.random.default_rng(7)
    for tr in (transcribe_problem(problem, meshes), transcribe_problem(push, [vs.MESH_LADDER[1]] * 3)):
        jac, hess = _whole_graph_derivatives(tr)
        mine = tr._derivatives
        assert mine["jac_g"].sparsity_out(1) == jac.sparsity_out(0)
        assert mine["hess_lag"].sparsity_out(0) == hess.sparsity_out(0)
        n_P = tr._nlp["p"].numel()
        for _ in range(3):
            w = rng.uniform(0.3, 1.0, tr.n_w)
            P = np.r_[rng.uniform(0.5, 2.0), np.sort(rng.uniform(-1.0, 1.0, n_P - 1))]
            lam_f, lam_g = rng.uniform(0.5, 2.0), rng.uniform(-1.0, 1.0, tr.n_g)
            for a, b in ((mine["jac_g"](w, P)[1], jac(w, P)), (mine["hess_lag"](w, P, lam_f, lam_g), hess(w, P, lam_f, lam_g))):
                a, b = np.array(ca.densify(a)), np.array(ca.densify(b))
                finite = np.isfinite(b)  # a random point may leave the chamber law's domain
                assert np.array_equal(np.isfinite(a), finite) and finite.mean() > 0.99
                assert np.max(np.abs(a - b)[finite]) <= 1e-12 * np.max(np.abs(b[finite]))
