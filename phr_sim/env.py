"""A Gymnasium environment of the twin: the free hexapod driven valve by valve (``pip install -e '.[env]'``).

    env = PhrEnv()
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Each :meth:`PhrEnv.step` advances ``control_s`` (default one 100 Hz frame, :data:`FRAME_S`) of
MuJoCo and of the chamber model (:class:`phr_sim.twin.chambers.Pneumatics`).

* **Action**: one valve command per chamber (``action_names``, the twin's actuators): ``0``
  exhausts, ``i >= 1`` connects the chamber to supply level ``levels_Pa[i - 1]``. A valve
  switches only after it has held its command for the valve's minimum action time
  (``params.valve.min_action_time_s``); a request to switch sooner is ignored and reported in
  ``info["held"]``.
* **Observation** (``observation_names``, float32): joint angles (rad) and rates (rad/s) of the
  twelve hinges, the trunk's position (m), quaternion (w, x, y, z), linear velocity (world, m/s)
  and angular velocity (trunk frame, rad/s), the chambers' gauge pressures (Pa) and the floor's
  normal force on each foot (N; 0 in the air).
* **Reward**: the trunk's forward (+x) travel during the step (m). **Terminated** when the
  simulation breaks its constraints (:class:`phr_sim.errors.UnstableSimulation`, in
  ``info["unstable"]``); **truncated** after ``max_time_s``.
* **Reset**: the ``home`` keyframe with the chambers at its pressures; the foot-floor friction
  (the foot's, which wins the contact) and the trunk's mass (its inertia scaled with it) are drawn
  uniformly from ``friction_range`` and ``mass_scale_range`` with the seeded ``np_random``.

Nothing here prints or writes files. Gymnasium is an optional dependency, imported with this module.
"""

from __future__ import annotations

import math

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from phr_sim.errors import ParameterError, UnstableSimulation
from phr_sim.gait.layout import FRAME_S
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics.program import Program
from phr_sim.twin.chambers import Pneumatics
from phr_sim.twin.loop import watchdog
from phr_sim.twin.twin import Twin


def default_levels(*, params: Params = DEFAULT) -> tuple[float, ...]:
    """The supply levels of the optimised gait (:func:`phr_sim.gait.layout.valve_levels`, gauge Pa)."""
    from phr_sim.gait.layout import valve_levels
    from phr_sim.optimal import stages

    return valve_levels([stages.optimise(n, params=params) for n in (1, 2, 3, 4)], params=params)


