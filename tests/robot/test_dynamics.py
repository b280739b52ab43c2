"""Lagrange dynamics (Sec. 4): energy conservation, virtual work, and the notes' force balance."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from phr_sim.errors import ParameterError
from phr_sim.params import Params
from phr_sim.robot import dynamics, kinematics

P = Params()
THIGH_RETRACTED, THIGH_EXTENDED = kinematics.angle_range("thigh")
SHANK_LIFTED, SHANK_STANCE = kinematics.angle_range("shank")

MODELS = {
    "shank swing": (lambda inertia, params=P: dynamics.swing_model("shank", chamber="rod", parent_angle=THIGH_RETRACTED,
                                                                   inertia=inertia, params=params), SHANK_STANCE),
    "thigh swing": (lambda inertia, params=P: dynamics.swing_model("thigh", inertia=inertia, params=params), THIGH_RETRACTED),
    "stance": (lambda inertia, params=P: dynamics.stance_model(inertia=inertia, params=params), THIGH_EXTENDED),
}


@pytest.mark.parametrize("inertia", ["links", "paper"])
@pytest.mark.parametrize("name", list(MODELS))
def test_energy_is_conserved_without_pressure(name, inertia):
    """p = 0, no damping: T + V constant to 1e-8 relative over 1 s (DOP853 at 1e-12)."""
    build, theta0 = MODELS[name]
    model = build(inertia)
    x0 = [theta0, 0.5]
    sol = solve_ivp(lambda t, x: model.rhs(x, 0.0), (0.0, 1.0), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    energy = np.array([float(model.energy(sol.y[:, i])) for i in range(sol.y.shape[1])])
    scale = max(abs(energy[0]), float(model.mass(theta0)) * 0.5**2)
    assert np.max(np.abs(energy - energy[0])) / scale < 1e-8


@pytest.mark.parametrize("name", list(MODELS))
def test_work_of_the_cylinder_equals_energy_gained(name):
    """Constant pressure: the energy change equals F times the cylinder's length change."""
    build, theta0 = MODELS[name]
    model = build("links")
    p = 0.8e6
    sol = solve_ivp(lambda t, x: model.rhs(x, p), (0.0, 0.02), [theta0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12)
    gained = float(model.energy(sol.y[:, -1])) - float(model.energy(sol.y[:, 0]))
    dl = float(model.length(sol.y[0, -1])) - float(model.length(sol.y[0, 0]))
    legs = 3 if name == "stance" else 1
    work = legs * float(dynamics.cylinder_force(p, model.chamber)) * dl
    assert gained == pytest.approx(work, rel=1e-8)


@given(st.floats(THIGH_EXTENDED, THIGH_RETRACTED), st.floats(-1e4, 1e4))
def test_generalised_force_is_virtual_work(theta, force):
    """Q = F dl/dtheta; eq. (40) as printed is the same lever arm with the paper's clockwise sign."""
    model = dynamics.swing_model("thigh", chamber="cap")
    pressure = force / P.cylinder.cap_area_m2
    q = float(model.generalized_force(theta, pressure))
    assert q == pytest.approx(force * float(kinematics.length_gradient("thigh", theta)), rel=1e-12, abs=1e-9)
    assert q == pytest.approx(-float(dynamics.paper_torque("thigh", theta, force)), rel=1e-12, abs=1e-9)


def test_shank_lift_drive_dwarfs_gravity():
    """docs/paper-errata.md: stage 1 has about 16-19 N m of drive at 0.15 MPa against 1-1.5 N m of gravity
    (cap-side area); through the rod-side annulus the drive is 14-17 N m."""
    model = dynamics.swing_model("shank", chamber="rod", parent_angle=THIGH_RETRACTED)
    thetas = np.linspace(SHANK_LIFTED, SHANK_STANCE, 21)
    drive = np.array([-float(model.generalized_force(t, 0.15e6)) for t in thetas])
    gravity = np.array([float(model.gravity(t)) for t in thetas])
    cap = drive * P.cylinder.cap_area_m2 / P.cylinder.rod_area_m2
    assert 15.5 < cap.min() and cap.max() < 19.5
    assert 0.7 < gravity.min() and gravity.max() < 1.6
    assert np.all(drive > 5 * np.abs(gravity))


def test_stance_needs_more_than_the_minimum_pressure():
    """The push starts at the extended stop: at 0.15 MPa three rod chambers cannot lift the body,
    at 0.5 MPa they can (the paper's 0.5 MPa stage 4)."""
    model = dynamics.stance_model()
    gravity = float(model.gravity(THIGH_EXTENDED))
    assert float(model.generalized_force(THIGH_EXTENDED, 0.15e6)) < -gravity
    assert float(model.generalized_force(THIGH_EXTENDED, 0.5e6)) > -gravity


def test_link_and_paper_inertias_are_close():
    """The paper's lumped stage bodies and our links describe the same leg within 25 %."""
    for name in MODELS:
        build, theta0 = MODELS[name]
        links, paper = float(build("links").mass(theta0)), float(build("paper").mass(theta0))
        assert paper == pytest.approx(links, rel=0.25)


def test_chamber_pressures_split_the_net_force():
    cap, rod = dynamics.chamber_pressures(np.array([0.3e6, -0.2e6]))
    force = dynamics.cylinder_force(cap, "cap") + dynamics.cylinder_force(rod, "rod")
    assert force == pytest.approx(dynamics.cylinder_force(np.array([0.3e6, -0.2e6]), "net"), rel=1e-12)


def test_bad_options():
    with pytest.raises(ParameterError, match="chamber"):
        dynamics.swing_model("thigh", chamber="both")
    with pytest.raises(ParameterError, match="inertia"):
        dynamics.stance_model(inertia="guess")
    with pytest.raises(ParameterError, match="stance legs"):
        dynamics.stance_model(legs=0)
    with pytest.raises(ParameterError, match="unknown joint"):
        dynamics.swing_model("hip")


@pytest.mark.parametrize("inertia", ["links", "paper"])
@pytest.mark.parametrize("name", list(MODELS))
def test_dynamics_on_constants_is_the_model(name, inertia):
    """f_c(x, p, constants) = f(x, p) to 1e-14 relative at 20 states and pressures: the NLP's
    form of the model (its numbers an input) is the model; rhs (the buffered call) is f."""
    model = MODELS[name][0](inertia)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, p = rng.uniform([-2.0, -5.0], [0.0, 5.0]), rng.uniform(0.0, 8e5)
        want = np.asarray(model.f(x, p)).ravel()
        assert np.allclose(np.asarray(model.f_c(x, p, model.constants)).ravel(), want, rtol=1e-14, atol=0.0)
        assert np.array_equal(model.rhs(x, p), want)
    assert len(model.constants) == len(model.constant_names) == model.f_c.size1_in(2)


def test_a_parameter_changes_the_constants_not_the_structure():
    """A trunk 5 kg heavier: the stance model keeps its structure and its f_c (the same object);
    of its constants only the trunk's mass (with the carried legs) differs, by 5 kg to 1e-12."""
    heavy = Params(trunk=dataclasses.replace(P.trunk, mass_kg=P.trunk.mass_kg + 5.0))
    a, b = dynamics.stance_model(params=P), dynamics.stance_model(params=heavy)
    assert a.structure == b.structure and a.f_c is b.f_c
    changed = [n for n, u, v in zip(a.constant_names, a.constants, b.constants) if u != v]
    assert changed == ["trunk.mass_kg"]
    i = a.constant_names.index("trunk.mass_kg")
    assert b.constants[i] == pytest.approx(a.constants[i] + 5.0, abs=1e-12)


@pytest.mark.parametrize("name", list(MODELS))
def test_a_model_of_a_known_structure_is_the_model_built_afresh(name, monkeypatch):
    """Shank 3 % longer and trunk 5 kg heavier: the model built on its structure's cached shape
    and one built with no shape cached give bit-equal f, energy, mass, Q, gravity and length."""
    params = Params(shank=dataclasses.replace(P.shank, length_m=1.03 * P.shank.length_m),
                    trunk=dataclasses.replace(P.trunk, mass_kg=P.trunk.mass_kg + 5.0))
    build = MODELS[name][0]
    build("links")
    cached = build("links", params=params)
    monkeypatch.setattr(dynamics, "_SHAPES", {})
    fresh = build("links", params=params)
    assert cached.shape is not fresh.shape and cached.constants == fresh.constants
    rng = np.random.default_rng(2)
    for _ in range(10):
        x, p = rng.uniform([-2.0, -5.0], [0.0, 5.0]), rng.uniform(0.0, 8e5)
        for f, args in (("f", (x, p)), ("energy", (x,)), ("mass", (x[0],)), ("generalized_force", (x[0], p)),
                        ("gravity", (x[0],)), ("length", (x[0],))):
            assert np.array_equal(np.asarray(getattr(cached, f)(*args)), np.asarray(getattr(fresh, f)(*args))), f
