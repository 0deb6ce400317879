"""The Gymnasium environment of the ULTRA Spine.

`UltraSpineEnv` wires config -> geometry -> model -> physics -> actuation -> task; ids are registered
in `ultra_spine_env/__init__.py`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .actuation import Actuation, load_layout
from .config import load_spine_config
from .env_config import EnvConfig, load_env_config
from .errors import ConfigError, InfeasibleStatics
from .geometry import pose_family
from .physics import SpinePhysics
from .rotations import log_map
from .statics import ForwardStatics, InverseStatics

REWARD_TERMS = ("orientation", "position", "effort", "torque", "success")


class UltraSpineEnv(gym.Env):
    """Drive the ULTRA Spine's four spindles so its top vertebra reaches a target pose.

    ## Action
    `Box(-1, 1, (4,), float32)`: spindle speed commands, one per spindle of the layout, in its
    order (`columns`: column_A..D; `bend_twist`: bend_x, bend_y, twist, tension). Entry a_s turns
    spindle s at a_s * motor.max_speed [rad/s] for one control period; the angle is then clipped to
    the spindle's travel (`info["spindle_at_limit"]`). Out-of-range actions are clipped to [-1, 1];
    NaN or infinite entries, or a wrong shape or dtype, raise `ValueError`.

    ## Observation
    A flat float32 vector, base-frame quantities (n = 5 vertebrae: 69 entries, 101 with tensions):

    | slice | content | unit |
    |---|---|---|
    | per moving vertebra i = 1..n-1, 13 entries: | | |
    | [0:3] | centroid position | m |
    | [3:7] | orientation quaternion (w, x, y, z), w >= 0 | - |
    | [7:10] | linear velocity | m/s |
    | [10:13] | angular velocity (vertebra frame) | rad/s |
    | next 4 | spindle angles | rad |
    | next 3 | target (theta_x, theta_y, psi) per gap | rad |
    | next 4 | the target's nominal spindle angles (what `ik_open_loop` commands) | rad |
    | next 3 | tip orientation error, rotation vector from the tip to the target | rad |
    | next 3 | tip position error, target centroid minus tip centroid | m |
    | last n_cables (`observe_tensions`) | cable tensions | N |

    ## Target
    (theta_x, theta_y, psi) [rad per gap] of the paper's pose family, uniform in the config's
    workspace box (psi = 0 for `bend`). Four spindles cannot put the spine exactly in a pose of
    the family, so the target pose is the reachable one of `reachable_pose`: the nominal spine's
    equilibrium at the least-squares spindle angles of the family pose's exact IK rest lengths.
    `info["family_orientation_error"]`/`["family_position_error"]` measure the tip against the
    family pose itself.

    ## Reward
    reward = - w_orientation * e_rot - w_position * e_pos - w_effort * mean(a^2)
             - w_torque * sum_s max(0, |tau_s| - tau_max) + w_success * [success],
    each signed term in `info["reward_<term>"]`; they sum exactly to the reward.

    ## Episode end
    `terminated` when the physics diverges (non-finite state or a MuJoCo instability warning;
    `info["diverged"]`) or a cable's tension exceeds the spine's `tension_limit`
    (`info["overload"]`); truncation by the registered time limit (5 s: 250 steps of 20 ms).

    ## Arguments
    `config`: an env config name (configs/env) or path; any key of it can be overridden by keyword
    (nested dicts merge), e.g. `gym.make("UltraSpine/Bend-v0", randomization={"gear_ratio_error": 0.1})`.
    `render_mode`: None or "rgb_array".

    ## Reset options
    `target`: (theta_x, theta_y[, psi]) [rad per gap] instead of a sampled one; `start`: "neutral"
    (the upright exact equilibrium) or "ik" (a sampled pose's IK rest lengths fitted by spindle
    angles, started at the forward-statics equilibrium of those angles, at rest).

    ## Version history
    v0: first release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, config: str | EnvConfig = "bend", render_mode: str | None = None, **overrides: Any):
        if isinstance(config, EnvConfig):
            if overrides:
                raise ConfigError("pass overrides with a config name, not with an EnvConfig")
            self.config = config
        else:
            self.config = load_env_config(config, **overrides)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        c = self.config
        self.spine_cfg = load_spine_config(c.spine)
        self.physics = SpinePhysics.from_config(self.spine_cfg, c.cable_model)
        self.inverse = InverseStatics(self.spine_cfg, c.cable_model, "exact")
        self.forward = ForwardStatics(self.spine_cfg, c.cable_model)
        try:
            neutral = self.inverse.solve(0.0, 0.0, 0.0)
        except InfeasibleStatics as err:
            raise ConfigError(
                f"spine config {c.spine!r}: no tension set holds the upright spine ({err}); check stiffness, "
                f"mass, q_min, spacing and edge_length",
                key="spine",
            ) from None
        self._neutral_pose = (neutral.R, neutral.p)
        layout = load_layout(c.layout)
        if len(layout.spindles) != 4:
            raise ConfigError(
                f"layout {layout.name} has {len(layout.spindles)} spindles; the env drives 4", key="layout"
            )
        self.actuation = Actuation(
            layout, self.physics.cable_names, self.spine_cfg.n_vertebrae, c.cable_model, neutral.rest_lengths
        )
        self.n_substeps = max(1, int(round(c.control_dt / self.physics.model.opt.timestep)))
        self.dt = self.n_substeps * self.physics.model.opt.timestep
        n_move = self._n_move = self.spine_cfg.n_vertebrae - 1
        if not (np.allclose(self.physics.base_R, np.eye(3)) and np.allclose(self.physics.base_pos, 0.0)):
            raise RuntimeError("the observation assumes the base vertebra upright at the origin")
        self._max_torque = layout.motor.max_torque
        self._obs_size = 13 * n_move + 4 + 3 + 4 + 6 + (self.physics.n_cables if c.observe_tensions else 0)
        self._obs_buffer = np.zeros(self._obs_size)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self._obs_size,), np.float32)
        self._renderer = None
        self._reachable_cache: dict = {}
        self._phi = np.zeros(4)
        self._G_hw = self.actuation.G
        self._target = np.zeros(3)
        self._target_pose = self._family_pose = self._neutral_pose
        self._set_tip_refs()
        self._target_phi = np.zeros(4)
        self._last_obs = np.zeros(self._obs_size, np.float32)
        # Constants of the per-step code, looked up once.
        self._max_speed = layout.motor.max_speed
        self._travel_lo, self._travel_hi = self.actuation.travel[:, 0].copy(), self.actuation.travel[:, 1].copy()
        w = c.reward
        self._weights = (w.orientation, w.position, w.effort, w.torque, w.success)
        self._tension_limit = self.spine_cfg.tension_limit
        self._base_offset = bool(np.any(self.physics.base_pos))
        self._success_rot, self._success_pos = c.success_orientation, c.success_position
        self._observe_tensions = c.observe_tensions
        self._observation_noise = c.randomization.observation_noise
        self._rest0, self._drum = self.actuation.neutral_rest_lengths, self.actuation.X
        self._obs_per = self._obs_buffer[: 13 * n_move].reshape(n_move, 13)
        qpos, qvel = self.physics.free_joint_state()
        d = self.physics.data  # views where the joints' addresses are a run (the data's arrays never move)
        views = np.shares_memory(qpos, d.qpos) and np.shares_memory(qvel, d.qvel)
        self._state_views = (qpos, qvel) if views else None
        self._travel_lo_list, self._travel_hi_list = self._travel_lo.tolist(), self._travel_hi.tolist()

    # --- task ---
    def sample_target(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A target (theta_x, theta_y, psi) [rad per gap], uniform in the workspace box."""
        rng = self.np_random if rng is None else rng
        w = self.config.workspace
        psi_max = w.psi_max if self.config.task == "bend_twist" else 0.0
        theta = rng.uniform(-w.theta_max, w.theta_max, size=2)
        psi = rng.uniform(-psi_max, psi_max) if psi_max > 0 else 0.0
        return np.array([theta[0], theta[1], psi])

    def target_pose(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertebra poses (R, p) of the pose family at `target` (theta_x, theta_y, psi)."""
        s = self.spine_cfg
        return pose_family(s.n_vertebrae, s.spacing, s.edge_length, *target)

    def reachable_pose(self, target: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Spindle angles [rad] and equilibrium poses (R, p) that realise `target` on the nominal spine.

        The pose family pose itself is out of reach of four spindles (one set of gear ratios cannot
        fit every cable: the paper's point), so the pose the tip must reach is where the nominal
        spine settles with the spindles at the least-squares fit of the pose's exact IK rest
        lengths: the paper's design, realised. Reachable by construction; missed by hardware whose
        gear ratios, springs or masses differ from the nominal ones.
        """
        return self._reachable(target)

    def _reachable(self, target, family: tuple[np.ndarray, np.ndarray] | None = None):
        key = tuple(np.round(np.asarray(target, dtype=float), 12))
        cached = self._reachable_cache.get(key)
        if cached is None:
            sol = self.inverse.solve_pose(*(self.target_pose(target) if family is None else family))
            phi = self.actuation.fit_angles(sol.rest_lengths)
            R, p, _ = self.forward.solve(self.actuation.rest_lengths(phi), init=(sol.R, sol.p))
            cached = (phi, (R, p))
            if len(self._reachable_cache) > 4096:
                self._reachable_cache.clear()
            self._reachable_cache[key] = cached
        return cached[0].copy(), cached[1]

    def _set_tip_refs(self) -> None:
        """The top vertebra of the target and family poses, stacked for `_pose_errors`."""
        (Rt, pt), (Rf, pf) = self._target_pose, self._family_pose
        self._tip_refs = (np.stack([Rt[-1], Rf[-1]]), np.stack([pt[-1], pf[-1]]), [pt[-1].tolist(), pf[-1].tolist()])

    def tip_errors(self, reference: tuple[np.ndarray, np.ndarray] | None = None):
        """(orientation error [rad], position error [m], rotation vector [rad], position vector [m])
        of the top vertebra against the target pose (or `reference` poses), base frame."""
        R_tip, p_tip = self.physics.tip_pose()
        return _pose_error(R_tip, p_tip, self._target_pose if reference is None else reference)

    # --- hardware ---
    def _draw_hardware(self) -> None:
        """Sample this episode's hardware (gear ratios, K, damping, masses) from the config's spreads."""
        r = self.config.randomization
        s, ph = self.spine_cfg, self.physics
        rng = self.np_random
        n_c = ph.n_cables
        G = self.actuation.G
        self._G_hw = (
            G * (1.0 + rng.uniform(-r.gear_ratio_error, r.gear_ratio_error, G.shape)) if r.gear_ratio_error else G
        )
        self._stiffness = (
            s.stiffness * (1.0 + rng.uniform(-r.stiffness_spread, r.stiffness_spread, n_c))
            if r.stiffness_spread
            else s.stiffness
        )
        damping = (
            s.damping * (1.0 + rng.uniform(-r.damping_spread, r.damping_spread, n_c)) if r.damping_spread else s.damping
        )
        n_move = s.n_vertebrae - 1
        self._mass_scale = (
            1.0 + rng.uniform(-r.mass_spread, r.mass_spread, n_move) if r.mass_spread else np.ones(n_move)
        )
        ph.set_cable_stiffness(self._stiffness)
        ph.set_cable_damping(damping)
        ph.set_vertebra_masses(self._mass_scale)

    def hardware_rest_lengths(self, phi: np.ndarray) -> np.ndarray:
        """Rest lengths [m] that the simulated hardware (with its gear ratio error) gives at `phi` [rad]."""
        return self.actuation.rest_lengths(phi, self._G_hw)

    # --- gym API ---
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"target", "start"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; expected 'target' and/or 'start'")
        target = options.get("target")
        if target is None:
            self._target = self.sample_target()
        else:
            t = np.asarray(target, dtype=float).ravel()
            if t.shape not in ((2,), (3,)) or not np.all(np.isfinite(t)):
                raise ValueError(f"reset option 'target' must be 2 or 3 finite angles [rad], got {target!r}")
            self._target = np.append(t, 0.0) if t.shape == (2,) else t
        self._family_pose = self.target_pose(self._target)
        self._target_phi, self._target_pose = self._reachable(self._target, self._family_pose)
        self._set_tip_refs()
        start = options.get("start", self.config.start)
        if start not in ("neutral", "ik"):
            raise ValueError(f"reset option 'start' must be 'neutral' or 'ik', got {start!r}")
        start_pose = self.sample_target() if start == "ik" else None
        self._draw_hardware()
        ph = self.physics
        ph.reset(forward=False)  # set_vertebra_poses below runs the forward pass
        if start_pose is None:
            self._phi = np.zeros(4)
            init = self._neutral_pose
        else:
            sol = self.inverse.solve(*start_pose)
            self._phi = self.actuation.fit_angles(sol.rest_lengths)
            init = (sol.R, sol.p)
        rest = self.hardware_rest_lengths(self._phi)
        ph.set_rest_lengths(rest)
        if start_pose is None and not self.config.randomization.hardware_varies:
            R, p = init  # the upright exact equilibrium
        else:
            mass = self.spine_cfg.mass * self._mass_scale
            R, p, _ = self.forward.solve(rest, init=init, stiffness=self._stiffness, mass=mass)
        ph.set_vertebra_poses(R, p)
        self._steps = 0
        k = 13 * self._n_move
        self._obs_buffer[k + 4 : k + 7] = self._target
        self._obs_buffer[k + 7 : k + 11] = self._target_phi
        obs, _, info = self._outcome([0.0] * 4, np.zeros(4, bool))
        return obs, info

    def _check_action(self, action: Any) -> list[float]:
        """The action as 4 floats clipped to [-1, 1]; ValueError for a bad dtype, shape or entry."""
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"action dtype must be a real number type, got {a.dtype}")
        if a.shape != (4,):
            raise ValueError(f"action must have shape (4,), got {a.shape}")
        values = a.tolist()  # exact doubles of the entries
        if not all(map(math.isfinite, values)):
            bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
            raise ValueError(f"action entries {bad} are not finite: {[float(v) for v in values]}")
        return [-1.0 if v < -1.0 else 1.0 if v > 1.0 else float(v) for v in values]

    def step(self, action: Any):
        a = self._check_action(action)
        # Spindle angles: the commanded motion, clipped to the travel (scalar code: four numbers).
        rate = self._max_speed
        dt = self.dt
        phi, at = [], []
        for p, u, lo, hi in zip(self._phi.tolist(), a, self._travel_lo_list, self._travel_hi_list):
            p = p + u * rate * dt
            p = hi if p > hi else lo if p < lo else p
            phi.append(p)
            at.append(p == lo or p == hi)  # the commanded angle reached or passed a travel limit
        self._phi = phi = np.array(phi)
        at_limit = np.array(at)
        ph = self.physics
        ph.set_rest_lengths(self._rest0 - self._drum * (self._G_hw @ phi))  # = hardware_rest_lengths(phi)
        ph.advance(self.n_substeps)  # = step(n_substeps) then forward(), at the cost of the steps alone
        self._steps += 1
        # advance ends with MuJoCo's position and velocity checks: a non-finite (or huge) state has
        # raised an instability warning by now (and MuJoCo has reset the data).
        if ph.has_warning():
            terms = {f"reward_{t}": 0.0 for t in REWARD_TERMS}
            info = {
                "diverged": True,
                "overload": False,
                "is_success": False,
                **terms,
                "tip_orientation_error": float("nan"),
                "tip_position_error": float("nan"),
                "motor_torque": np.zeros(4),
                "spindle_at_limit": at_limit,
                "max_tension": float("nan"),
            }
            return self._last_obs.copy(), 0.0, True, False, info
        obs, reward, info = self._outcome(a, at_limit)
        return obs, reward, info["overload"], False, info

    # --- pieces ---
    def _outcome(self, a: list[float], at_limit: np.ndarray) -> tuple[np.ndarray, float, dict]:
        """Observation, reward and info of the current state after action `a`, reading the physics once."""
        ph = self.physics
        tensions = ph.cable_tensions()
        torque = self._drum * (tensions @ self._G_hw)  # = actuation.spindle_torques(tensions, G_hw)
        (e_rot, e_pos, errors), (f_rot, f_pos, _) = _pose_errors(*ph.tip_pose_view(), self._tip_refs)
        # Reward terms (the class docstring), then the info; sums taken in order, as np.sum does.
        w_rot, w_pos, w_effort, w_torque, w_success = self._weights
        max_torque = self._max_torque
        success = e_rot < self._success_rot and e_pos < self._success_pos
        terms = (
            -w_rot * e_rot,
            -w_pos * e_pos,
            -w_effort * sum([u * u for u in a]) / len(a),
            -w_torque * sum([max(abs(t) - max_torque, 0.0) for t in torque.tolist()]),
            w_success * float(success),
        )
        reward = float(sum(terms))
        max_tension = float(tensions.max())
        info = {
            "reward_orientation": terms[0],
            "reward_position": terms[1],
            "reward_effort": terms[2],
            "reward_torque": terms[3],
            "reward_success": terms[4],
            "tip_orientation_error": e_rot,
            "tip_position_error": e_pos,
            "family_orientation_error": f_rot,
            "family_position_error": f_pos,
            "motor_torque": torque,
            "is_success": success,
            "diverged": False,
            "overload": max_tension > self._tension_limit,
            "max_tension": max_tension,
            "spindle_angles": self._phi.copy(),
            "spindle_at_limit": at_limit,
            "target": self._target.copy(),
        }
        # Observation (the class docstring's layout); the target and its spindle angles were written at reset.
        out, per, k = self._obs_buffer, self._obs_per, 13 * self._n_move
        qpos, qvel = self._state_views or ph.free_joint_state()  # (n-1, 7), (n-1, 6)
        per[:, 0:7] = qpos  # the base is upright at the origin (checked at init)
        per[:, 7:13] = qvel
        if self._base_offset:
            per[:, 0:3] -= ph.base_pos
        if per[:, 3].min() < 0.0:
            per[per[:, 3] < 0.0, 3:7] *= -1.0  # quaternion sign: w >= 0
        out[k : k + 4] = self._phi
        out[k + 11 : k + 17] = errors  # rotation vector, position difference
        if self._observe_tensions:
            out[k + 17 :] = tensions
        noise = self._observation_noise
        if noise:
            obs = (out + self.np_random.normal(0.0, noise, out.shape)).astype(np.float32)
        else:
            obs = out.astype(np.float32)
        self._last_obs = obs
        return obs, reward, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.physics.model, height=480, width=640)
            self._camera = mujoco.MjvCamera()
            self._camera.lookat[:] = (0.0, 0.0, 0.15)
            self._camera.distance, self._camera.azimuth, self._camera.elevation = 0.9, 135.0, -15.0
        self._renderer.update_scene(self.physics.data, camera=self._camera)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def spindle_angles(self) -> np.ndarray:
        """Current spindle angles [rad]."""
        return self._phi.copy()

    @property
    def target(self) -> np.ndarray:
        """The episode's target (theta_x, theta_y, psi) [rad per gap]."""
        return self._target.copy()


def _pose_errors(R_tip: np.ndarray, p_tip: np.ndarray, refs: tuple[np.ndarray, np.ndarray]):
    """`_pose_error` against two top-vertebra references at once, refs = (R (2, 3, 3), p (2, 3), p as lists), in
    scalar code after one matrix product: ((angle, distance, rotation vector + position difference as a
    list of 6), the same for the second reference)."""
    out = []
    px, py, pz = p_tip.tolist()
    for E, (qx, qy, qz) in zip((refs[0] @ R_tip.T).tolist(), refs[2]):
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = E
        dx, dy, dz = qx - px, qy - py, qz - pz
        # rotations.log_map, inline
        angle = math.acos(min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) / 2.0)))
        if angle < 1e-7:
            scale = 0.5
        elif math.pi - angle < 1e-6:
            scale = None
        else:
            scale = angle / (2.0 * math.sin(angle))
        if scale is None:
            rx, ry, rz = log_map(np.array(E)).tolist()
        else:
            rx, ry, rz = (r21 - r12) * scale, (r02 - r20) * scale, (r10 - r01) * scale
        out.append(
            (math.sqrt(rx * rx + ry * ry + rz * rz), math.sqrt(dx * dx + dy * dy + dz * dz), [rx, ry, rz, dx, dy, dz])
        )
    return out


def _pose_error(R_tip: np.ndarray, p_tip: np.ndarray, reference: tuple[np.ndarray, np.ndarray]):
    """Tip errors against the top vertebra of `reference` poses: (angle [rad], distance [m],
    rotation vector tip -> reference in the base frame [rad], position difference [m]).

    The rotation vector of R_tip^T R_ref, expressed in the base frame, equals that of
    R_ref R_tip^T (the error rotation taken in the base frame), which is what is computed here.
    """
    E = reference[0][-1] @ R_tip.T
    rotvec = log_map(E)
    dpos = reference[1][-1] - p_tip
    return math.sqrt(rotvec @ rotvec), math.sqrt(dpos @ dpos), rotvec, dpos