class PhrEnv(gymnasium.Env):
    """The free hexapod on a floor, one valve command per chamber (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, *, params: Params = DEFAULT, levels_Pa: tuple[float, ...] | None = None,
                 chamber: str = "iso6358", control_s: float = FRAME_S, max_time_s: float = 10.0,
                 friction_range: tuple[float, float] | None = None, mass_scale_range: tuple[float, float] = (0.9, 1.1),
                 render_mode: str | None = None):
        self.params = params
        self.levels_Pa = tuple(float(x) for x in (default_levels(params=params) if levels_Pa is None else levels_Pa))
        if not self.levels_Pa or not all(0.0 < x <= params.valve.p_max_Pa for x in self.levels_Pa):
            raise ParameterError("supply levels out of range", value=self.levels_Pa,
                                 allowed=f"one or more in (0, {params.valve.p_max_Pa:g}] Pa")
        self.twin = Twin(params=params, rig="free", lag=False)
        dt = self.twin.timestep
        self._substeps = round(control_s / dt)
        if self._substeps < 1 or abs(self._substeps * dt - control_s) > 1e-9:
            raise ParameterError("control_s must be a whole number of timesteps", value=control_s, allowed=f"k x {dt:g} s")
        if not (math.isfinite(max_time_s) and max_time_s >= control_s):
            raise ParameterError("max_time_s must be at least one control step", value=max_time_s)
        mu = params.foot.friction
        self.friction_range = (0.8 * mu, 1.2 * mu) if friction_range is None else tuple(friction_range)
        self.mass_scale_range = tuple(mass_scale_range)
        for name, (lo, hi) in (("friction_range", self.friction_range), ("mass_scale_range", self.mass_scale_range)):
            if not 0.0 < lo <= hi:
                raise ParameterError(f"{name} must be 0 < low <= high", value=(lo, hi))
        if render_mode not in (None, "rgb_array"):
            raise ParameterError("unknown render mode", value=render_mode, allowed="rgb_array")
        self.render_mode = render_mode
        self.chamber, self.control_s, self.max_time_s = chamber, float(control_s), float(max_time_s)
        m = self.twin.model
        self._feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in self.twin.legs]
        self._trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._mass0 = float(m.body_mass[self._trunk])
        self._inertia0 = m.body_inertia[self._trunk].copy()
        self.action_names = self.twin.actuators
        self.action_space = spaces.MultiDiscrete(np.full(len(self.action_names), len(self.levels_Pa) + 1))
        self.observation_names = (
            *(f"{j}_angle_rad" for j in self.twin.joints), *(f"{j}_rate_rad_s" for j in self.twin.joints),
            *(f"trunk_{a}_m" for a in "xyz"), *(f"trunk_q{a}" for a in "wxyz"),
            *(f"trunk_v{a}_m_s" for a in "xyz"), *(f"trunk_w{a}_rad_s" for a in "xyz"),
            *(f"{c}_gauge_Pa" for c in self.action_names), *(f"{leg}_contact_N" for leg in self.twin.legs))
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(self.observation_names),), dtype=np.float32)
        self._renderer = None
        self._setup()

    def _setup(self) -> None:
        self.twin.reset("home")
        self.pneumatics = Pneumatics(self.twin, self.chamber)
        self.program = Program()
        self.commands = np.zeros(len(self.action_names), dtype=np.int64)
        self.since = np.full(len(self.action_names), -np.inf)  # when each valve last switched (s)
        self.t = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Back to ``home`` with a new draw of friction and trunk mass; ``info`` names the draw."""
        super().reset(seed=seed)
        m = self.twin.model
        mu = float(self.np_random.uniform(*self.friction_range))
        scale = float(self.np_random.uniform(*self.mass_scale_range))
        m.geom_friction[self._feet, 0] = mu
        m.body_mass[self._trunk] = self._mass0 * scale
        m.body_inertia[self._trunk] = self._inertia0 * scale
        self._setup()
        return self._observation(), {"friction": mu, "trunk_mass_kg": self._mass0 * scale}

    def step(self, action):
        """Apply the valve commands (those a valve may take now), advance ``control_s``."""
        action = np.asarray(action, dtype=np.int64)
        if action.shape != self.commands.shape or not self.action_space.contains(action):
            raise ParameterError("action out of the action space", value=action.tolist(),
                                 allowed=f"{len(self.commands)} integers in 0 to {len(self.levels_Pa)}")
        wanted = action != self.commands
        free = self.t - self.since >= self.params.valve.min_action_time_s - 1e-9
        switch = wanted & free
        for i in np.flatnonzero(switch):
            level = 0.0 if action[i] == 0 else self.levels_Pa[action[i] - 1]
            self.program.hold(self.action_names[i], self.t, level)
            self.commands[i] = action[i]
            self.since[i] = self.t
        x0 = float(self.twin.trunk_pose()[0][0])
        dt = self.twin.timestep
        info = {"held": wanted & ~free, "t_s": 0.0}
        try:
            for _ in range(self._substeps):
                self.pneumatics.step(self.program, self.t, dt)
                self.twin.step()
                self.t += dt
            watchdog(self.twin)
        except UnstableSimulation as exc:
            info.update(t_s=self.t, unstable=str(exc))
            return self._observation(), 0.0, True, False, info
        info["t_s"] = self.t
        reward = float(self.twin.trunk_pose()[0][0]) - x0
        return self._observation(), reward, False, self.t >= self.max_time_s - 1e-9, info

    def _observation(self) -> np.ndarray:
        """The observation vector (see ``observation_names``); NaN cannot occur, :meth:`Twin.step`
        raises on it."""
        tw = self.twin
        d = tw.data
        pos, quat = tw.trunk_pose()
        lin, ang = tw.trunk_velocity()
        contacts = tw.foot_contacts()
        obs = np.concatenate([d.qpos[tw.hinge_qpos], d.qvel[tw.hinge_qvel], pos, quat, lin, ang,
                              self.pneumatics.gauge(), [contacts[leg] for leg in tw.legs]])
        return obs.astype(np.float32)

    def render(self):
        """The current state as an RGB array (``render_mode="rgb_array"``), from the trunk camera."""
        if self.render_mode != "rgb_array":
            return None
        from phr_sim.twin import render

        if self._renderer is None:
            self._renderer = (render.make_renderer(self.twin.model, render.WIDTH, render.HEIGHT, fast=True),
                              render.tracking_camera(self.twin))
        renderer, cam = self._renderer
        return render.render_state(renderer, self.twin, cam, fast=True)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer[0].close()
            self._renderer = None
