"""Tests of phr_sim.gpm, the Gauss pseudospectral transcription of paper Sec. 5 (eqs. 43-56).

Every test names the number it checks and why that tolerance. IPOPT runs with tol 1e-10, so a
smooth problem whose exact solution the polynomial of eq. (48) can represent (or nearly so)
is checked to about 1e-9; non-smooth problems converge algebraically, not spectrally, and get
tolerances measured from their convergence (see docs/gpm.md).
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from phr_sim.errors import Infeasible, NotConverged, ParameterError
from phr_sim.optimal import gpm as optimal_gpm
from phr_sim.optimal.gpm import OCP, solve, transcribe
from phr_sim.optimal.nodes import differentiation_matrix, lg_nodes


# Problems
# --------------------------------------------------------------------------------------------
def _di(x, u, t):
    return [x[1], u[0]]


def _u2(x, u, t):
    return u[0] ** 2


def _half_u2(x, u, t):
    return 0.5 * u[0] ** 2


def _min_time(x0, xf, t0, tf):
    return tf


def double_integrator(**kw) -> OCP:
    """x'' = u, (0, 0) -> (1, 0) in 1 s, min int u^2: J = 12, u = 6 - 12 t."""
    base = dict(dynamics=_di, n_x=2, n_u=1, t0=0.0, tf=1.0, x0=[0.0, 0.0], xf=[1.0, 0.0],
                running_cost=_u2)
    base.update(kw)
    return OCP(**base)


def _scalar(x, u, t):
    return [u[0]]


def _lq(x, u, t):
    return x[0] ** 2 + u[0] ** 2


RICCATI = OCP(dynamics=_scalar, n_x=1, n_u=1, tf=1.0, x0=[1.0], xf=[None], running_cost=_lq)

PEND_TF, PEND_XF = 2.0, 2.0


def pendulum(k_cost: float = 1.0, k_u: float = 1.0, **kw) -> OCP:
    """x1' = x2, x2' = -sin x1 + u / k_u, (0, 0) -> (2, 0) in 2 s, min k_cost int u^2 / 2."""
    return OCP(dynamics=lambda x, u, t: [x[1], -ca.sin(x[0]) + u[0] / k_u], n_x=2, n_u=1,
               tf=PEND_TF, x0=[0.0, 0.0], xf=[PEND_XF, 0.0],
               running_cost=lambda x, u, t: k_cost * 0.5 * u[0] ** 2, **kw)


PENDULUM = pendulum()


@pytest.fixture(scope="module")
def pendulum_reference():
    """Independent reference: shooting on the necessary conditions (u = -lambda_2), DOP853 at
    rtol 1e-13, with the cost integrated alongside. Returns (J, costate(t) callable)."""
    def rhs(t, y):
        x1, x2, l1, l2, _ = y
        return [x2, -math.sin(x1) - l2, l2 * math.cos(x1), -l1, 0.5 * l2 ** 2]

    def run(l0, dense=False):
        return solve_ivp(rhs, (0.0, PEND_TF), [0.0, 0.0, *l0, 0.0], method="DOP853",
                         rtol=1e-13, atol=1e-13, dense_output=dense)

    l0 = fsolve(lambda l0: run(l0).y[:2, -1] - [PEND_XF, 0.0], [-1.0, -3.0], xtol=1e-14)
    r = run(l0, dense=True)
    assert np.max(np.abs(r.y[:2, -1] - [PEND_XF, 0.0])) < 1e-11
    return float(r.y[4, -1]), (lambda t: r.sol(t)[2:4])


G = 9.81
BRACH_XF, BRACH_YF = 1.0, 0.65


def brachistochrone(**kw) -> OCP:
    """min tf, x' = v sin th, y' = v cos th, v' = g cos th (y down), (0,0,0) -> (1, 0.65, free)."""
    base = dict(dynamics=lambda x, u, t: [x[2] * ca.sin(u[0]), x[2] * ca.cos(u[0]), G * ca.cos(u[0])],
                n_x=3, n_u=1, tf=(0.05, 3.0), x0=[0.0, 0.0, 0.0], xf=[BRACH_XF, BRACH_YF, None],
                u_lb=[-0.5], u_ub=[math.pi], terminal_cost=_min_time)
    base.update(kw)
    return OCP(**base)


