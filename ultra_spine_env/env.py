"""The Gymnasium environment of the ULTRA Spine: a plant and a task.

`UltraSpineEnv` wires config -> design -> plant -> task; ids are registered in
`ultra_spine_env/__init__.py`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .env_config import EnvConfig, load_env_config
from .errors import ConfigError
from .observation import Entry, ObservationStructure
from .plant import Plant, SpineDesign
from .tasks import StepQuantities, Task, make_task
from .tasks.pose import INTEGRAL_GATE


def plant_observation_entries(design: SpineDesign, tensions: bool) -> tuple[list[Entry], list[Entry]]:
    """The plant's part of the observation: (entries before the task's, entries after it)."""
    n_moving = design.spine_cfg.n_vertebrae - 1
    head = [
        Entry(
            f"vertebra_{i}",
            13,
            "m, -, m/s, rad/s",
            f"vertebra {i}: centroid [0:3], quaternion w x y z with w >= 0 [3:7], linear velocity [7:10], "
            "angular velocity in its own frame [10:13]",
        )
        for i in range(1, n_moving + 1)
    ]
    head.append(Entry("spindle_angles", design.n_spindles, "rad", "spindle angles, layout order"))
    tail = [Entry("cable_tensions", len(design.cable_names), "N", "cable tensions, tendon order")] if tensions else []
    return head, tail


def observation_structure_of(design: SpineDesign, config: EnvConfig, task: Task | None = None) -> ObservationStructure:
    """The observation layout of an env of `config` on `design` (no MuJoCo model is built)."""
    head, tail = plant_observation_entries(design, config.observe_tensions)
    task = make_task(design, config) if task is None else task
    scaled = [Entry("tip_error_scaled", 6, "-", SCALED_ERRORS)] if config.observe_scaled_errors else []
    last = [Entry("last_action", design.n_spindles, "-", LAST_ACTION)] if config.observe_last_action else []
    n_wound = int(np.count_nonzero(design.actuation.G))
    gear = [Entry("gear_ratio_error", n_wound, "-", GEAR_RATIO_ERROR)] if config.observe_gear_ratio_error else []
    return ObservationStructure(head + task.observation_entries() + scaled + last + gear + tail)


SCALED_ERRORS = (
    "tanh(tip rotation error / success_orientation), tanh(tip position error / success_position): the "
    "errors near the target at a scale an observation normaliser keeps (the raw errors' spread is that of "
    "the whole move)"
)


LAST_ACTION = (
    "the last step's action, clipped to [-1, 1] (zeros after a reset): the commands a policy gave, so that it "
    "can tell its own swinging from the spine's"
)


GEAR_RATIO_ERROR = (
    "the episode's relative gear ratio error of each wound drum, G_hw / G - 1 over the coupling matrix's nonzero "
    "entries in row order (privileged: for a critic in training; hardware has no sensor for it)"
)


def gear_ratio_error_of(G_hw: np.ndarray, G: np.ndarray) -> np.ndarray:
    """The relative gear ratio error [-] of each wound drum: G_hw / G - 1 at the nonzero entries of the nominal
    coupling matrix `G` (n_cables, n_spindles), in row order; `G_hw` may have leading batch axes."""
    wound = G != 0
    return G_hw[..., wound] / G[wound] - 1.0


def error_scales(config: EnvConfig) -> np.ndarray:
    """The divisors of `tip_error_scaled`: success_orientation [rad] x 3, success_position [m] x 3."""
    return np.array([config.success_orientation] * 3 + [config.success_position] * 3)


def integral_gate(config: EnvConfig) -> tuple[float, float]:
    """The orientation [rad] and position [m] errors below which `correction_integral` integrates."""
    return INTEGRAL_GATE * config.success_orientation, INTEGRAL_GATE * config.success_position


_DESIGNS: dict[tuple[str, str, str], SpineDesign] = {}


def design_of(config: EnvConfig) -> SpineDesign:
    """The nominal design of `config` (spine, cable model, layout), shared by every caller in this process
    (its statics are deterministic; only its cache of reachable poses fills up)."""
    key = (config.spine, config.cable_model, config.layout)
    design = _DESIGNS.get(key)
    if design is None:
        design = _DESIGNS[key] = SpineDesign(config.spine, config.cable_model, config.layout)
    return design


RESET_OPTIONS = ("target", "start")


def reset_episode(plant: Plant, task: Task, rng: np.random.Generator, options: dict | None, default_start: str) -> None:
    """Start an episode of one spine: its target (sampled from `rng`, or `options["target"]`), its hardware
    and its start state (`options["start"]`, default `default_start`). The single and the vector env both
    reset through here, so a spine's episode is the same in either."""
    options = dict(options or {})
    unknown = set(options) - set(RESET_OPTIONS)
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; expected 'target' and/or 'start'")
    target = options.get("target")
    task.set_target(task.sample_target(rng) if target is None else task.parse_target(target))
    start = options.get("start", default_start)
    if start not in ("neutral", "ik"):
        raise ValueError(f"reset option 'start' must be 'neutral' or 'ik', got {start!r}")
    plant.reset(rng, task.sample_start(rng) if start == "ik" else None)


