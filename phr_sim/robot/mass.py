"""Masses of the legs: the one place a leg's mass and its lumped rigid body are summed (Sec. 7)."""

from __future__ import annotations

import math

import numpy as np

from phr_sim.params import DEFAULT, Params, leg_parts_mass


def leg_mass(*, params: Params = DEFAULT) -> float:
    """The mass of one leg with both its cylinders (kg): what each swinging leg adds to the trunk in
    stance, and a sixth of the legs' share of the machine."""
    return leg_parts_mass(params.thigh, params.shank, params.cylinder)


def machine_mass(*, params: Params = DEFAULT) -> float:
    """The whole machine (kg): the trunk and six legs with their cylinders."""
    return params.trunk.mass_kg + 6 * leg_mass(params=params)


def leg_body(knee: float, *, params: Params):
    """Thigh + shank + shank cylinder as one rigid body with the knee at ``knee``: mass, inertia about
    the hip, centre in the thigh frame, inertia about the foot tip, centre in the leg-unit frame."""
    cyl, pend = params.cylinder, params.shank_pendulum

    def rot(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s], [s, c]])

    kp = np.array([params.thigh.length_m, 0.0])
    pivot = kp + np.array(pend.r2_m)
    pin = kp + rot(knee) @ np.array(pend.r1_m)
    e = (pin - pivot) / np.linalg.norm(pin - pivot)
    parts = [
        (params.thigh.mass_kg, params.thigh.inertia_kg_m2, np.array(params.thigh.com_m)),
        (params.shank.mass_kg, params.shank.inertia_kg_m2, kp + rot(knee) @ np.array(params.shank.com_m)),
        (cyl.tube_mass_kg, cyl.tube_inertia_kg_m2, pivot + cyl.tube_com_m * e),
        (cyl.rod_mass_kg, cyl.rod_inertia_kg_m2, pin - cyl.rod_com_m * e),
    ]
    m = sum(p[0] for p in parts)
    com = sum(p[0] * p[2] for p in parts) / m
    j_hip = sum(p[1] + p[0] * float(p[2] @ p[2]) for p in parts)
    foot = kp + rot(knee) @ np.array([params.shank.length_m, 0.0])
    j_foot = sum(p[1] + p[0] * float((p[2] - foot) @ (p[2] - foot)) for p in parts)
    com_unit = rot(-(math.pi + knee)) @ (com - foot)  # eq. (25): x from the foot along the shank
    return m, j_hip, com, j_foot, com_unit