def brachistochrone_exact(xf=BRACH_XF, yf=BRACH_YF):
    """Cycloid x = r(phi - sin phi), y = r(1 - cos phi), th = phi/2 = omega t: returns
    (tf, theta_f, v_f). tf = phi_f sqrt(r/g), v_f = sqrt(2 g y_f)."""
    phi = brentq(lambda p: (p - math.sin(p)) / (1 - math.cos(p)) - xf / yf, 1e-3, 2 * math.pi - 1e-3)
    r = yf / (1 - math.cos(phi))
    return phi * math.sqrt(r / G), phi / 2, math.sqrt(2 * G * yf)


# --------------------------------------------------------------------------------------------
# Nodes, weights, differentiation matrix (eqs. 49, 52, 55)
# --------------------------------------------------------------------------------------------
def _barycentric_D(n: int) -> np.ndarray:
    """Independent D from barycentric weights b_j = 1 / prod_{m != j} (tau_j - tau_m):
    D_kj = (b_j / b_k) / (tau_k - tau_j), D_kk = -sum_{j != k} D_kj (rows of LG points only)."""
    tau = np.concatenate(([-1.0], np.polynomial.legendre.leggauss(n)[0]))
    diff = tau[:, None] - tau[None, :]
    np.fill_diagonal(diff, 1.0)
    b = 1.0 / np.prod(diff, axis=1)
    full = (b[None, :] / b[:, None]) / diff
    np.fill_diagonal(full, 0.0)
    np.fill_diagonal(full, -full.sum(axis=1))
    return full[1:, :]


