"""The MuJoCo twin: compiles :mod:`phr_sim.twin.model`'s model, maps names to indices, applies pressures, reads states.

    twin = Twin()                          # the hexapod on the floor, at the ``home`` keyframe
    twin.set_pressure("lf_thigh_rod", 0.5e6)
    twin.step(100)
    twin.joint_angles()["lf_thigh"]        # rad, the paper's signed angle

Pressures are gauge, in Pa, per actuator ``{leg}_{joint}_{cap|rod}``. With ``lag=True`` the chamber
follows the command with the valve's first-order lag (MuJoCo activation); with ``lag=False`` the
command *is* the chamber pressure, for a valve/chamber model that computes it itself.

Readings are of the current state: after :meth:`Twin.step` the derived quantities are recomputed
on the first read, so positions and the forces that go with them always belong to the same
instant: forces and contacts by one ``mj_forward``, a reading of positions alone (the trunk's
pose, the feet, the pins) by ``mj_kinematics``, a fifteenth of its cost, unless ``mj_forward``
has already run for that state. Neither changes what the next ``mj_step`` computes (it reads the
state alone). Nothing here prints or writes files.
"""

from __future__ import annotations

import copy
import functools

import mujoco
import numpy as np

from phr_sim.errors import ParameterError, UnstableSimulation
from phr_sim.params import Params
from phr_sim.robot import actions
from phr_sim.twin import model as twin_model

_OBJ = mujoco.mjtObj


_W = mujoco.mjtWarning


_WATCHED = tuple(int(w) for w in (_W.mjWARN_BADQPOS, _W.mjWARN_BADQVEL, _W.mjWARN_BADQACC, _W.mjWARN_CNSTRFULL, _W.mjWARN_CONTACTFULL))


_WATCHED_INDEX = np.array(_WATCHED)

#: How many compiled models :func:`_compiled` keeps (a model with the scene's textures is 6 MB).
COMPILED_MODELS = 8


@functools.lru_cache(maxsize=COMPILED_MODELS)
def _compiled(*, params: Params, rig: str, lag: bool, legs: tuple[str, ...] | None,
              options: twin_model.Options) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    """The spec (:func:`twin_model.build` and its scene) and its compiled model, made once for the
    same arguments: compiling the scene's textures is most of a twin's construction (14 of 20 ms).
    Shared by every twin of those arguments; a twin copies the model."""
    spec = twin_model.build(params=params, rig=rig, lag=lag, legs=legs, options=options)
    twin_model.add_scene(spec)
    return spec, spec.compile()


#: How much of the state's derived quantities are current (:attr:`Twin._fresh`): none, the
#: positions of bodies and sites (``mj_kinematics``), everything (``mj_forward``).
_STALE, _POSED, _FORWARD = 0, 1, 2


