"""The step of N spines, written once: the single env is N = 1 of it, the vector env N.

`SpineStep` wires config -> design -> plant -> task and computes what a step gives back: the drive and
the physics (`Plant.step`), the task's clock, then from one reading of the plant a `StepQuantities`
from which the observation's entries, the reward terms and the info keys are all read. Divergence, the
observation noise and resets are handled here too, for any subset of the spines.

The arithmetic is written against an array namespace `xp` (`ultra_spine_env.arrays`): numpy on the C engine
(backend "mujoco"), torch on a device for the MuJoCo Warp backend ("warp", `ultra_spine_env.warp_plant`),
whose plant offers the same readings as torch tensors. One step, two backends.

Adding to it is one change each:
- an observation entry: an `Entry` with a `value` in `observation_entries` (or a task's
  `observation_entries`), behind an `observe_<name>` switch of the env config if it is optional;
- an info key: an `InfoKey` in `INFO_KEYS` (what it holds, its unit, the `StepQuantities` attribute it
  reports, and what a diverged step reports);
- a reward term: a function registered on the task (`ultra_spine_env.tasks.base`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .arrays import NUMPY, namespace
from .env_config import EnvConfig
from .observation import Entry, ObservationStructure
from .plant import Plant, SpineDesign, design_of
from .tasks import PoseTask, StepQuantities, make_task

#: Reset options of `SpineStep.reset`.
RESET_OPTIONS = ("target", "start")

VERTEBRA = (
    "vertebra {i}: centroid [0:3], quaternion w x y z with w >= 0 [3:7], linear velocity [7:10], angular velocity in "
    "its own frame [10:13]"
)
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


HISTORY = (
    "the last {k} control steps, newest first, {w} entries each: spindle angles [rad] ({s}), the tip errors "
    "(rotation vector [rad], position [m]), the same through tanh in success-threshold units [-] (as "
    "tip_error_scaled) and the action taken from there [-] ({s}); before the episode's first step, its reset "
    "state with zero actions"
)


class History:
    """The rolling memory of the `history` observation entry, for N spines: row k (k = 1..K, newest first) of
    spine i holds its state K steps ... 1 step ago (spindle angles [rad], tip errors [rad, m], tanh-scaled tip
    errors [-]) and the action taken from it [-].

    Its `value` is the entry's value (`Entry.value`): at a reset (the spines' `steps` are 0) every row is the
    reset state with a zero action; at a step the rows shift by one and the newest is the state before the step
    with the step's action.

    Args:
        n_spines: N.
        n_steps: K, the steps remembered.
        spindles: slice of the spindle angles in the observation (already written when the entry is).
        error_scales: the success thresholds the scaled errors divide by (`PoseTask.error_scales`), (6,).
    """

    def __init__(self, n_spines: int, n_steps: int, spindles: slice, error_scales: np.ndarray):
        s = spindles.stop - spindles.start
        self.n_spindles, self.n_steps = s, n_steps
        self.width = s + 12 + s  # per step: angles, errors, scaled errors, action
        self.spindles = spindles
        self.error_scales = np.asarray(error_scales, dtype=float)
        self.rows = np.zeros((n_spines, n_steps, self.width))
        self.state = np.zeros((n_spines, s + 12))  # each spine's state now (the next step's newest row)

    def value(self, q) -> np.ndarray:
        rows = slice(None) if q.idx is None else q.idx
        e = q.tip_errors
        state = np.concatenate([q.obs[:, self.spindles], e, np.tanh(e / self.error_scales)], axis=1)
        s = self.n_spindles
        h = self.rows[rows]
        if np.all(np.asarray(q.steps) == 0):  # a reset
            h[:, :, : s + 12] = state[:, None, :]
            h[:, :, s + 12 :] = 0.0
        else:
            h[:, 1:] = h[:, :-1].copy()
            h[:, 0, : s + 12] = self.state[rows]
            h[:, 0, s + 12 :] = q.action
        self.rows[rows] = h
        self.state[rows] = state
        return h.reshape(len(h), -1)


def gear_ratio_error_of(G_hw: np.ndarray, G: np.ndarray) -> np.ndarray:
    """The relative gear ratio error [-] of each wound drum: G_hw / G - 1 at the nonzero entries of the nominal
    coupling matrix `G` (n_cables, n_spindles), in row order; `G_hw` may have leading batch axes."""
    wound = G != 0
    return G_hw[..., wound] / G[wound] - 1.0


def _vertebrae(q: StepQuantities) -> np.ndarray:
    v = q.vertebrae
    return v.reshape(v.shape[0], v.shape[1] * v.shape[2])


def observation_entries(design: SpineDesign, config: EnvConfig, task: PoseTask, xp: Any = NUMPY) -> list[Entry]:
    """The observation's entries, in order, each with the `value` a step writes (docs: `UltraSpineEnv`), over
    arrays of the namespace `xp` (`ultra_spine_env.arrays`)."""
    n_moving, s = design.spine_cfg.n_vertebrae - 1, design.n_spindles
    entries = [  # one write for the vertebrae's block
        Entry(
            f"vertebra_{k + 1}",
            13,
            "m, -, m/s, rad/s",
            VERTEBRA.format(i=k + 1),
            None if k else _vertebrae,
            span=n_moving if k == 0 else 1,
        )
        for k in range(n_moving)
    ]
    entries.append(Entry("spindle_angles", s, "rad", "spindle angles, layout order", lambda q: q.spindle_angles))
    entries += task.observation_entries()
    if config.observe_scaled_errors:
        scales = xp.asarray(task.error_scales)  # on the step's device
        entries.append(Entry("tip_error_scaled", 6, "-", SCALED_ERRORS, lambda q: xp.tanh(q.tip_errors / scales)))
    if config.observe_last_action:
        entries.append(Entry("last_action", s, "-", LAST_ACTION, lambda q: q.action))
    if config.observe_gear_ratio_error:
        G = design.actuation.G
        G_x = xp.asarray(G)
        entries.append(
            Entry(
                "gear_ratio_error",
                int(np.count_nonzero(G)),
                "-",
                GEAR_RATIO_ERROR,
                lambda q: gear_ratio_error_of(q.hardware_G, G_x),
                per_episode=True,
            )
        )
    if config.observe_history:
        start = sum(e.size for e in entries[:n_moving])  # the spindle angles follow the vertebrae
        spindles = slice(start, start + s)
        memory = History(task.n, config.observe_history, spindles, task.error_scales)
        entries.append(
            Entry(
                "history",
                memory.n_steps * memory.width,
                "rad, rad, m, -, -",
                HISTORY.format(k=memory.n_steps, w=memory.width, s=s),
                memory.value,
            )
        )
    if config.observe_tensions:
        entries.append(
            Entry("cable_tensions", len(design.cable_names), "N", "cable tensions, tendon order", lambda q: q.tensions)
        )
    return entries


def observation_structure_of(
    design: SpineDesign, config: EnvConfig, task: PoseTask | None = None
) -> ObservationStructure:
    """The observation layout of an env of `config` on `design` (no MuJoCo model is built)."""
    return ObservationStructure(
        observation_entries(design, config, make_task(design, config) if task is None else task)
    )


def batch_info(info: dict[str, Any]) -> dict[str, np.ndarray]:
    """One env's info (`SpineStep.outcome` of one spine) as arrays over a batch of one."""
    return {k: np.asarray(v)[None] for k, v in info.items()}