@pytest.mark.parametrize("n", [2, 3, 5, 10, 20, 40])
def test_differentiation_matrix_matches_barycentric(n):
    """Eq. (52) vs barycentric construction: 1e-12 relative to max|D| (~n^2): both are exact
    formulas, differing only by rounding."""
    d, ref = differentiation_matrix(n), _barycentric_D(n)
    assert d.shape == (n, n + 1)
    assert np.max(np.abs(d - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("n", [3, 8, 20])
def test_differentiation_matrix_exact_on_polynomials(n):
    """D applied to a polynomial of degree n on the n+1 nodes gives its derivative at the LG
    points to 1e-11 relative: exact in exact arithmetic, rounding grows like n^2 eps."""
    rng = np.random.default_rng(n)
    p = np.polynomial.Polynomial(rng.normal(size=n + 1))
    tau = np.concatenate(([-1.0], lg_nodes(n)[0]))
    dp = differentiation_matrix(n) @ p(tau)
    exact = p.deriv()(tau[1:])
    assert np.max(np.abs(dp - exact)) <= 1e-11 * max(1.0, np.max(np.abs(exact)))
    # and row sums are zero (derivative of a constant), to 1e-12 * n^2
    assert np.max(np.abs(differentiation_matrix(n).sum(axis=1))) <= 1e-12 * n ** 2


@pytest.mark.parametrize("n", [2, 5, 12, 30])
def test_gauss_weights(n):
    """Weights sum to 2 (to 1e-14: rounding) and integrate degree 2n-1 exactly (1e-12)."""
    tau, w = lg_nodes(n)
    assert abs(w.sum() - 2.0) < 1e-13
    k = 2 * n - 1
    assert abs(w @ tau ** (k - 1) - 2.0 / k) < 1e-12   # k-1 = 2n-2 is even: int = 2/(2n-1)


# --------------------------------------------------------------------------------------------
# 1. Double integrator, analytic state, control, costate
# --------------------------------------------------------------------------------------------
def test_double_integrator_objective_control_costate():
    """J = 12, u = 6 - 12t, lambda_x = -24, lambda_v = 24t - 12 (H = u^2 + lx v + lv u,
    u = -lv/2). The exact solution is a cubic, which eq. (48) represents exactly for n >= 3,
    so everything is checked to 1e-9 (IPOPT tol 1e-10 times the O(10) magnitudes)."""
    sol = solve(double_integrator(), nodes=10)
    tk = sol.costate_times
    assert sol.success and sol.status == "Solve_Succeeded"
    assert abs(sol.objective - 12.0) < 1e-9
    assert np.max(np.abs(sol.u[0] - (6 - 12 * tk))) < 1e-9
    assert np.max(np.abs(sol.costate[0] + 24.0)) < 1e-9
    assert np.max(np.abs(sol.costate[1] - (24 * tk - 12))) < 1e-9
    assert np.allclose(sol.costate_t0, [-24.0, -12.0], atol=1e-9)
    assert np.allclose(sol.costate_tf, [-24.0, 12.0], atol=1e-9)
    assert sol.t.shape == (12,) and sol.x.shape == (2, 12) and sol.u.shape == (1, 10)
    assert np.allclose(sol.x[:, 0], [0, 0]) and np.allclose(sol.x_f, [1, 0], atol=1e-12)
    # x = 3t^2 - 2t^3 between the nodes, via eq. (48)
    t = np.linspace(0, 1, 7)
    assert np.max(np.abs(sol.state(t)[0] - (3 * t ** 2 - 2 * t ** 3))) < 1e-9


# --------------------------------------------------------------------------------------------
# 2. Scalar LQ problem, Riccati solution
# --------------------------------------------------------------------------------------------
def test_scalar_riccati_costate():
    """x' = u, min int x^2 + u^2, x(0) = 1, x(1) free: P' = P^2 - 1, P(1) = 0 -> P = tanh(1-t),
    J = tanh 1, x = cosh(1-t)/cosh 1, lambda = 2 P x = 2 sinh(1-t)/cosh 1, u = -lambda/2.
    The solution is entire, so at n = 12 the truncation error is ~1e-14 and the tolerance
    1e-9 is set by IPOPT's tol."""
    sol = solve(RICCATI, nodes=12)
    tk = sol.costate_times
    assert abs(sol.objective - math.tanh(1.0)) < 1e-9
    assert abs(sol.x_f[0] - 1 / math.cosh(1.0)) < 1e-9
    assert np.max(np.abs(sol.costate[0] - 2 * np.sinh(1 - tk) / math.cosh(1.0))) < 1e-9
    assert np.max(np.abs(sol.u[0] + np.sinh(1 - tk) / math.cosh(1.0))) < 1e-9
    assert abs(sol.costate_t0[0] - 2 * math.tanh(1.0)) < 1e-9     # lambda(0) = 2 P(0) x(0)
    assert abs(sol.costate_tf[0]) < 1e-9                           # free x(1), Phi = 0


def test_prebuilt_transcription_new_x0():
    """Same NLP object, new x0 = c: J = c^2 tanh 1 and lambda scales with c (linear problem),
    to 1e-9 as in the Riccati test; nothing is rebuilt (the solver object is the same)."""
    tr = transcribe(RICCATI, 12)
    solver = tr._solver
    for c in (1.0, -0.5, 3.0, 0.01):
        sol = tr.solve(x0=[c])
        assert abs(sol.objective - c ** 2 * math.tanh(1.0)) < 1e-9 * max(1.0, c ** 2)
        assert abs(sol.costate_t0[0] - 2 * c * math.tanh(1.0)) < 1e-9 * max(1.0, abs(c))
    assert tr._solver is solver


def test_solve_caches_the_transcription():
    """solve() on structurally equal problems builds once: the cache holds one entry for both
    calls, and the second problem's x0 is honoured (J = 4 tanh 1 to 1e-9)."""
    optimal_gpm._CACHE.clear()
    solve(RICCATI, nodes=9)
    sol = solve(OCP(dynamics=_scalar, n_x=1, n_u=1, tf=1.0, x0=[2.0], running_cost=_lq), nodes=9)
    assert len(optimal_gpm._CACHE) == 1
    assert abs(sol.objective - 4 * math.tanh(1.0)) < 1e-9


# --------------------------------------------------------------------------------------------
# 3. State constraint: Bryson-Denham
# --------------------------------------------------------------------------------------------
def test_bryson_denham_state_constraint():
    """x'' = u, (0, 1) -> (0, -1), x <= l = 1/9, min int u^2/2: J = 4/(9l) = 4. The solution
    has a boundary arc (u jumps at t = 3l, 1-3l), so a global polynomial converges only
    algebraically: measured error 2e-5 at n = 40 (1.8e-3 at 20); tolerance 1e-4 relative."""
    l = 1.0 / 9.0
    ocp = OCP(dynamics=_di, n_x=2, n_u=1, tf=1.0, x0=[0.0, 1.0], xf=[0.0, -1.0],
              x_ub=[l, math.inf], running_cost=_half_u2)
    sol = solve(ocp, nodes=40)
    assert abs(sol.objective - 4.0) < 4e-4
    assert np.max(sol.x[0]) <= l + 1e-8        # bound honoured at every node (IPOPT relaxes 1e-8)
    assert np.max(sol.x[0]) > l - 1e-6         # and active


# --------------------------------------------------------------------------------------------
# 4. Free final time
# --------------------------------------------------------------------------------------------
def test_brachistochrone_free_final_time():
    """Smooth free-tf problem: theta(t) is linear, so convergence is spectral; at n = 12 tf and
    v_f match the cycloid to 1e-8, theta and the costates to 1e-7 (measured 2e-15, 1.7e-9,
    2e-11: the floor is IPOPT's tol 1e-10 on a problem with unit-size multipliers).
    Costates: H = -1 (Phi = tf), lambda_x = -sin th_f / v_f, lambda_y = -cos th_f / v_f,
    lambda_v = -sin(th_f - th) / (g sin th_f)."""
    tf, thf, vf = brachistochrone_exact()
    sol = solve(brachistochrone(), nodes=12)
    assert abs(sol.tf - tf) < 1e-8 and abs(sol.objective - tf) < 1e-8
    assert abs(sol.x_f[2] - vf) < 1e-8
    th = sol.u[0]
    assert np.max(np.abs(th - thf * (sol.costate_times / tf))) < 1e-7      # theta = omega t
    assert np.max(np.abs(sol.costate[0] + math.sin(thf) / vf)) < 1e-7
    assert np.max(np.abs(sol.costate[1] + math.cos(thf) / vf)) < 1e-7
    lv = -np.sin(thf - th) / (G * math.sin(thf))
    assert np.max(np.abs(sol.costate[2] - lv)) < 1e-7


def test_minimum_time_double_integrator():
    """|u| <= 1, (0,0) -> (1,0), min tf: tf = 2 (bang-bang, switch at t = 1). The switch makes
    convergence algebraic: measured tf error 9e-4 at n = 30, tolerance 2e-3."""
    ocp = OCP(dynamics=_di, n_x=2, n_u=1, tf=(0.1, 10.0), x0=[0.0, 0.0], xf=[1.0, 0.0],
              u_lb=[-1.0], u_ub=[1.0], terminal_cost=_min_time)
    sol = solve(ocp, nodes=30)
    assert abs(sol.tf - 2.0) < 2e-3
    assert np.max(np.abs(sol.u)) <= 1.0 + 1e-7


def test_time_mapping_with_nonzero_t0():
    """Eq. (45) with t0 != 0: min int (u - t)^2 on [1, 3] gives u = t at the LG times (1e-9, a
    polynomial), and the brachistochrone on [0.5, 0.5 + tf] has the same duration (1e-8)."""
    ocp = OCP(dynamics=_scalar, n_x=1, n_u=1, t0=1.0, tf=3.0, x0=[0.0],
              running_cost=lambda x, u, t: (u[0] - t) ** 2)
    sol = solve(ocp, nodes=6)
    assert np.max(np.abs(sol.u[0] - sol.costate_times)) < 1e-9
    assert abs(sol.x_f[0] - 4.0) < 1e-9                     # int_1^3 t dt
    tf, _, _ = brachistochrone_exact()
    shifted = solve(brachistochrone(t0=0.5, tf=(0.6, 3.5),
                                    terminal_cost=lambda x0, xf, t0, tf: tf - t0), nodes=12)
    assert abs(shifted.tf - 0.5 - tf) < 1e-8 and abs(shifted.objective - tf) < 1e-8


# --------------------------------------------------------------------------------------------
# 5. Nonlinear smooth problem: spectral convergence
# --------------------------------------------------------------------------------------------
def test_pendulum_spectral_convergence(pendulum_reference):
    """Objective and costate error against the shooting reference fall geometrically: at
    n = 5, 10, 15, 20 each error (max of objective and costate error) is below the previous
    one, n = 20 is below 1e-9 (measured 3e-10, the costate) and at least 1e5 times smaller than
    at n = 5 (measured 4e7 times): an algebraic rate would give about 2^p, not 1e5."""
    j_ref, lam_ref = pendulum_reference
    errs = []
    for n in (5, 10, 15, 20):
        sol = solve(PENDULUM, nodes=n)
        e_j = abs(sol.objective - j_ref)
        e_l = np.max(np.abs(sol.costate - lam_ref(sol.costate_times)))
        errs.append(max(e_j, e_l))
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-9 and errs[-1] < 1e-5 * errs[0], errs


def test_tiny_objective(pendulum_reference):
    """Cost scaled by 1e-4 (J ~ 2.4e-4): relative objective error 1e-6 and the same costate
    (scaled), because the cost is normalised by its value at the guess."""
    j_ref, lam_ref = pendulum_reference
    sol = solve(pendulum(k_cost=1e-4), nodes=20)
    assert abs(sol.objective / (1e-4 * j_ref) - 1.0) < 1e-6
    lam = lam_ref(sol.costate_times) * 1e-4
    assert np.max(np.abs(sol.costate - lam)) < 1e-6 * np.max(np.abs(lam))


def test_huge_objective_pressure_units(pendulum_reference):
    """Control in 'Pa' (u / 1e6 drives the pendulum, |u| <= 1e7), J ~ 2.4e12: relative
    objective error 1e-6 with the default scaling derived from the bounds."""
    j_ref, _ = pendulum_reference
    sol = solve(pendulum(k_u=1e6, u_lb=[-1e7], u_ub=[1e7]), nodes=20)
    assert sol.success
    assert abs(sol.objective / (1e12 * j_ref) - 1.0) < 1e-6


# --------------------------------------------------------------------------------------------
# Guesses and warm starts
# --------------------------------------------------------------------------------------------
def test_warm_start_reduces_iterations():
    """Brachistochrone with a moved end point: the cold start (v = 0 guess, a degenerate point
    of the dynamics) takes > 10 iterations (measured 32), a warm start from the previous
    Solution at most half as many (measured 5); both reach the same tf to 1e-9."""
    tr = transcribe(brachistochrone(), 16)
    first = tr.solve()
    cold = tr.solve(xf=[1.05, BRACH_YF, None])
    warm = tr.solve(guess=first, xf=[1.05, BRACH_YF, None])
    assert cold.iterations > 10
    assert warm.iterations <= cold.iterations // 2
    assert abs(warm.tf - cold.tf) < 1e-9
    tf, _, _ = brachistochrone_exact(xf=1.05)
    assert abs(warm.tf - tf) < 1e-8
    # onto other nodes (interpolated guess, no multipliers): also faster than cold
    other = transcribe(brachistochrone(), 20)
    assert other.solve(guess=first).iterations < other.solve().iterations


def test_callable_guess_and_interpolation():
    """A callable guess is used; state(t) at the nodes returns X_k (1e-12), at tf meets X_f
    (eq. 55 makes the polynomial pass X_f: 1e-9); control(t_k) = U_k; control_linear holds the
    end values outside [t_1, t_n]; shapes follow t."""
    sol = solve(double_integrator(), nodes=8,
                guess=lambda t: ([3 * t ** 2 - 2 * t ** 3, 6 * t - 6 * t ** 2], [6 - 12 * t]))
    assert sol.iterations <= 2
    assert np.max(np.abs(sol.state(sol.t[:-1]) - sol.x[:, :-1])) < 1e-12
    assert np.max(np.abs(sol.state(sol.tf) - sol.x_f)) < 1e-9
    assert np.max(np.abs(sol.control(sol.costate_times) - sol.u)) < 1e-12
    assert sol.state(0.3).shape == (2,) and sol.control(np.zeros((3, 4))).shape == (1, 3, 4)
    ul = sol.control_linear([0.0, 1.0])
    assert np.allclose(ul[0], [sol.u[0, 0], sol.u[0, -1]])


# --------------------------------------------------------------------------------------------
# Infeasibility and argument checks
# --------------------------------------------------------------------------------------------
INFEASIBLE = OCP(dynamics=_scalar, n_x=1, n_u=1, tf=1.0, x0=[0.0], xf=[5.0], u_lb=[-1.0],
                 u_ub=[1.0], running_cost=lambda x, u, t: u[0] ** 2)


def test_infeasible_raises_with_status_and_binding():
    """x' = u, |u| <= 1 cannot reach 5 in 1 s: Infeasible with IPOPT's status, the binding
    bound (u at its upper bound everywhere) and the violated terminal constraint, one line."""
    with pytest.raises(Infeasible) as info:
        solve(INFEASIBLE, nodes=10)
    e = info.value
    assert e.status == "Infeasible_Problem_Detected"
    assert "u[0] at u_ub" in e.binding and "all nodes" in e.binding
    assert "terminal x[0]" in e.binding
    assert "\n" not in str(e)
    sol = solve(INFEASIBLE, nodes=10, raise_on_failure=False)
    assert not sol.success and sol.status == e.status


def test_not_converged_is_reported():
    """max_iter = 1 on a nonlinear problem: not a success; raises NotConverged (not Infeasible:
    IPOPT proved nothing) naming every rung of the retry ladder, or returns success False."""
    with pytest.raises(NotConverged) as info:
        solve(PENDULUM, nodes=10, max_iter=1)
    assert info.value.status == "Maximum_Iterations_Exceeded"
    assert not isinstance(info.value, Infeasible)
    assert len(info.value.attempts) == 4 and "integrated guess" in str(info.value)
    assert not solve(PENDULUM, nodes=10, max_iter=1, raise_on_failure=False).success


BAD_ARGS = [
    ("n_x", dict(n_x=0)),
    ("x0", dict(x0=[0.0])),                                # wrong length
    ("xf", dict(xf=[1.0, 0.0, 0.0])),
    ("x_lb", dict(x_lb=[0.0, 1.0], x_ub=[1.0, 0.0])),      # lb > ub
    ("u_lb", dict(u_lb=[2.0], u_ub=[1.0])),
    ("tf", dict(tf=0.0)),                                  # tf <= t0
    ("tf", dict(tf=(1.0, 0.5))),                           # lo > hi
    ("tf", dict(tf=(-1.0, 2.0))),                          # lo <= t0
    ("x0", dict(x0=[float("nan"), 0.0])),
    ("u_ub", dict(u_ub=[float("nan")])),
    ("x0", dict(x0=[2.0, 0.0], x_ub=[1.0, 1.0])),          # outside bounds
    ("x_scale", dict(x_scale=[1.0, 0.0])),
    ("t0", dict(t0=float("inf"))),
    ("dynamics", dict(dynamics=lambda x, u, t: [x[1]])),    # wrong output size
    ("no cost", dict(running_cost=None, terminal_cost=None)),
]


@pytest.mark.parametrize("name,kw", BAD_ARGS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(BAD_ARGS)])
def test_parameter_errors(name, kw):
    """Each bad argument raises ParameterError whose one-line message names the argument
    (``OCP.<name>``) and carries the offending value."""
    with pytest.raises(ParameterError) as info:
        double_integrator(**kw)
    text = str(info.value)
    assert (f"OCP.{name}" in text) or (name == "no cost" and name in text), text
    assert "\n" not in text and (name == "no cost" or "got" in text)


@pytest.mark.parametrize("nodes", [1, 0, 2.5, 1000])
def test_bad_node_count(nodes):
    """nodes must be an integer in [2, 400]."""
    with pytest.raises(ParameterError, match="nodes"):
        transcribe(double_integrator(), nodes)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(a=st.floats(-1, 1), b=st.floats(-1, 1), umax=st.floats(0.1, 5), vmax=st.floats(0.1, 3),
       tf=st.floats(0.3, 3), free_v=st.booleans())
def test_random_problems_solve_or_raise(a, b, umax, vmax, tf, free_v):
    """Random double-integrator transfers with bounds: either a finite solution inside the
    bounds (1e-6 relative, IPOPT's bound relaxation is 1e-8) or Infeasible/NotConverged - never
    NaN, never another exception."""
    ocp = double_integrator(x0=[a, 0.0], xf=[b, None if free_v else 0.0], tf=tf,
                            u_lb=[-umax], u_ub=[umax], x_lb=[-2.0, -vmax], x_ub=[2.0, vmax])
    try:
        sol = solve(ocp, nodes=8)
    except (Infeasible, NotConverged) as e:
        assert isinstance(e.status, str) and e.status
        return
    assert np.all(np.isfinite(sol.x)) and np.all(np.isfinite(sol.u))
    assert math.isfinite(sol.objective) and np.all(np.isfinite(sol.costate))
    assert np.max(np.abs(sol.u)) <= umax * (1 + 1e-6)
    assert np.max(np.abs(sol.x[1])) <= vmax * (1 + 1e-6)
    assert abs(sol.x_f[0] - b) < 1e-6


# --------------------------------------------------------------------------------------------
# Constants: fixed parameters of the callables, NLP inputs
# --------------------------------------------------------------------------------------------
def _scaled_integrator(x, u, t, c):
    return [c[0] * u[0]]


def _effort_c(x, u, t, c):
    return u[0] ** 2


def test_constants_are_nlp_inputs():
    """x' = c u, x: 0 -> 1 in 1 s, min int u^2: u = 1/c, J = 1/c^2 (to 1e-9 relative) for each c,
    with one NLP for all of them (build_count unchanged after the first)."""
    ocp = OCP(dynamics=_scaled_integrator, n_x=1, n_u=1, tf=1.0, x0=[0.0], xf=[1.0], running_cost=_effort_c,
              constants=[1.0])
    solve(ocp, nodes=6)
    builds = optimal_gpm.build_count()
    for c in (0.5, 2.0, 10.0):
        sol = solve(replace(ocp, constants=[c]), nodes=6)
        assert abs(sol.objective - 1.0 / c ** 2) < 1e-9 / c ** 2
    assert optimal_gpm.build_count() == builds
    tr = optimal_gpm.transcription(ocp, 6)
    assert abs(tr.solve(constants=[4.0]).objective - 1.0 / 16.0) < 1e-9
    with pytest.raises(ParameterError, match="constants"):
        tr.solve(constants=[1.0, 2.0])
    with pytest.raises(ParameterError, match="constants"):
        OCP(dynamics=_scaled_integrator, n_x=1, n_u=1, running_cost=_effort_c, constants=[math.nan])


def _drift(x, u, t):
    return [u[0] + t]


def _effort(x, u, t):
    return u[0] ** 2


def test_time_reaches_the_dynamics_on_a_mesh():
    """x' = u + t, x: 0 -> 1 in 1 s, min int u^2: u = 1/2, J = 1/4, on one interval and through
    the mesh path (phase_of maps the phase's (x, u, p, t) onto the OCP's (x, u, t)), to 1e-9."""
    ocp = OCP(dynamics=_drift, n_x=1, n_u=1, tf=1.0, x0=[0.0], xf=[1.0], running_cost=_effort)
    assert abs(solve(ocp, nodes=6).objective - 0.25) < 1e-9
    assert abs(solve(ocp, nodes=6, mesh_tol=1e-8).objective - 0.25) < 1e-9


def test_other_options_keep_a_remeshed_transcriptions_meshes():
    """``with_options`` on a remeshed copy solves on that copy's meshes (the solvers, which read the
    meshes as NLP parameters, are shared per options), and each options' solver is made once."""
    from phr_sim.optimal.gpm import Mesh, Phase, Problem, SolverOptions, transcribe_problem

    ph = Phase(dynamics=lambda x, u, p, t: [x[1], u[0]], n_x=2, n_u=1, tf=1.0, x0=[0.0, 0.0], xf=[1.0, 0.0],
               running_cost=lambda x, u, p, t: u[0] ** 2)
    m1, m2 = [Mesh((-1.0, 0.0, 1.0), (5, 5))], [Mesh((-1.0, 0.5, 1.0), (5, 5))]
    other = SolverOptions(tol=1e-9)
    v1 = transcribe_problem(Problem([ph]), m1, other)
    r = transcribe_problem(Problem([ph]), m2)
    rv = r.with_options(other)
    assert rv.meshes == tuple(m2) and v1.meshes == tuple(m1)
    assert rv._solvers is v1._solvers
