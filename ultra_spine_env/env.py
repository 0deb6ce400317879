"""The Gymnasium environment of the ULTRA Spine: one spine, the N = 1 face of `ultra_spine_env.core.SpineStep`.

Ids are registered in `ultra_spine_env/__init__.py`; the vector env (`ultra_spine_env.vector`) is the N face
of the same step.
"""

from __future__ import annotations

import atexit
import os
import sys
import weakref
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .core import SpineStep
from .env_config import EnvConfig, load_env_config
from .errors import ConfigError, DisplayError


class UltraSpineEnv(gym.Env):
    """Drive the ULTRA Spine's spindles so its top vertebra reaches a target pose.

    ## Action
    `Box(-1, 1, (n_spindles,), float32)` (4 spindles in both layouts): spindle speed commands, in the
    layout's order (`columns`: column_A..D; `bend_twist`: bend_x, bend_y, twist, tension). Entry a_s
    turns spindle s at a_s * motor.max_speed [rad/s] (a_s^3 * max_speed with `action_curve: cubic`)
    for one control period; the angle is then
    clipped to the spindle's travel (`info["spindle_at_limit"]`). Out-of-range actions are clipped
    to [-1, 1]. Any real number dtype is taken (integers and float16/32 are cast to float64); NaN or infinite
    entries, a wrong shape, or a dtype that is not a real number (bool, complex, strings, objects) raise
    `ValueError`.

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
    | `history` | 20 K | the last K control steps, newest first: spindle angles, tip errors (raw and | rad, m, - |
    | | | tanh-scaled), the action taken (before the first step: the reset state, zero actions), | |
    | | | with `observe_history: K` | |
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
    The task decides both (`Task.terminated`, `Task.truncated`): `terminated` when the physics diverges
    (a non-finite or huge state; `info["diverged"]`) or a cable's tension exceeds the spine's `tension_limit`
    (`info["overload"]`); `truncated` at the episode's length, the env config's `episode_duration` (5 s: 250
    steps of 20 ms). `gym.make(id, max_episode_steps=k)` adds Gymnasium's TimeLimit, which can only shorten it.

    ## Arguments
    `config`: an env config name (shipped with the package: `bend`, `bend_twist`) or a path; any key
    of it can be overridden by keyword (nested dicts merge), e.g.
    `gym.make("UltraSpine/Bend-v3", randomization={"gear_ratio_error": 0.1})`.
    `render_mode`: None, "human" (MuJoCo's viewer in a window, updated at every reset and step; needs a
    display, e.g. `xvfb-run` on a server) or "rgb_array" (`render()` returns a 480 x 640 frame of the spine
    with its target pose as a pale blue ghost; headless with `MUJOCO_GL=egl`).

    ## Reset options
    `target`: (theta_x, theta_y[, psi]) [rad per gap] instead of a sampled one; `start`: "neutral"
    (the upright exact equilibrium) or "ik" (a sampled pose's IK rest lengths fitted by spindle
    angles, started at the forward-statics equilibrium of those angles, at rest).

    ## Info
    Every step's info has the same keys (`ultra_spine_env.core.INFO_KEYS`, each with its unit, and
    `reward_<term>` per reward term): the tip's errors against the target and the family pose, motor
    torques, success, divergence, overload, the largest tension, spindle angles, limits and stalls, rod
    contact, the target. A diverged step reports NaN for what it cannot know.

    ## Version history
    v3 (package 0.5): a sensor model in physical units replaces `randomization.observation_noise` (one std on
    every entry alike): `sensors` (vertebra poses from motion capture with noise, latency and a rate, velocities
    from the simulator or estimated from the measured poses, spindle encoders); the observation's derived entries
    (tip errors, corrections, history) from the measurements, success and reward from the true state; `faults`
    presets (`lab`); the episode's length the task's own (`episode_duration`; no TimeLimit registered); the step
    written once for one spine and a batch, pure (docs/architecture.md). With exact sensors (the default) an
    episode is v2's, bit for bit but for last-bit rounding.
    v2 (package 0.4): the drive at every timestep (the current limit checked at each, the rest lengths
    following the spindles within a period); Euler at 4 ms for routed cables (5 timesteps per period);
    `info["over_rating"]`; targets outside the workspace refused.
    v1 (package 0.4): package 0.3's v0, bit for bit, under an id of its own; every info key on every step.
    v0 (package 0.3): the spring-cable law of NTRT (slack cables), the drive's current limit and stall,
    rod contacts, Euler at 2.5 ms; `tip_error_scaled` in the observation (69 -> 75 entries: with the
    raw errors alone, normalised by their spread over whole moves, learning from scratch stalled at
    about 12 mrad); the optional entries `spindle_correction`, `correction_integral`, `last_action` and
    `gear_ratio_error`, the reward terms `action_rate` and `precision_worst`, `action_curve: cubic`.
    v0 (package 0.2): first release.
    docs/versions.md's table says more; tests/test_digests.py pins each version's behaviour.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, config: str | EnvConfig = "bend", render_mode: str | None = None, **overrides: Any):
        if isinstance(config, EnvConfig):
            if overrides:
                raise ConfigError("pass overrides with a config name, not with an EnvConfig")
            self.config = config
        else:
            self.config = load_env_config(config, **overrides)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None, 'human' or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.core = core = SpineStep(self.config, 1, one_env=True)
        self.design, self.plant, self.task = core.design, core.plant, core.task
        self.dt = core.dt
        self.observation_structure = core.structure
        n_spindles = self.design.n_spindles
        self.action_space = spaces.Box(-1.0, 1.0, (n_spindles,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.observation_structure.size,), np.float32)
        self._renderer = None
        self._viewer = None

    # --- accessors ---
    @property
    def spine_cfg(self):
        """The spine's config."""
        return self.design.spine_cfg

    @property
    def physics(self):
        """The spine's MuJoCo accessors (`SpinePhysics`)."""
        return self.plant.physics(0)

    @property
    def actuation(self):
        """The nominal actuation (coupling matrix, travel, drum radius)."""
        return self.design.actuation

    @property
    def hardware(self):
        """This episode's hardware (`Hardware` of one spine: gear ratios, springs, masses)."""
        return self.plant.hardware.spine(0)

    @property
    def spindle_angles(self) -> np.ndarray:
        """Current spindle angles [rad]."""
        return self.plant.phi[0].copy()

    @property
    def steps(self) -> int:
        """Control steps since the episode's reset."""
        return int(self.core.state.steps[0])

    @property
    def target(self) -> np.ndarray:
        """The episode's target (theta_x, theta_y, psi) [rad per gap] (a reference's value now)."""
        return self.task.current([0], self.core.state.steps[[0]])[0][0].copy()

    def sample_target(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A target (theta_x, theta_y, psi) [rad per gap] of the task's workspace."""
        return self.task.sample_target(self.np_random if rng is None else rng)

    def reachable_pose(self, target: np.ndarray):
        """Spindle angles [rad] and equilibrium poses (R, p) that realise `target` on the nominal spine."""
        return self.design.reachable_pose(np.asarray(target, dtype=float))

    # --- gym API ---
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.core.rngs[0] = self.np_random
        obs, info = self.core.reset([0], options)
        if self.render_mode == "human":
            self._show()
        return obs[0], one_env(info)

    def step(self, action: Any):
        r = self.core.step(action)
        if self.render_mode == "human":
            self._show()
        return r.obs[0], r.reward.item(), bool(r.terminated[0]), bool(r.truncated[0]), one_env(r.info)

    def render(self):
        """The frame of `render_mode="rgb_array"` (480 x 640 x 3 uint8); None for the other modes (the viewer of
        "human" shows every step itself)."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = open_renderer(self.physics.model)
            self._camera = framing_camera()
        self._renderer.update_scene(self.physics.data, camera=self._camera)
        add_target_ghost(self._renderer.scene, *self.task.target_pose(0, self.steps), self.design.spine_cfg)
        return self._renderer.render()

    def _show(self) -> None:
        """Open MuJoCo's viewer on the first call (`render_mode="human"`), then show the current state."""
        if self._viewer is None:
            if (
                not os.environ.get("DISPLAY")
                and not os.environ.get("WAYLAND_DISPLAY")
                and sys.platform.startswith("linux")
            ):
                raise DisplayError(
                    "render_mode='human' needs a display (DISPLAY is not set): run on a desktop, or under a virtual "
                    "one (xvfb-run python ...), or use render_mode='rgb_array' with MUJOCO_GL=egl"
                )
            import threading

            import mujoco.viewer

            before = set(threading.enumerate())
            try:
                self._viewer = mujoco.viewer.launch_passive(
                    self.physics.model, self.physics.data, show_left_ui=False, show_right_ui=False
                )
            except Exception as err:  # noqa: BLE001 - GLFW's errors
                raise DisplayError(
                    f"render_mode='human' could not open MuJoCo's viewer: {type(err).__name__}: {err}"
                ) from None
            # The viewer's own thread (a daemon): `close` waits for it, since an interpreter that leaves while it
            # is tearing the window down crashes.
            self._viewer_threads = set(threading.enumerate()) - before
            atexit.register(_close_at_exit, weakref.ref(self))  # before MuJoCo's own exit handler (LIFO)
            framing_camera(self._viewer.cam)
        with self._viewer.lock():
            self._viewer.user_scn.ngeom = 0
            add_target_ghost(self._viewer.user_scn, *self.task.target_pose(0, self.steps), self.design.spine_cfg)
        self._viewer.sync()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            for thread in self._viewer_threads:
                thread.join(timeout=10.0)
            self._viewer = None


def one_env(info: dict[str, Any]) -> dict[str, Any]:
    """A batch of one's info (arrays over one spine) as one env's: Python numbers for the per-spine numbers, (k,)
    arrays for the per-spine vectors."""
    return {k: v.item() if v.ndim == 1 else v[0] for k, v in info.items()}


def _close_at_exit(ref: weakref.ref) -> None:
    env = ref()
    if env is not None:
        env.close()


def open_renderer(model, height: int = 480, width: int = 640):
    """A `mujoco.Renderer` of `model`; DisplayError, saying what to set, where there is no OpenGL context."""
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # noqa: BLE001 - MuJoCo's FatalError and GL's errors alike
        raise DisplayError(
            f"render_mode='rgb_array' found no OpenGL context ({type(err).__name__}: {err}); headless, set "
            "MUJOCO_GL=egl (or osmesa) before importing mujoco, or run with a display"
        ) from None


def framing_camera(camera=None):
    """A free camera (`mujoco.MjvCamera`, or `camera` set so) that frames the spine and its workspace."""
    import mujoco

    cam = mujoco.MjvCamera() if camera is None else camera
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.0, 0.0, 0.15)
    cam.distance, cam.azimuth, cam.elevation = 0.85, 135.0, -15.0
    return cam


#: The target pose's ghost: rods of the moving vertebrae, pale blue and translucent.
GHOST_RGBA = (0.45, 0.7, 1.0, 0.45)


def add_target_ghost(scene, R: np.ndarray, p: np.ndarray, cfg) -> None:
    """Add the moving vertebrae of pose (R (n, 3, 3), p (n, 3) [m]) to a MuJoCo scene as translucent rods."""
    import mujoco

    from .geometry import vertebra_nodes

    nodes = vertebra_nodes(cfg.edge_length)
    width = 0.6 * cfg.rod_radius
    for i in range(1, len(p)):
        for node in nodes:
            if scene.ngeom >= scene.maxgeom:
                return
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(
                g,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                np.zeros(3),
                np.zeros(3),
                np.eye(3).ravel(),
                np.array(GHOST_RGBA, np.float32),
            )
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, p[i], R[i] @ node + p[i])
            scene.ngeom += 1