def _number(value: Any) -> float:
    """One spine's reward or reward term as a Python float (a term may give a (1,) array)."""
    return value.item() if isinstance(value, np.ndarray) else float(value)


def _per_spine(value: Any, n: int, xp: Any = NUMPY) -> Any:
    """A reward or reward term as a fresh float64 array (n,) (a term may give one number for all spines)."""
    v = xp.array(value, dtype=xp.float64)
    return v if tuple(v.shape) == (n,) else xp.full(n, v)


NAN = math.nan
#: `InfoKey.on_divergence`: the value is reported as computed.
KEEP = "keep"


@dataclass(frozen=True)
class InfoKey:
    """One key of a step's info: what it holds, its unit, the `StepQuantities` attribute it reports (arrays over
    the spines; `copy` for an attribute that is the plant's or the task's own array) and what a diverged step
    reports instead (`KEEP`: the value as computed)."""

    name: str
    unit: str
    doc: str
    quantity: str
    on_divergence: Any = KEEP
    copy: bool = False


#: The info keys of every step, beside the reward terms' `reward_<term>` (0 on a diverged step).
INFO_KEYS = (
    InfoKey(
        "tip_orientation_error",
        "rad",
        "angle of the rotation from the top vertebra to the target's",
        "orientation_error",
        NAN,
    ),
    InfoKey(
        "tip_position_error", "m", "distance from the top vertebra's centroid to the target's", "position_error", NAN
    ),
    InfoKey(
        "family_orientation_error",
        "rad",
        "the tip's orientation error against the pose family pose itself (the target's unreachable ideal)",
        "family_orientation_error",
        NAN,
    ),
    InfoKey(
        "family_position_error",
        "m",
        "the tip's position error against the pose family pose",
        "family_position_error",
        NAN,
    ),
    InfoKey(
        "motor_torque", "N m", "the load torque each spindle's motor holds, per spindle", "motor_torque", 0.0, True
    ),
    InfoKey("is_success", "-", "both tip errors under the success thresholds", "success", False),
    InfoKey("diverged", "-", "the physics diverged (the episode ends; the observation is the last one)", "diverged"),
    InfoKey(
        "overload", "-", "a cable's tension exceeds the spine's tension_limit (the episode ends)", "overload", False
    ),
    InfoKey("max_tension", "N", "the largest cable tension", "max_tension", NAN),
    InfoKey(
        "over_rating",
        "-",
        "per cable (tendon order): its tension above its spring's rated load (the spine config's spring_rating: "
        "the paper's Table 3, 31.3 N)",
        "over_rating",
        False,
    ),
    InfoKey("spindle_angles", "rad", "the spindle angles, layout order", "spindle_angles", copy=True),
    InfoKey("spindle_at_limit", "-", "per spindle: its angle reached a travel limit", "spindle_at_limit"),
    InfoKey("motor_stalled", "-", "per spindle: the motor stalled against its load", "motor_stalled"),
    InfoKey("rods_touch", "-", "rods of neighbouring vertebrae touch", "rods_touch", False),
    InfoKey(
        "target", "rad", "the target (theta_x, theta_y, psi) per gap now (a reference's value now)", "target", copy=True
    ),
)