class Twin:
    """One MuJoCo model and its state.

    The model is the twin's own copy of one compiled once per set of arguments (:func:`_compiled`);
    :attr:`spec`, the spec it was compiled from, is shared by those twins and is not to be modified.

    ``rig="free"``: the hexapod with a free trunk on a floor. ``rig="single_leg"``: the trunk welded
    to the world, hips 1 m up, only ``legs`` (default ``("lf",)``); :meth:`lock` holds a joint, so a
    swing of one joint with its parent held can be compared with the analytic model.
    ``rig="stance"``: ``dynamics.stance_model``'s mechanism, one leg's foot pinned to the world, its
    knee locked on the stance stop, the trunk (one stance leg's share of the tripod's load) on x and
    z slides (``model.build``); ``unlock()`` with no joint also releases that knee.
    """

    def __init__(
        self,
        *, params: Params | None = None,
        rig: str = "free",
        lag: bool = True,
        legs: tuple[str, ...] | None = None,
        options: twin_model.Options | None = None,
    ):
        self.params = Params() if params is None else params
        self.rig = rig
        self.lag = lag
        self.options = twin_model.Options() if options is None else options
        self.spec, model = _compiled(params=self.params, rig=rig, lag=lag,
                                       legs=None if legs is None else tuple(legs), options=self.options)
        self.model = copy.copy(model)  # its own: lock() writes to it
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.legs = tuple(leg for leg in actions.LEGS if mujoco.mj_name2id(m, _OBJ.mjOBJ_BODY, f"{leg}_thigh") >= 0)
        self.joints = tuple(f"{leg}_{j}" for leg in self.legs for j in actions.JOINTS)
        self.actuators = tuple(mujoco.mj_id2name(m, _OBJ.mjOBJ_ACTUATOR, i) for i in range(m.nu))
        self.actuator_index = {name: i for i, name in enumerate(self.actuators)}
        jid = {mujoco.mj_id2name(m, _OBJ.mjOBJ_JOINT, i): i for i in range(m.njnt)}
        self.qpos_adr = {name: int(m.jnt_qposadr[i]) for name, i in jid.items() if name}
        self.qvel_adr = {name: int(m.jnt_dofadr[i]) for name, i in jid.items() if name}
        self.hinge_qpos = np.array([self.qpos_adr[j] for j in self.joints])
        self.hinge_qvel = np.array([self.qvel_adr[j] for j in self.joints])
        self.stroke_qpos = np.array([self.qpos_adr[f"{j}_stroke"] for j in self.joints])
        self.stroke_qvel = np.array([self.qvel_adr[f"{j}_stroke"] for j in self.joints])
        self._base = np.array([mujoco.mj_name2id(m, _OBJ.mjOBJ_SITE, f"{j}_cyl_base") for j in self.joints])
        self._end = np.array([mujoco.mj_name2id(m, _OBJ.mjOBJ_SITE, f"{j}_cyl_end") for j in self.joints])
        self._rod_end = np.array([mujoco.mj_name2id(m, _OBJ.mjOBJ_SITE, f"{j}_rod_end") for j in self.joints])
        self._foot_geom = {leg: mujoco.mj_name2id(m, _OBJ.mjOBJ_GEOM, f"{leg}_foot") for leg in self.legs}
        self._foot_site = {leg: mujoco.mj_name2id(m, _OBJ.mjOBJ_SITE, f"{leg}_foot") for leg in self.legs}
        self._hip_site = {leg: mujoco.mj_name2id(m, _OBJ.mjOBJ_SITE, f"{leg}_hip") for leg in self.legs}
        self._eq = {mujoco.mj_id2name(m, _OBJ.mjOBJ_EQUALITY, i): i for i in range(m.neq)}
        self._trunk = mujoco.mj_name2id(m, _OBJ.mjOBJ_BODY, "trunk")
        self.root_qpos = self.qpos_adr.get("root")
        self.root_qvel = self.qvel_adr.get("root")
        self._slide_v = [self.qvel_adr.get(f"root_{axis}") for axis in "xyz"]  # the stance rig's trunk
        self._p_max = self.params.valve.p_max_Pa
        self._fresh = _STALE
        self.reset()

    # ----- state -----

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def reset(self, keyframe: str | None = "home") -> None:
        """Back to ``keyframe`` (its pose, pressures and chamber states), or to ``qpos0`` with ``None``.

        Joint locks are released.
        """
        m, d = self.model, self.data
        if keyframe is None:
            mujoco.mj_resetData(m, d)
        else:
            kid = mujoco.mj_name2id(m, _OBJ.mjOBJ_KEY, keyframe)
            if kid < 0:
                raise ParameterError("unknown keyframe", value=keyframe, allowed="home")
            mujoco.mj_resetDataKeyframe(m, d, kid)
        d.eq_active[:] = m.eq_active0
        self._fresh = _STALE
        self._warn0 = self._warnings()

    def forward(self, force: bool = False) -> None:
        """Recompute everything derived from the state (``mj_forward``) if it changed through this
        class; ``force=True`` after writing to :attr:`data` directly."""
        if force or self._fresh < _FORWARD:
            mujoco.mj_forward(self.model, self.data)
            self._fresh = _FORWARD

    @property
    def forwarded(self) -> bool:
        """Has ``mj_forward`` run on the current state (through :meth:`forward` or a reading)?"""
        return self._fresh == _FORWARD

    def kinematics(self) -> None:
        """Recompute the positions and orientations of bodies and sites (``mj_kinematics``) if they
        are stale: what the readings of positions alone need."""
        if self._fresh < _POSED:
            mujoco.mj_kinematics(self.model, self.data)
            self._fresh = _POSED

    def step(self, n: int = 1) -> None:
        """Advance ``n`` time steps; :class:`UnstableSimulation` on NaN or a MuJoCo warning.

        MuJoCo answers a bad position, velocity or acceleration by resetting the state, which shows
        as time going backwards; a full constraint or contact buffer shows in its warning counter.
        """
        t0 = self.data.time
        n = int(n)
        mujoco.mj_step(self.model, self.data, nstep=n)
        self.stepped(t0, n)

    def stepped(self, t0: float, n: int) -> None:
        """The state has advanced ``n`` time steps from ``t0`` (by :meth:`step`, or by compiled
        code calling ``mj_step``): derived quantities are stale; :class:`UnstableSimulation` if
        time did not advance by ``n`` steps or MuJoCo warned (see :meth:`step`)."""
        d = self.data
        self._fresh = _STALE
        if abs(d.time - t0 - n * self.model.opt.timestep) > 0.5 * self.model.opt.timestep or self._warnings() != self._warn0:
            raise UnstableSimulation(
                "the MuJoCo simulation went unstable",
                value=f"t = {t0:.4f} s + {n} steps, warnings {self._warning_names() or 'none'}",
                hint="lower the timestep or soften the stops (model.Options)",
            )

    def _warnings(self) -> tuple[int, ...]:
        return tuple(self.data.warning.number[_WATCHED_INDEX].tolist())

    def _warning_names(self) -> list[str]:
        return [mujoco.mjtWarning(i).name for i in range(len(self.data.warning)) if self.data.warning[i].number]

    def run(self, duration: float) -> None:
        """Advance by ``duration`` seconds (rounded to whole steps)."""
        self.step(max(0, round(duration / self.timestep)))

    def trace(self, joint: str, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``duration`` seconds, one step at a time: times (s) and angles (rad) of ``joint``,
        now and after every step."""
        if joint not in self.qpos_adr:
            raise ParameterError("unknown joint", value=joint, allowed="e.g. lf_thigh, lf_shank_stroke")
        adr = self.qpos_adr[joint]
        n = max(0, round(duration / self.timestep))
        t, q = np.empty(n + 1), np.empty(n + 1)
        t[0], q[0] = self.time, self.data.qpos[adr]
        for k in range(1, n + 1):
            self.step()
            t[k], q[k] = self.data.time, self.data.qpos[adr]
        return t, q

    # ----- commands -----

    def set_pressure(self, name_or_dict, pressure_Pa: float | None = None) -> None:
        """Command gauge pressure(s): ``set_pressure("lf_thigh_cap", 3e5)`` or ``set_pressure({...})``.

        A cylinder name (``"lf_thigh"``) with a signed value sets a net pressure: positive on the
        cap side, negative on the rod side (the other chamber vented). Values must lie in
        ``[0, valve.p_max_Pa]`` per chamber.
        """
        items = name_or_dict.items() if isinstance(name_or_dict, dict) else [(name_or_dict, pressure_Pa)]
        ctrl = self.data.ctrl
        for name, p in items:
            if p is None or not np.isfinite(p):
                raise ParameterError("pressure must be a finite number", value=p)
            if name in self.actuator_index:
                pairs = [(name, float(p))]
            elif f"{name}_cap" in self.actuator_index:
                pairs = [(f"{name}_cap", max(float(p), 0.0)), (f"{name}_rod", max(-float(p), 0.0))]
            else:
                raise ParameterError("unknown actuator or cylinder", value=name, allowed="e.g. lf_thigh_cap, lf_thigh")
            for act, value in pairs:
                if not (-1e-9 <= value <= self._p_max * (1 + 1e-12)):
                    raise ParameterError(f"pressure of {act} out of range", value=value, allowed=f"[0, {self._p_max:g}] Pa")
                ctrl[self.actuator_index[act]] = min(max(value, 0.0), self._p_max)
        self._fresh = _STALE

    def pressures(self) -> dict[str, float]:
        """The commanded pressures (``ctrl``), Pa."""
        return {name: float(self.data.ctrl[i]) for name, i in self.actuator_index.items()}

    def chamber_pressures(self) -> dict[str, float]:
        """The chambers' pressures (the lag's activation; the command itself with ``lag=False``), Pa."""
        src = self.data.act if self.lag else self.data.ctrl
        return {name: float(src[i]) for name, i in self.actuator_index.items()}

    def lock(self, joint: str, value: float | None = None) -> None:
        """Hold ``joint`` (``lf_thigh``, ``lf_shank`` or a stroke ``lf_thigh_stroke``) at ``value``.

        The current position when ``value`` is None. A held link joint also holds its cylinder (the
        loop is closed); a held stroke drives its joint kinematically, as a stiff position servo.
        """
        eq = self._eq.get(f"{joint}_lock")
        if eq is None:
            raise ParameterError("no lock for that joint", value=joint, allowed="a link joint or a stroke, e.g. lf_thigh, lf_shank_stroke")
        adr = self.qpos_adr[joint]
        target = float(self.data.qpos[adr]) if value is None else float(value)
        self.model.eq_data[eq, 0] = target - float(self.model.qpos0[adr])
        self.data.eq_active[eq] = 1
        self._fresh = _STALE

    def unlock(self, joint: str | None = None) -> None:
        """Release the lock of ``joint``, or all locks."""
        for name, eq in self._eq.items():
            if name.endswith("_lock") and (joint is None or name == f"{joint}_lock"):
                self.data.eq_active[eq] = 0
        self._fresh = _STALE

    def set_leg(self, leg: str, l_thigh: float, l_shank: float) -> None:
        """Put ``leg`` in the loop-closed pose of cylinder lengths ``l_thigh``, ``l_shank`` (m), at rest."""
        if leg not in self.legs:
            raise ParameterError("leg not in this model", value=leg, allowed=", ".join(self.legs))
        for key, value in twin_model.leg_pose(l_thigh, l_shank, params=self.params).items():
            name = f"{leg}_{key}"
            self.data.qpos[self.qpos_adr[name]] = value
            self.data.qvel[self.qvel_adr[name]] = 0.0
        self._fresh = _STALE

    def set_trunk(self, pos=None, quat=None) -> None:
        """Place the free trunk (world position, quaternion w x y z); its velocity is zeroed."""
        if self.root_qpos is None:
            raise ParameterError("the trunk is welded in this rig", value=self.rig, allowed="rig='free'")
        if pos is not None:
            self.data.qpos[self.root_qpos : self.root_qpos + 3] = pos
        if quat is not None:
            self.data.qpos[self.root_qpos + 3 : self.root_qpos + 7] = np.asarray(quat, float) / np.linalg.norm(quat)
        self.data.qvel[self.root_qvel : self.root_qvel + 6] = 0.0
        self._fresh = _STALE

    # ----- readings -----

    def joint_angles(self) -> dict[str, float]:
        """Thigh and knee angles (rad), the paper's signed angles."""
        q = self.data.qpos[self.hinge_qpos]
        return dict(zip(self.joints, q.tolist()))

    def joint_velocities(self) -> dict[str, float]:
        """Thigh and knee angular rates (rad/s)."""
        return dict(zip(self.joints, self.data.qvel[self.hinge_qvel].tolist()))

    def extensions(self) -> dict[str, float]:
        """Each cylinder's stroke: extension beyond the retracted length (m), the slide's ``qpos``."""
        return dict(zip(self.joints, self.data.qpos[self.stroke_qpos].tolist()))

    def cylinder_lengths(self) -> dict[str, float]:
        """Pin-to-pin lengths |O3 - O2| (m), from the sites on the parent link and the driven link."""
        return dict(zip(self.joints, self._site_distances(self._end, self._base).tolist()))

    def cylinder_velocities(self) -> dict[str, float]:
        """Each cylinder's rate of extension (m/s), the slide's ``qvel``."""
        return dict(zip(self.joints, self.data.qvel[self.stroke_qvel].tolist()))

    def tube_angles(self) -> dict[str, float]:
        """Each cylinder's direction theta2 (rad) in its parent's paper frame, the tube hinge's ``qpos``."""
        return {j: float(self.data.qpos[self.qpos_adr[f"{j}_tube"]]) for j in self.joints}

    def pin_errors(self) -> dict[str, float]:
        """Distance (m) between each rod's end and its pin on the driven link: the loop's violation."""
        return dict(zip(self.joints, self._site_distances(self._end, self._rod_end).tolist()))

    def worst_pin(self) -> tuple[str, float]:
        """The cylinder whose loop is open the most (the first NaN if any) and its :meth:`pin_errors` distance (m)."""
        errors = self._site_distances(self._end, self._rod_end)
        i = int(np.argmax(errors))
        return self.joints[i], float(errors[i])

    def _site_distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distances (m) between the sites ``a`` and ``b`` (index arrays), pair by pair, now."""
        self.kinematics()
        x = self.data.site_xpos
        gap = x[a] - x[b]
        return np.sqrt(np.add.reduce(gap * gap, axis=1))  # np.linalg.norm(gap, axis=1), without its checks

    def actuator_forces(self) -> dict[str, float]:
        """Each chamber's force on its rod along the stroke (N): + extends, - retracts."""
        self.forward()
        return {name: float(self.data.actuator_force[i]) for name, i in self.actuator_index.items()}

    def foot_contacts(self) -> dict[str, float]:
        """The floor's normal force on each foot (N); 0 for a foot in the air."""
        self.forward()
        m, d = self.model, self.data
        out = {leg: 0.0 for leg in self.legs}
        owner = {g: leg for leg, g in self._foot_geom.items()}
        f = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            leg = owner.get(int(c.geom1)) or owner.get(int(c.geom2))
            if leg is not None and c.efc_address >= 0:
                mujoco.mj_contactForce(m, d, i, f)
                out[leg] += float(f[0])
        return out

    def foot_positions(self) -> dict[str, np.ndarray]:
        """World position of each foot tip (the foot sphere's centre), m."""
        self.kinematics()
        return {leg: self.data.site_xpos[s].copy() for leg, s in self._foot_site.items()}

    def hip_positions(self) -> dict[str, np.ndarray]:
        """World position of each hip (the thigh joint), m."""
        self.kinematics()
        return {leg: self.data.site_xpos[s].copy() for leg, s in self._hip_site.items()}

    def trunk_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The trunk's world position (m) and orientation quaternion (w, x, y, z)."""
        self.kinematics()
        return self.data.xpos[self._trunk].copy(), self.data.xquat[self._trunk].copy()

    def trunk_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """The trunk's linear velocity (world frame, m/s) and angular velocity (trunk frame, rad/s)."""
        if self.root_qvel is None:
            lin = [0.0 if adr is None else float(self.data.qvel[adr]) for adr in self._slide_v]
            return np.array(lin), np.zeros(3)
        v = self.data.qvel[self.root_qvel : self.root_qvel + 6]
        return v[:3].copy(), v[3:].copy()

    def energy(self) -> tuple[float, float]:
        """Kinetic and potential energy (J) of the whole model."""
        m, d = self.model, self.data
        self.forward()
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        return float(d.energy[1]), float(d.energy[0])
