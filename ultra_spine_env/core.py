"""The step of N spines, written once: a call takes the actions (and which spines reset) and returns the
observations, rewards, terminations, truncations and infos as arrays; the single env is N = 1 of it, the
vector env N.

One step, in order (`SpineStep.step`):

    actions -> plant.advance (the drive and the physics: a PlantReading)
            -> StepQuantities (the reading, the task's errors against its targets, the action, the episode's
               state before the step: values only)
            -> carried entries' next values (Carry.advance: pure) -> observation entries, reward terms,
               termination, truncation (the task's), infos, divergence
            -> _after_step: the one place the episode's state changes (steps, last action, last observation,
               the carried entries' memory)
            -> resets of the spines asked for (NEXT_STEP autoresets), which write their rows of that state.

`SpineStep` also wires config -> design -> plant -> task (`design_of`, `make_task`), over the array namespace
`xp` (`ultra_spine_env.arrays`): numpy on the C engine (backend "mujoco", `plant.MujocoPlant`), torch on a
device for MuJoCo Warp ("warp", `warp_plant.WarpPlant`), both behind `plant.Plant`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .arrays import NUMPY, namespace
from .design import SpineDesign
from .entries import gear_ratio_error_of, observation_entries
from .env_config import EnvConfig
from .info import INFO_KEYS, info_keys_markdown, on_divergence, per_spine, step_infos
from .observation import ObservationStructure
from .plant import MujocoPlant, Plant, PlantReading
from .quantities import StepQuantities
from .sensors import SensorModel, measured_view
from .tasks import PoseTask, task_class

__all__ = [
    "INFO_KEYS",
    "RESET_OPTIONS",
    "EpisodeState",
    "SpineStep",
    "StepResult",
    "check_actions",
    "design_of",
    "gear_ratio_error_of",
    "info_keys_markdown",
    "make_task",
    "observation_structure_of",
]

#: Reset options of `SpineStep.reset`.
RESET_OPTIONS = ("target", "start")

_DESIGNS: dict[tuple[str, str, str], SpineDesign] = {}


def design_of(config: EnvConfig) -> SpineDesign:
    """The nominal design of `config` (spine, cable model, layout), shared by every caller in this process
    (its statics are deterministic; only its cache of reachable poses fills up)."""
    key = (config.spine, config.cable_model, config.layout)
    design = _DESIGNS.get(key)
    if design is None:
        design = _DESIGNS[key] = SpineDesign(config.spine, config.cable_model, config.layout)
    return design


def make_task(
    design: SpineDesign, config: EnvConfig, n_spines: int = 1, xp: Any = NUMPY, episode_steps: int | None = -1
) -> PoseTask:
    """The task named by `config.task` (`tasks.TASKS`), on `design`, for `n_spines` spines, its per-spine state in
    the array namespace `xp`; its episodes `episode_steps` control steps long (-1: the config's
    episode_duration; None: no end)."""
    from .errors import ConfigError

    cls = task_class(config.task)
    w = config.workspace
    length = int(round(config.episode_duration / config.control_dt))
    common = {
        "design": design,
        "name": config.task,
        "theta_max": w.theta_max,
        "psi_max": w.psi_max,
        "success_orientation": config.success_orientation,
        "success_position": config.success_position,
        "weights": config.reward,
        "n_spines": n_spines,
        "episode_steps": length if episode_steps == -1 else episode_steps,
        "xp": xp,
    }
    if not cls.tracks:
        return cls(
            **common,
            spindle_correction=config.observe_spindle_correction,
            correction_integral=config.observe_correction_integral,
        )
    for key in ("observe_spindle_correction", "observe_correction_integral"):
        if getattr(config, key):
            raise ConfigError(f"{key} is for the set-point tasks (bend, bend_twist), not a tracking task", key=key)
    return cls(**common, control_dt=config.control_dt, steps=length, reference=config.track)


def observation_structure_of(
    design: SpineDesign, config: EnvConfig, task: PoseTask | None = None
) -> ObservationStructure:
    """The observation layout of an env of `config` on `design` (no MuJoCo model is built)."""
    return ObservationStructure(
        observation_entries(design, config, make_task(design, config) if task is None else task)
    )


def check_actions(actions: Any, shape: tuple[int, ...], xp: Any = NUMPY) -> Any:
    """The one check of the actions a face is given: `actions` (one env's (n_spindles,), or (N, n_spindles)) of any
    real number dtype as float64 of `shape`, clipped to [-1, 1] (a tensor on the step's device for the warp
    backend). ValueError for a dtype that is not a real number (bool, complex, strings, objects), another shape,
    or a NaN or infinite entry, naming it."""
    if not xp.is_numpy:
        return _check_tensor_actions(actions, shape, xp)
    a = np.asanyarray(actions)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"action dtype must be a real number type (float or int, cast to float64), got {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if np.count_nonzero(np.isfinite(a)) != a.size:
        raise ValueError(_not_finite(a.astype(np.float64)))
    return np.fmin(np.fmax(a, _LOW), _HIGH)  # float64 (numpy's own scalars promote); finite, so fmin is min


#: The action's bounds, as float64 scalars of numpy's (a Python float would keep a float32 action float32).
_LOW, _HIGH = np.float64(-1.0), np.float64(1.0)


def _not_finite(a: np.ndarray) -> str:
    """The message for an action `a` (one env's, or a batch's) with a NaN or infinite entry."""
    bad = np.argwhere(~np.isfinite(a))
    if a.ndim == 1:
        return f"action entries {bad[:, 0].tolist()} are not finite: {a.tolist()}"
    i, j = bad[0]
    return f"action of env {i}, entry {j} is not finite: {a[i, j]!r} (env {i}: {a[i].tolist()})"


def _check_tensor_actions(actions: Any, shape: tuple[int, ...], xp: Any) -> Any:
    """`check_actions` for the warp backend: a tensor (on any device) or an array, as float64 on the device."""
    torch = xp.torch
    a = actions if isinstance(actions, torch.Tensor) else torch.as_tensor(np.asanyarray(actions))
    if a.dtype == torch.bool or a.is_complex():
        raise ValueError(f"action dtype must be a real number type, got {a.dtype}")
    if tuple(a.shape) != shape:
        raise ValueError(f"action must have shape {shape}, got {tuple(a.shape)}")
    a = a.to(device=xp.device, dtype=torch.float64)
    if not bool(torch.isfinite(a).all()):
        raise ValueError(_not_finite(a.cpu().numpy()))
    return a.clamp(-1.0, 1.0)


@dataclass
class EpisodeState:
    """What carries over from one step to the next, per spine (leading axis N): changed only after a step
    (`SpineStep._after_step`) and at a reset (`SpineStep.reset`), never while an observation is read.

    Attributes:
        steps: control steps since each spine's reset (N,).
        last_action: each spine's last action (N, n_spindles), zeros after a reset.
        last_obs: each spine's last observation (N, size) float32 (what a diverged step returns again).
        memory: each carried entry's value (`observation.Carry`), by entry name, (N, ...).
        sensors: the sensors' memory (`sensors.SensorModel`: the last control steps' states, the newest samples and
            their noise, the velocity estimate), by name, (N, ...); empty where the sensors are exact.
    """

    steps: Any
    last_action: Any
    last_obs: Any
    memory: dict[str, Any]
    sensors: dict[str, Any] = field(default_factory=dict)


@dataclass
class StepResult:
    """What a step gives back, arrays over the N spines: observations (N, size) float32, rewards (N,) float64,
    terminations and truncations (N,) bool, infos (each key (N, ...))."""

    obs: Any
    reward: Any
    terminated: Any
    truncated: Any
    info: dict[str, Any]


def _set_rows(memory: dict[str, Any], values: dict[str, Any], ix: Any, n: int, xp: Any = NUMPY) -> None:
    """Write the rows `ix` of each array of `memory` from `values` (arrays over those rows), making an array (n, ...)
    where `memory` has none of that name yet."""
    for name, value in values.items():
        target = memory.get(name)
        if target is None:
            target = memory[name] = xp.zeros((n, *value.shape[1:]), dtype=value.dtype)
        target[ix] = value


class SpineStep:
    """N spines of one env config and everything a step computes for them (module docstring).

    Args:
        config: the env config.
        n_spines: N.
        threads: MuJoCo models the spines are split over, one thread each (the mujoco backend).
        backend: "mujoco" (the C engine: `plant.MujocoPlant`, numpy) or "warp" (MuJoCo Warp:
            `warp_plant.WarpPlant`, the step's arrays torch tensors on `device`; needs the warp extra).
        device: the warp backend's device ("cpu", "cuda", "cuda:1", ...; default "cpu").
        episode_steps: the episodes' length in control steps (-1: the config's episode_duration; None: no end).
        one_env: the step of one env (N = 1), whose actions are (n_spindles,) (else (N, n_spindles)).
        backend_options: the warp backend's `WarpPlant` options (nconmax, njmax, graph).

    Attributes:
        design, plant, task: the nominal spine, the N spines' hardware and physics (`plant.Plant`), their task.
        structure: the observation's layout (`ObservationStructure`, entries with their values).
        state: the episodes' state (`EpisodeState`).
        rngs: each spine's generator (hardware draws, targets, observation noise; the env faces set them).
        xp: the array namespace of the step (`ultra_spine_env.arrays`: numpy, or torch on the device).
    """

    def __init__(
        self,
        config: EnvConfig,
        n_spines: int = 1,
        threads: int = 1,
        backend: str = "mujoco",
        device: str | None = None,
        episode_steps: int | None = -1,
        one_env: bool = False,
        **backend_options: Any,
    ):
        self.config = c = config
        self.n = N = n_spines
        self.design = d = design_of(c)
        if backend == "mujoco":
            if device is not None or backend_options:
                raise ValueError(
                    f"backend 'mujoco' takes no device or warp options, got device={device!r} and "
                    f"{sorted(backend_options)}; use backend='warp'"
                )
            self.xp = xp = NUMPY
            self.plant: Plant = MujocoPlant(d, c, N, threads)
        elif backend == "warp":
            from .warp_plant import WarpPlant

            self.xp = xp = namespace("torch", device or "cpu")
            self.plant = WarpPlant(d, c, N, str(xp.device), xp, **backend_options)
        else:
            raise ValueError(f"backend must be 'mujoco' or 'warp', got {backend!r}")
        self.backend = backend
        #: The shape of the actions `step` takes (its face's: one env's (n_spindles,), a vector env's (N, n_spindles)).
        self.action_shape = (d.n_spindles,) if one_env else (N, d.n_spindles)
        self.task = make_task(d, c, N, xp, episode_steps)
        self.structure = ObservationStructure(observation_entries(d, c, self.task, xp))
        self.dt = self.plant.dt
        size, s = self.structure.size, d.n_spindles
        self.rngs: list[np.random.Generator | None] = [None] * N
        self._per_step, self._per_episode, self._carried = [], [], []  # (slice, value) / entries that carry
        entries = self.structure.entries
        for k, e in enumerate(entries):
            if e.carry is not None:
                self._carried.append(e)
            if e.value is not None:
                sl = slice(self.structure[e.name].start, self.structure[entries[k + e.span - 1].name].stop)
                (self._per_episode if e.per_episode else self._per_step).append((sl, e.value))
        self.state = EpisodeState(xp.zeros(N, dtype=xp.int64), xp.zeros((N, s)), xp.zeros((N, size), xp.float32), {})
        # The observation before noise (float64): the per-episode entries' values stay here from a reset.
        self._work = xp.zeros((N, size))
        task = self.task
        zero_d = xp.asarray  # numbers as 0-d arrays: an operation with one is quicker than with a float
        self._constants = {
            "xp": xp,
            "dt": self.dt,
            "tension_limit": zero_d(d.spine_cfg.tension_limit),
            "spring_ratings": xp.asarray(d.spine_cfg.spring_rating_of(d.inverse.geometry.cables)),  # [N] per cable
            "max_torque": zero_d(d.layout.motor.max_torque),
            "zero": zero_d(0.0),
            "inverse_thresholds": (zero_d(1.0 / task.success_orientation), zero_d(1.0 / task.success_position)),
            "success_orientation": task.success_orientation,
            "success_position": task.success_position,
            "error_scales": task.error_scales,
            "spindle_mean": xp.asarray(np.full(s, 1.0 / s)),  # a mean over the spindles as one product
        }
        #: The sensors (`sensors.SensorModel`), or None where they measure the true state exactly.
        self.sensors = None if c.sensors.exact else SensorModel(c.sensors, self.dt, d.spine_cfg.n_vertebrae - 1, s)
        if self.sensors is not None and not xp.is_numpy:
            raise ValueError(
                "backend='warp' has no sensor model (sensors: noise, latency, rate, a velocity estimator); use the "
                "default exact sensors, or backend='mujoco'"
            )

    def index_of(self, idx):
        """Host indices of spines as an index of the step's arrays."""
        return idx if self.xp.is_numpy else self.xp.asarray(idx)

    # --- what a step or a reset computes ---
    def _quantities(self, reading: PlantReading, last_action: Any, steps: Any, rows=None):
        """The `StepQuantities` of the spines `rows` (None: all; an index of the step's arrays) from their plant
        reading (the action taken among it), last action and control steps since their reset (this one
        included)."""
        hw_G = self.plant.hardware.G
        return StepQuantities(
            self._constants,
            n=len(steps),
            last_action=last_action,
            steps=steps,
            hardware_G=hw_G if rows is None else hw_G[rows],
            **reading.fields(),
            **self.task.quantities(*reading.tip_pose, steps, rows),
        )

    def _seen(self, q: StepQuantities, sensors: dict | None, host_rows: Sequence[int], skip: Any, rows=None):
        """(the step as the controller sees it, the sensors' memory after it): `q` itself where the sensors are exact,
        else its measured view (`sensors.measured_view`) from the sensors' memory `sensors` before the step, the
        new samples' noise drawn from the generators of the spines `host_rows` (none for the host mask `skip`)."""
        if self.sensors is None:
            return q, None
        rngs = [self.rngs[i] for i in host_rows]
        measured, after = self.sensors.measure(q, sensors, rngs, skip)
        return measured_view(q, measured, self.task, self._constants, rows), after

    def _outcome(self, q: StepQuantities, m: StepQuantities, work: Any, last_obs: Any):
        """(observations (n, size) float32, rewards (n,), infos) of the spines of `q` (the true step) whose
        controller sees `m` (the measured one) and whose observation is `work` (its per-episode entries written,
        float64). A diverged spine gets `last_obs`' row, reward 0 and the `InfoKey.on_divergence` values."""
        xp = self.xp
        for sl, value in self._per_step:
            work[:, sl] = value(m)
        reward, terms = self.task.reward(q)
        reward = per_spine(reward, q.n, xp)
        obs = xp.astype(work, xp.float32)
        diverged = q.diverged
        info = step_infos(q, self.task.term_names, terms, xp)
        if xp.any(diverged):
            obs[diverged] = last_obs[diverged]
            reward[diverged] = 0.0
            on_divergence(info, diverged, self.task.term_names, xp)
        return obs, reward, info

    # --- resets ---
    def reset(self, idx: Sequence[int], options: dict | None = None) -> tuple[Any, dict[str, Any]]:
        """Start new episodes for the spines `idx` (host indices; each from its generator in `rngs`): its target
        (sampled, or `options["target"]`), its hardware and its start state (`options["start"]`, default the
        config's). Returns their first observations and infos (arrays over `idx`)."""
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; expected 'target' and/or 'start'")
        start = options.get("start", self.config.start)
        if start not in ("neutral", "ik"):
            raise ValueError(f"reset option 'start' must be 'neutral' or 'ik', got {start!r}")
        target = options.get("target")
        parsed = None if target is None else self.task.parse_target(target)
        task, plant, xp, st = self.task, self.plant, self.xp, self.state
        idx = np.asarray(idx, dtype=np.int64)
        for i in idx:
            rng = self.rngs[i]
            task.reset(i, task.sample_target(rng) if parsed is None else parsed)
            plant.reset(i, rng, task.sample_start(rng) if start == "ik" else None)
        plant.resets_done(idx)
        ix = self.index_of(idx)
        st.steps[ix] = 0
        st.last_action[ix] = 0.0
        q = self._quantities(plant.reading().rows(ix), xp.zeros((len(idx), self.design.n_spindles)), st.steps[ix], ix)
        sensors = None if self.sensors is None else self.sensors.start(q)
        m, sensors = self._seen(q, sensors, idx, None, ix)
        if sensors is not None:
            _set_rows(st.sensors, sensors, ix, self.n)
        for e in self._carried:
            value = m.carried[e.name] = e.carry.start(m)
            _set_rows(st.memory, {e.name: value}, ix, self.n, xp)
        work = self._work[ix]
        for sl, value in self._per_episode:
            work[:, sl] = value(m)
        obs, _, info = self._outcome(q, m, work, st.last_obs[ix])
        self._work[ix] = work
        st.last_obs[ix] = obs
        return obs, info

    # --- steps ---
    def step(self, actions: Any, reset: Any = None) -> StepResult:
        """Every spine takes a step with its action, spindle speed commands of `action_shape` (any real dtype; clipped
        to [-1, 1]; `check_actions`): the drive, the physics, then everything the step gives back (module
        docstring). The spines of the host mask `reset` (N,) are reset after the step instead (NEXT_STEP
        autoresets: their step is discarded; their rows hold their first observations and infos, reward 0,
        neither terminated nor truncated)."""
        task, st = self.task, self.state
        actions = check_actions(actions, self.action_shape, self.xp).reshape(self.n, -1)
        reading = self.plant.advance(actions)
        q = self._quantities(reading, st.last_action, st.steps + 1)
        resets = reset is not None and reset.any()
        skip = None
        if self.sensors is not None:  # no noise drawn for a diverged spine, nor one about to be reset
            skip = self.xp.to_numpy(q.diverged) | reset if resets else self.xp.to_numpy(q.diverged)
        m, sensors = self._seen(q, st.sensors, range(self.n), skip)
        for e in self._carried:
            m.carried[e.name] = e.carry.advance(m, st.memory[e.name])
        obs, reward, info = self._outcome(q, m, self._work, st.last_obs)
        terminated = task.terminated(q)
        truncated = task.truncated(q, terminated)
        self._after_step(q, m, obs, sensors)
        if resets:
            idx = np.flatnonzero(reset)
            ix = self.index_of(idx)
            o, inf = self.reset(idx)
            obs[ix], reward[ix], terminated[ix], truncated[ix] = o, 0.0, False, False
            for k, v in inf.items():
                info[k][ix] = v
        return StepResult(obs, reward, terminated, truncated, info)

    def _after_step(self, q: StepQuantities, m: StepQuantities, obs: Any, sensors: dict | None) -> None:
        """The one place a step changes the episodes' state: its control steps, last action and observation, the
        carried entries' memory (of the controller's view `m`) and the sensors' memory."""
        st = self.state
        st.steps += 1
        st.last_action[...] = q.action
        st.last_obs[...] = obs
        for name, value in m.carried.items():
            st.memory[name][...] = value
        if sensors is not None:
            st.sensors = sensors

    def close(self) -> None:
        self.plant.close()