def info_keys_markdown() -> str:
    """Every key of a step's info as a Markdown table (docs/environments.md's, generated when the site is built:
    docs/hooks.py): each `InfoKey` with its unit, content and what a diverged step reports, then the reward terms'
    `reward_<term>` (the terms every task has: `Task`'s own)."""
    from .tasks.base import Task

    def diverged(value: Any) -> str:
        if value is KEEP:
            return "as computed"
        if isinstance(value, float) and math.isnan(value):
            return "NaN"
        return "false" if value is False else repr(value)

    lines = ["| key | unit | content | on a diverged step |", "|---|---|---|---|"]
    for k in INFO_KEYS:
        lines.append(f"| `{k.name}` | {k.unit} | {k.doc} | {diverged(k.on_divergence)} |")
    terms = sorted(Task.reward_terms)
    lines.append(
        "| `reward_<term>` | - | weight * term of each reward term the env config weights (of "
        f"{', '.join(f'`{t}`' for t in terms)}); they sum to the reward | 0.0 |"
    )
    return "\n".join(lines)


class SpineStep:
    """N spines of one env config and everything a step computes for them (module docstring).

    Args:
        config: the env config.
        n_spines: N.
        threads: MuJoCo models the spines are split over, one thread each (`Plant`; the mujoco backend).
        backend: "mujoco" (the C engine: `Plant`, numpy) or "warp" (MuJoCo Warp: `warp_plant.WarpPlant`, the
            step's arrays torch tensors on `device`; needs the warp extra).
        device: the warp backend's device ("cpu", "cuda", "cuda:1", ...; default "cpu").
        backend_options: the warp backend's `WarpPlant` options (nconmax, njmax, graph).

    Attributes:
        design, plant, task: the nominal spine, the N spines in MuJoCo, the task of the N spines.
        structure: the observation's layout (`ObservationStructure`, entries with their values).
        rngs: each spine's generator (observation noise; the env faces set them at reset).
        xp: the array namespace of the step (`ultra_spine_env.arrays`: numpy, or torch on the device).
    """

    def __init__(
        self,
        config: EnvConfig,
        n_spines: int = 1,
        threads: int = 1,
        backend: str = "mujoco",
        device: str | None = None,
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
            self.plant = Plant(d, c.control_dt, c.randomization, N, threads, c.actuation_delay, c.eyelet_friction)
        elif backend == "warp":
            from .warp_plant import WarpPlant

            self.xp = xp = namespace("torch", device or "cpu")
            self.plant = WarpPlant(d, c, N, str(xp.device), xp, **backend_options)
        else:
            raise ValueError(f"backend must be 'mujoco' or 'warp', got {backend!r}")
        self.backend = backend
        #: one spine takes the scalar path (Python numbers; numpy only)
        self.scalar = xp.is_numpy
        self.task = make_task(d, c, N, xp)
        self.structure = ObservationStructure(observation_entries(d, c, self.task, xp))
        self.dt = self.plant.dt
        s = d.n_spindles
        self.steps = xp.zeros(N, dtype=xp.int64)  # control steps since each spine's reset
        self.last_action = xp.zeros((N, s))  # each spine's last action (zeros after a reset)
        self.rngs: list[np.random.Generator | None] = [None] * N
        self._obs = xp.zeros((N, self.structure.size))  # float64, before noise; per-episode entries stay
        self.last_obs = xp.zeros((N, self.structure.size), xp.float32)
        self._per_step, self._per_episode = [], []  # (slice, value) of the entries a step or a reset writes
        entries = self.structure.entries
        for k, e in enumerate(entries):
            if e.value is not None:
                sl = slice(self.structure[e.name].start, self.structure[entries[k + e.span - 1].name].stop)
                (self._per_episode if e.per_episode else self._per_step).append((sl, e.value))
        self._cubic = c.action_curve == "cubic"
        self._max_torque = d.layout.motor.max_torque
        self._tension_limit = d.spine_cfg.tension_limit
        self._ratings = d.spine_cfg.spring_rating_of(d.inverse.geometry.cables)  # [N] per cable
        # StepQuantities with this step's constants as class attributes (fewer arguments to build it, per step)
        consts = {"task": self.task, "plant": self.plant, "dt": self.dt, "tension_limit": self._tension_limit}
        consts.update(spring_ratings=xp.asarray(self._ratings), xp=xp)
        self._Q = type("StepQuantities", (StepQuantities,), consts)
        self._noise = c.randomization.observation_noise
        self._diverged_info = {k.name: k.on_divergence for k in INFO_KEYS if k.on_divergence is not KEEP}
        self._info = [(k.name, k.quantity, k.copy) for k in INFO_KEYS]

    # --- resets ---
    def reset(self, idx: Sequence[int], options: dict | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Start new episodes for the spines `idx` (each from its generator in `rngs`): its target (sampled, or
        `options["target"]`), its hardware and its start state (`options["start"]`, default the config's).
        Returns their first observations and infos (arrays over `idx`)."""
        options = dict(options or {})
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; expected 'target' and/or 'start'")
        start = options.get("start", self.config.start)
        if start not in ("neutral", "ik"):
            raise ValueError(f"reset option 'start' must be 'neutral' or 'ik', got {start!r}")
        target = options.get("target")
        parsed = None if target is None else self.task.parse_target(target)
        task, plant, xp = self.task, self.plant, self.xp
        idx = np.asarray(idx, dtype=np.int64)
        for i in idx:
            rng = self.rngs[i]
            task.reset(i, task.sample_target(rng) if parsed is None else parsed)
            plant.reset(i, rng, task.sample_start(rng) if start == "ik" else None)
        plant.resets_done(idx)
        ix = self.index_of(idx)
        self.steps[ix] = 0
        self.last_action[ix] = 0.0
        rows = None if len(idx) == self.n else idx
        shape = (len(idx), self.design.n_spindles)
        zeros = xp.zeros(shape)
        q = self.quantities(rows, zeros, xp.zeros(shape, bool), xp.zeros(shape, bool))
        for sl, value in self._per_episode:
            self._obs[ix, sl] = value(q)
        obs, _, info = self.outcome(rows, zeros, q=q)
        return obs, info

    def index_of(self, idx):
        """Host indices of spines as an index of the step's arrays (None: all)."""
        return idx if idx is None or self.scalar else self.xp.asarray(idx)

    # --- steps ---
    def advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every spine takes a step with its action (N, n_spindles), clipped to [-1, 1] (an array of the step's
        namespace `xp`): the drive, the physics,
        the task's clock. Returns (spindle_at_limit, motor_stalled), (N, n_spindles) each."""
        at_limit, stalled = self.plant.step(actions * actions * actions if self._cubic else actions)
        self.steps += 1
        self.task.advance()
        return at_limit, stalled

    def quantities(self, idx, a: np.ndarray, at_limit: np.ndarray, stalled: np.ndarray) -> StepQuantities:
        """The `StepQuantities` of the spines `idx` (None: all; host indices) at their current state after actions
        `a`.

        One spine (n = 1) takes a scalar path in numpy: its per-spine numbers are Python numbers, worked out with
        the batch's operations in the batch's order (numpy's per-call cost outweighs one spine's work)."""
        plant, task, xp = self.plant, self.task, self.xp
        R_tip, p_tip = plant.tip_poses()
        qpos, qvel = plant.vertebra_state()
        tensions, torque, phi, steps = plant.cable_tensions(), plant.motor_torque, plant.phi, self.steps
        last = self.last_action
        host_idx, idx = idx, self.index_of(idx)
        if idx is not None:
            R_tip, p_tip, qpos, qvel = R_tip[idx], p_tip[idx], qpos[idx], qvel[idx]
            tensions, torque, phi, steps, last = tensions[idx], torque[idx], phi[idx], steps[idx], last[idx]
        one = len(a) == 1 and self.scalar
        if one:
            i = 0 if host_idx is None else int(host_idx[0])
            e_rot, e_pos, errors, f_rot, f_pos = task.tip_errors_one(*plant.tip_pose(i), i)
            errors = np.array([errors])
        else:
            e_rot, e_pos, errors, f_rot, f_pos = task.tip_errors(R_tip, p_tip, idx)
        target, target_phi = task.current(idx)
        if one:
            a0, max_torque = a[0].tolist(), self._max_torque
            effort = sum([u * u for u in a0]) / len(a0)
            excess = sum([max(abs(t) - max_torque, 0.0) for t in torque[0].tolist()])
            steps = int(steps[0])
        else:
            effort = xp.sum(a * a, -1) / a.shape[-1]
            excess = xp.sum(xp.maximum(xp.abs(torque) - self._max_torque, 0.0), -1)
        return self._Q(
            action=a,
            effort=effort,
            spindle_angles=phi,
            motor_torque=torque,
            torque_excess=excess,
            orientation_error=e_rot,
            position_error=e_pos,
            success=task.is_success(e_rot, e_pos),
            obs=None,
            last_action=last,
            tip_errors=errors,
            family_orientation_error=f_rot,
            family_position_error=f_pos,
            target=target,
            target_phi=target_phi,
            tensions=tensions,
            qpos=qpos,
            qvel=qvel,
            spindle_at_limit=at_limit,
            motor_stalled=stalled,
            steps=steps,
            idx=idx,
            one=one,
        )

    def outcome(
        self, idx, a: np.ndarray, at_limit: np.ndarray | None = None, stalled: np.ndarray | None = None, q=None
    ) -> tuple[np.ndarray, Any, dict[str, Any]]:
        """(observations (n, size) float32, rewards, infos) of the spines `idx` (None: all) at their current state
        after their actions `a` (n, n_spindles), reading the plant once. Rewards and infos are arrays over the n
        spines, or for one spine (n = 1) one env's: a float and a dict of Python numbers and (k,) arrays
        (`batch_info` turns them into arrays). A diverged spine gets its last observation, reward 0 and the
        `InfoKey.on_divergence` values. Arrays of the step's namespace (torch tensors on the warp backend)."""
        xp = self.xp
        if q is None:
            if at_limit is None or stalled is None:
                at_limit, stalled = xp.zeros(a.shape, bool), xp.zeros(a.shape, bool)
            q = self.quantities(idx, a, at_limit, stalled)
        host_idx, idx = idx, q.idx
        out = self._obs if idx is None else self._obs[idx]
        q.obs = out
        for sl, value in self._per_step:
            out[:, sl] = value(q)
        if idx is not None:
            self._obs[idx] = out
        if idx is None:
            self.last_action = xp.copy(a)  # a new array: `q.last_action` keeps the one before
        else:
            self.last_action[idx] = a  # a reset's call passes zeros
        reward, terms = self.task.reward(q)
        obs = xp.astype(out, xp.float32)
        diverged = q.diverged
        if self._noise:  # each spine's own generator (none for a diverged step), drawn on the host
            rows = range(self.n) if host_idx is None else host_idx
            bad = [diverged] if q.one else xp.to_numpy(diverged)
            ok = [j for j in range(len(bad)) if not bad[j]]
            if ok:
                noise = np.stack([self.rngs[rows[j]].normal(0.0, self._noise, out.shape[1]) for j in ok])
                obs[ok] = xp.astype(out[ok] + xp.asarray(noise), xp.float32)
        if q.one:
            info = {k: v if type(v) is float else _number(v) for k, v in zip(self.task.info_keys, terms)}
            for name, quantity, copy in self._info:
                v = getattr(q, quantity)
                if type(v) is np.ndarray:
                    v = v[0].copy() if copy else v[0]
                info[name] = v
            reward = reward if type(reward) is float else _number(reward)
            if diverged:
                obs[0] = self.last_obs[0 if idx is None else idx[0]].copy()
                reward = 0.0
                info.update(dict.fromkeys(self.task.info_keys, 0.0))
                for name, value in self._diverged_info.items():
                    v = info[name]
                    info[name] = np.full(v.shape, value) if isinstance(v, np.ndarray) else value
        else:
            n = len(a)
            reward = _per_spine(reward, n, xp)
            info = {k: _per_spine(v, n, xp) for k, v in zip(self.task.info_keys, terms)}
            for name, quantity, copy in self._info:
                v = getattr(q, quantity)
                info[name] = xp.copy(v) if copy else v
            if xp.any(diverged):
                bad = diverged  # a mask over the n spines
                obs[bad] = self.last_obs[bad] if idx is None else self.last_obs[idx][bad]
                reward[bad] = 0.0
                for k in self.task.info_keys:
                    info[k][bad] = 0.0
                for name, value in self._diverged_info.items():
                    v = info[name] = xp.array(info[name], dtype=xp.float64 if isinstance(value, float) else None)
                    v[bad] = value
        if idx is None:
            self.last_obs = obs  # the caller's own (a diverged step returns a copy of a row)
        else:
            self.last_obs = xp.copy(self.last_obs)  # not the caller's array of an earlier step
            self.last_obs[idx] = obs
        return obs, reward, info

    def close(self) -> None:
        self.plant.close()