class UltraSpineEnv(gym.Env):
    """Drive the ULTRA Spine's spindles so its top vertebra reaches a target pose.

    ## Action
    `Box(-1, 1, (n_spindles,), float32)` (4 spindles in both layouts): spindle speed commands, in the
    layout's order (`columns`: column_A..D; `bend_twist`: bend_x, bend_y, twist, tension). Entry a_s
    turns spindle s at a_s * motor.max_speed [rad/s] (a_s^3 * max_speed with `action_curve: cubic`)
    for one control period; the angle is then
    clipped to the spindle's travel (`info["spindle_at_limit"]`). Out-of-range actions are clipped
    to [-1, 1]; NaN or infinite entries, or a wrong shape or dtype, raise `ValueError`.

    ## Observation
    A flat float32 vector, base-frame quantities; `observation_structure` names its entries
    (n = 5 vertebrae, 4 spindles: 75 entries, 107 with tensions):

    | entry | size | content | unit |
    |---|---|---|---|
    | `vertebra_1` .. `vertebra_4` | 13 each | centroid, quaternion (w x y z, w >= 0), linear and | m, -, m/s, |
    | | | angular velocity (the latter in the vertebra's frame) | rad/s |
    | `spindle_angles` | 4 | spindle angles | rad |
    | `target` | 3 | target (theta_x, theta_y, psi) per gap | rad |
    | `target_spindle_angles` | 4 | the target's nominal spindle angles (what `ik_open_loop` commands) | rad |
    | `tip_rotation_error` | 3 | rotation vector from the tip to the target | rad |
    | `tip_position_error` | 3 | target centroid minus tip centroid | m |
    | `tip_error_scaled` | 6 | tanh of the two errors over success_orientation, success_position | - |
    | | | (`observe_scaled_errors`, on in the shipped configs) | |
    | `spindle_correction` | 4 | the tip error mapped to spindle angles: the nominal model's truncated | rad |
    | | | least-squares correction at the target (`SpineDesign.tip_correction_map`, what | |
    | | | `ik_feedback` integrates); set-point tasks, with `observe_spindle_correction` | |
    | `correction_integral` | 4 | the time integral of that correction since the reset, taken while both | rad s |
    | | | tip errors are within 3 success thresholds; set-point tasks, with `observe_correction_integral` | |
    | `last_action` | 4 | the last step's action (zeros after a reset), with `observe_last_action` | - |
    | `gear_ratio_error` | 16 | the episode's relative error of each wound drum's ratio, G_hw / G - 1 (48 | - |
    | | | in `bend_twist`; privileged, for a critic in training; observation_noise lands on it too), | |
    | | | with `observe_gear_ratio_error` | |
    | `cable_tensions` | n_cables | only with `observe_tensions` | N |

    ## Target
    (theta_x, theta_y, psi) [rad per gap] of the paper's pose family, uniform in the config's
    workspace box (psi = 0 for `bend`). Four spindles cannot put the spine exactly in a pose of
    the family, so the target pose is the reachable one of `SpineDesign.reachable_pose`: the
    nominal spine's equilibrium at the least-squares spindle angles of the family pose's exact IK
    rest lengths. `info["family_orientation_error"]`/`["family_position_error"]` measure the tip
    against the family pose itself.

    ## Reward
    The sum of the config's `reward` terms, each weight * term (`ultra_spine_env.tasks.base`):
    `orientation` -e_rot [rad], `position` -e_pos [m], `effort` -mean(a^2) (of the action, not the speed, on
    a cubic `action_curve`), `action_rate`
    -mean((a - a_prev)^2) (a_prev: the last step's action, zeros at an episode's first step), `torque`
    -sum_s max(0, |tau_s| - tau_max) [N m], `success` 1 while successful, `precision`
    exp(-(e_rot / success_orientation + e_pos / success_position)), `precision_worst`
    exp(-max(e_rot / success_orientation, e_pos / success_position)) (these two unused unless a config weights them).
    Each weighted term is in `info["reward_<term>"]`; they sum exactly to the reward. Success:
    e_rot < success_orientation and e_pos < success_position.

    ## Episode end
    `terminated` when the physics diverges (non-finite state or a MuJoCo instability warning;
    `info["diverged"]`) or a cable's tension exceeds the spine's `tension_limit`
    (`info["overload"]`); truncation by the registered time limit (5 s: 250 steps of 20 ms).

    ## Arguments
    `config`: an env config name (shipped with the package: `bend`, `bend_twist`) or a path; any key
    of it can be overridden by keyword (nested dicts merge), e.g.
    `gym.make("UltraSpine/Bend-v0", randomization={"gear_ratio_error": 0.1})`.
    `render_mode`: None or "rgb_array".

    ## Reset options
    `target`: (theta_x, theta_y[, psi]) [rad per gap] instead of a sampled one; `start`: "neutral"
    (the upright exact equilibrium) or "ik" (a sampled pose's IK rest lengths fitted by spindle
    angles, started at the forward-statics equilibrium of those angles, at rest).

    ## Version history
    v0 (package 0.3): the spring-cable law of NTRT (slack cables), the drive's current limit and stall,
    rod contacts, Euler at 2.5 ms; `tip_error_scaled` in the observation (69 -> 75 entries: with the
    raw errors alone, normalised by their spread over whole moves, learning from scratch stalled at
    about 12 mrad). Optional `spindle_correction` entry (`observe_spindle_correction`, off by default:
    75 -> 79 entries), for learning the last milliradians on hardware whose gear ratios are off.
    Optional `last_action` entry (`observe_last_action`, off by default: +4 entries) and `action_rate`
    reward term (unweighted by default), aimed at policies that hunt about the target instead of resting.
    Optional `action_curve: cubic` (default linear): speed a^3 * max_speed, the same top speed with a
    command's small errors shrunk near rest (0.1 -> 0.001 of max_speed).
    Optional `correction_integral` entry (`observe_correction_integral`, off by default: +4 entries): an
    integrator state for policies, since a policy without memory rests wherever its output is zero, off the
    target by however much the hardware's gear ratios are off.
    Optional `precision_worst` reward term (unweighted by default): the precision of the worse tip error in
    threshold units, which, unlike `precision`'s sum, rises along the success test's boundary.
    Optional `gear_ratio_error` entry (`observe_gear_ratio_error`, off by default: +16 entries, 48 in
    `bend_twist`): the episode's drawn hardware, privileged information for an asymmetric critic.
    v0 (package 0.2): first release.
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
        self.design = design_of(c)
        self.plant = Plant(self.design, c.control_dt, c.randomization)
        self.task: Task = make_task(self.design, c)
        self.dt = self.plant.dt
        self.observation_structure = observation_structure_of(self.design, c, self.task)
        n_spindles = self.plant.n_spindles
        self.action_space = spaces.Box(-1.0, 1.0, (n_spindles,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.observation_structure.size,), np.float32)
        self._renderer = None
        self._obs_buffer = np.zeros(self.observation_structure.size)
        self._last_obs = np.zeros(self.observation_structure.size, np.float32)
        # Constants and views of the per-step code, looked up once.
        s = self.observation_structure
        self._max_torque = self.design.layout.motor.max_torque
        self._tension_limit = self.design.spine_cfg.tension_limit
        self._observe_tensions = c.observe_tensions
        self._observation_noise = c.randomization.observation_noise
        n_move = self.plant.n_moving
        first, last = s["vertebra_1"].start, s[f"vertebra_{n_move}"].stop
        self._obs_per = self._obs_buffer[first:last].reshape(n_move, 13)
        self._sl_spindles = s["spindle_angles"]
        self._sl_errors = slice(s["tip_rotation_error"].start, s["tip_position_error"].stop)
        self._sl_tensions = s["cable_tensions"] if c.observe_tensions else None
        self._sl_scaled = s["tip_error_scaled"] if c.observe_scaled_errors else None
        self._sl_correction = s["spindle_correction"] if c.observe_spindle_correction else None
        self._sl_integral = s["correction_integral"] if c.observe_correction_integral else None
        self._integral = np.zeros(n_spindles)  # [rad s] correction_integral's state
        self._gate = integral_gate(c)
        self._sl_last_action = s["last_action"] if c.observe_last_action else None
        self._sl_gear = s["gear_ratio_error"] if c.observe_gear_ratio_error else None
        self._error_scales = error_scales(c)
        self._inv_thresholds = (1.0 / c.success_orientation, 1.0 / c.success_position)
        qpos, qvel = self.plant.vertebra_state()
        d = self.plant.physics.data  # views where the joints' addresses are a run (the data's arrays never move)
        views = np.shares_memory(qpos, d.qpos) and np.shares_memory(qvel, d.qvel)
        self._state_views = (qpos, qvel) if views else None
        self._zero_action = [0.0] * n_spindles
        self._cubic = c.action_curve == "cubic"
        self._last_action = self._zero_action  # the action of the last step (zeros before an episode's first)
        self._steps = 0
        self._tracking = c.is_tracking

    # --- compatibility accessors ---
    @property
    def spine_cfg(self):
        """The spine's config."""
        return self.design.spine_cfg

    @property
    def physics(self):
        """The plant's MuJoCo accessors (`SpinePhysics`)."""
        return self.plant.physics

    @property
    def actuation(self):
        """The nominal actuation (coupling matrix, travel, drum radius)."""
        return self.design.actuation

    def sample_target(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A target (theta_x, theta_y, psi) [rad per gap] of the task's workspace."""
        return self.task.sample_target(self.np_random if rng is None else rng)

    def reachable_pose(self, target: np.ndarray):
        """Spindle angles [rad] and equilibrium poses (R, p) that realise `target` on the nominal spine."""
        return self.design.reachable_pose(np.asarray(target, dtype=float))

    # --- gym API ---
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        reset_episode(self.plant, self.task, self.np_random, options, self.config.start)
        self._steps = 0
        self._last_action = self._zero_action
        self._integral = np.zeros(self.plant.n_spindles)
        self._write_target()
        if self._sl_gear is not None:
            self._obs_buffer[self._sl_gear] = gear_ratio_error_of(self.plant.hardware.G, self.design.actuation.G)
        no = [False] * self.plant.n_spindles
        obs, _, info = self._outcome(self._zero_action, no, no)
        return obs, info

    def _check_action(self, action: Any) -> list[float]:
        """The action as floats clipped to [-1, 1]; ValueError for a bad dtype, shape or entry."""
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"action dtype must be a real number type, got {a.dtype}")
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        values = a.tolist()  # exact doubles of the entries
        if not all(map(math.isfinite, values)):
            bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
            raise ValueError(f"action entries {bad} are not finite: {[float(v) for v in values]}")
        return [-1.0 if v < -1.0 else 1.0 if v > 1.0 else float(v) for v in values]

    def step(self, action: Any):
        a = self._check_action(action)
        at_limit, stalled = self.plant.step([u * u * u for u in a] if self._cubic else a)
        self._steps += 1
        # The plant's advance ends with MuJoCo's position and velocity checks: a non-finite (or huge)
        # state has raised an instability warning by now (and MuJoCo has reset the data).
        if self.plant.diverged():
            info = {
                "diverged": True,
                "overload": False,
                "is_success": False,
                **{k: 0.0 for k in self.task.info_keys},
                "tip_orientation_error": float("nan"),
                "tip_position_error": float("nan"),
                "motor_torque": np.zeros(self.plant.n_spindles),
                "spindle_at_limit": np.array(at_limit),
                "motor_stalled": np.array(stalled),
                "rods_touch": False,
                "max_tension": float("nan"),
            }
            return self._last_obs.copy(), 0.0, True, False, info
        obs, reward, info = self._outcome(a, at_limit, stalled)
        return obs, reward, info["overload"], False, info

    # --- pieces ---
    def _write_target(self) -> None:
        """The task's target entries of the observation (a reference's also its preview)."""
        out, task, s = self._obs_buffer, self.task, self.observation_structure
        out[s["target"]] = task.target
        out[s["target_spindle_angles"]] = task.target_phi
        if self._tracking:
            out[s["preview_spindle_angles"]] = task.preview_phi

    def _outcome(self, a: list[float], at_limit: list[bool], stalled: list[bool]) -> tuple[np.ndarray, float, dict]:
        """Observation, reward and info of the current state after action `a`, reading the plant once."""
        plant, task = self.plant, self.task
        if self._tracking and task.step_index != self._steps:  # the reference moves on
            task.set_step(self._steps)
            self._write_target()
        tensions = plant.cable_tensions()
        torque = plant.motor_torque
        (e_rot, e_pos, errors), (f_rot, f_pos, _) = task.tip_errors(*plant.tip_pose_view())
        # Observation (the class docstring's layout); the target and its spindle angles were written at reset.
        out, per = self._obs_buffer, self._obs_per
        qpos, qvel = self._state_views or plant.vertebra_state()  # (n-1, 7), (n-1, 6)
        per[:, 0:7] = qpos  # the base is upright at the origin (checked by the plant)
        per[:, 7:13] = qvel
        if per[:, 3].min() < 0.0:
            per[per[:, 3] < 0.0, 3:7] *= -1.0  # quaternion sign: w >= 0
        out[self._sl_spindles] = plant.phi
        out[self._sl_errors] = errors  # rotation vector, position difference
        corrected = self._sl_correction is not None or self._sl_integral is not None
        if self._sl_scaled is not None or corrected:
            err = np.asarray(errors)
            if self._sl_scaled is not None:
                out[self._sl_scaled] = np.tanh(err / self._error_scales)
            if corrected:  # the vector env's expressions, for the same bits
                correction = (task.correction_map * err[None, :]).sum(axis=-1)
                if self._sl_correction is not None:
                    out[self._sl_correction] = correction
                if self._sl_integral is not None:
                    if self._steps > 0 and e_rot < self._gate[0] and e_pos < self._gate[1]:
                        self._integral = self._integral + correction * self.dt
                    out[self._sl_integral] = self._integral
        if self._sl_last_action is not None:
            out[self._sl_last_action] = a
        if self._sl_tensions is not None:
            out[self._sl_tensions] = tensions
        # Reward terms (ultra_spine_env.tasks.base), then the info.
        max_torque = self._max_torque
        success = task.is_success(e_rot, e_pos)
        q = StepQuantities(
            action=a,
            effort=sum([u * u for u in a]) / len(a),
            spindle_angles=plant.phi,
            motor_torque=torque,
            torque_excess=sum([max(abs(t) - max_torque, 0.0) for t in torque.tolist()]),
            orientation_error=e_rot,
            position_error=e_pos,
            success=success,
            obs=out,
            orientation_in_thresholds=e_rot * self._inv_thresholds[0],
            position_in_thresholds=e_pos * self._inv_thresholds[1],
            action_change=sum([(u - v) * (u - v) for u, v in zip(a, self._last_action)]) / len(a),
        )
        self._last_action = a
        reward, terms = task.reward(q)
        reward = float(reward)
        max_tension = float(tensions.max())
        info = dict(zip(task.info_keys, terms))
        info.update(
            tip_orientation_error=e_rot,
            tip_position_error=e_pos,
            family_orientation_error=f_rot,
            family_position_error=f_pos,
            motor_torque=torque,
            is_success=success,
            diverged=False,
            overload=max_tension > self._tension_limit,
            max_tension=max_tension,
            spindle_angles=plant.phi.copy(),
            spindle_at_limit=np.array(at_limit),
            motor_stalled=np.array(stalled),
            rods_touch=plant.rods_touch(),
            target=task.target.copy(),
        )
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
        return self.plant.phi.copy()

    @property
    def target(self) -> np.ndarray:
        """The episode's target (theta_x, theta_y, psi) [rad per gap]."""
        return self.task.target.copy()
