"""A native vector env: N spines in one process, stepped together on MuJoCo's threads.

`UltraSpineVectorEnv` is a `gymnasium.vector.VectorEnv` of N copies of an id's env. The spines are
split over `threads` MuJoCo models (`SpineBatch`, each holding several spines, one thread each); a
step advances every model on its thread, MuJoCo releasing the GIL, and does everything else (the
drive, spindle angles, rest lengths, tip errors, reward terms, observation, info) in numpy over the
batch. Resets (their statics) run only for the spines whose episode ended.

Env i reset with seed s + i (as Gymnasium seeds a vector env's envs) has the episode of
`gym.make(id)` reset with s + i, autoresets included: the same targets, hardware draws and physics,
bit for bit (a test checks it). Observations and rewards can differ in the last bits, within 1e-12:
the tip errors are computed with numpy's batched functions instead of the single env's scalar code.

    envs = gym.make_vec("UltraSpine/Bend-v0", num_envs=32, vectorization_mode="vector_entry_point")
    obs, infos = envs.reset(seed=0)
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .env import error_scales, gear_ratio_error_of, integral_gate, observation_structure_of, reset_episode
from .env_config import EnvConfig, load_env_config
from .errors import ConfigError
from .physics import SpineBatch
from .plant import Plant, SpineDesign
from .tasks import StepQuantities, make_task, make_task_batch

#: The per-env info keys of a step, beside the reward terms.
INFO_KEYS = (
    "tip_orientation_error",
    "tip_position_error",
    "family_orientation_error",
    "family_position_error",
    "motor_torque",
    "is_success",
    "diverged",
    "overload",
    "max_tension",
    "spindle_angles",
    "spindle_at_limit",
    "motor_stalled",
    "rods_touch",
    "target",
)


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity; `os.cpu_count()` where there is none)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class UltraSpineVectorEnv(VectorEnv):
    """N spines of one env config, stepped together (module docstring).

    Args:
        num_envs: N.
        config: an env config name or path (as `UltraSpineEnv`); keyword overrides as for `gym.make`.
        max_episode_steps: truncation (the registered ids: 250 steps, 5 s).
        threads: MuJoCo models, one thread each (default: the CPUs this process may use, at most N).
        autoreset_mode: Gymnasium's NEXT_STEP (default: an ended env is reset at the next `step`, which
            ignores its action and returns its first observation) or SAME_STEP (reset within the step that
            ended it; `infos["final_obs"]` and `infos["final_info"]` hold the last step's).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        config: str | EnvConfig = "bend",
        *,
        max_episode_steps: int | None = 250,
        threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **overrides: Any,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive whole number, got {num_envs!r}")
        self.config = config if isinstance(config, EnvConfig) else load_env_config(config, **overrides)
        if isinstance(config, EnvConfig) and overrides:
            raise ConfigError("pass overrides with a config name, not with an EnvConfig")
        c = self.config
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported; use NEXT_STEP or SAME_STEP")
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = N = num_envs
        self.max_episode_steps = max_episode_steps
        self.threads = max(1, min(N, threads if threads is not None else usable_cpus()))
        from .env import design_of

        self.design: SpineDesign = design_of(c)
        d = self.design
        # The spines, split over `threads` models as evenly as possible.
        sizes = [N // self.threads + (k < N % self.threads) for k in range(self.threads)]
        self.batches = [SpineBatch.from_config(d.spine_cfg, d.cable_model, n) for n in sizes]
        self._bounds = np.cumsum([0, *sizes])
        self.plants = [
            Plant(d, c.control_dt, c.randomization, physics=b.spine_physics(k))
            for b in self.batches
            for k in range(len(b))
        ]
        self.tasks = [make_task(d, c) for _ in range(N)]
        self.task_batch = make_task_batch(self.tasks)
        self.observation_structure = observation_structure_of(d, c, self.tasks[0])
        p0 = self.plants[0]
        self.n_spindles, self.n_substeps, self.dt = p0.n_spindles, p0.n_substeps, p0.dt
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.n_spindles,), np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (self.observation_structure.size,), np.float32)
        self.action_space = batch_space(self.single_action_space, N)
        self.observation_space = batch_space(self.single_observation_space, N)
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        # The batch's state, in arrays with a leading axis N.
        act, motor = d.actuation, d.layout.motor
        self._motor = motor
        self._travel = act.travel
        self.phi = np.zeros((N, self.n_spindles))  # [rad]
        self.motor_torque = np.zeros((N, self.n_spindles))  # [N m] load torques at the current state
        self.G_hw = np.stack([p.hardware.G for p in self.plants])  # (N, n_cables, n_spindles)
        self.steps = np.zeros(N, dtype=np.int64)
        self._autoreset = np.zeros(N, dtype=bool)
        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(N)]
        self._obs = np.zeros((N, self.observation_structure.size))  # float64, before noise
        self._last_obs = np.zeros((N, self.observation_structure.size), np.float32)
        self._info: dict[str, np.ndarray] = {}
        s = self.observation_structure
        n_move = p0.n_moving
        self._sl_vertebrae = slice(s["vertebra_1"].start, s[f"vertebra_{n_move}"].stop)
        self._sl_spindles = s["spindle_angles"]
        self._sl_target, self._sl_target_phi = s["target"], s["target_spindle_angles"]
        self._sl_preview = s["preview_spindle_angles"] if "preview_spindle_angles" in s else None
        self._sl_errors = slice(s["tip_rotation_error"].start, s["tip_position_error"].stop)
        self._sl_tensions = s["cable_tensions"] if c.observe_tensions else None
        self._sl_scaled = s["tip_error_scaled"] if c.observe_scaled_errors else None
        self._sl_correction = s["spindle_correction"] if c.observe_spindle_correction else None
        self._sl_integral = s["correction_integral"] if c.observe_correction_integral else None
        self._integral = np.zeros((N, self.n_spindles))  # [rad s] correction_integral's state
        self._gate = integral_gate(c)
        self._sl_last_action = s["last_action"] if c.observe_last_action else None
        self._sl_gear = s["gear_ratio_error"] if c.observe_gear_ratio_error else None
        self._cubic = c.action_curve == "cubic"
        self._last_action = np.zeros((N, self.n_spindles))  # each env's last action (zeros after a reset)
        self._error_scales = error_scales(c)
        self._inv_thresholds = (1.0 / c.success_orientation, 1.0 / c.success_position)
        self._noise = c.randomization.observation_noise
        self._tension_limit = d.spine_cfg.tension_limit
        self._term_task = self.tasks[0]  # the reward terms and weights (the same for every env)
        self._n_move = n_move

    # --- physics ---
    def _physics_stage(self, rest: np.ndarray) -> None:
        """Every model advances one control period on its thread, with rest lengths `rest` (N, n_cables)."""
        n_sub = self.n_substeps

        def run(k: int) -> None:
            b = self.batches[k]
            b.rest[:] = rest[self._bounds[k] : self._bounds[k + 1]]
            b.advance(n_sub)

        if self._pool is None:
            run(0)
        else:
            for f in [self._pool.submit(run, k) for k in range(len(self.batches))]:
                f.result()

    def _gather(self, name: str) -> np.ndarray:
        """A per-spine array of every model, stacked (N, ...)."""
        parts = [getattr(b, name) for b in self.batches]
        return parts[0].copy() if len(parts) == 1 else np.concatenate(parts)

    # --- gym API ---
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every env (or those of `options["reset_mask"]`); env i is seeded with seed + i."""
        N = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(N, bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (N,):
            raise ValueError(f"options['reset_mask'] must have shape ({N},), got {mask.shape}")
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed must be an int or a list of {N} seeds, got {len(seeds)}")
        idx = np.flatnonzero(mask)
        for i in idx:
            if seeds[i] is not None:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._reset_envs(idx, options)
        obs, _, info = self._outcome(idx, np.zeros((len(idx), self.n_spindles)))
        self._autoreset[idx] = False
        self._last_obs[idx] = obs
        return self._last_obs.copy(), self._full_info(idx, info)

    def _reset_envs(self, idx: np.ndarray, options: dict | None = None) -> None:
        """Start new episodes for the envs `idx` (a loop over them: their statics)."""
        c = self.config
        for i in idx:
            plant = self.plants[i]
            reset_episode(plant, self.tasks[i], self._rngs[i], options, c.start)
            self.task_batch.update(i)
            self.phi[i] = plant.phi
            self.motor_torque[i] = plant.motor_torque
            self.G_hw[i] = plant.hardware.G
            self.steps[i] = 0
            self._last_action[i] = 0.0
            self._integral[i] = 0.0
            if self._sl_gear is not None:
                self._obs[i, self._sl_gear] = gear_ratio_error_of(self.G_hw[i], self.design.actuation.G)

    def _check_actions(self, actions: Any) -> np.ndarray:
        a = np.asarray(actions)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"actions dtype must be a real number type, got {a.dtype}")
        shape = (self.num_envs, self.n_spindles)
        if a.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {a.shape}")
        a = a.astype(np.float64)
        bad = ~np.isfinite(a)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(f"action of env {i}, entry {j} is not finite: {a[i, j]!r} (env {i}: {a[i].tolist()})")
        return np.clip(a, -1.0, 1.0)

    def step(self, actions: Any):
        a = self._check_actions(actions)
        N = self.num_envs
        # The drive (as `Motor.speed`) and the spindle angles.
        m = self._motor
        w = (a * a * a if self._cubic else a) * m.max_speed  # the single env's (u * u * u) * rate
        tau = self.motor_torque
        against = w * tau > 0.0
        stalled = against & (np.abs(tau) >= m.max_torque)
        w_max = np.where(against, m.no_load_speed * (1.0 - np.abs(tau) / m.stall_torque), m.no_load_speed)
        w = np.where(w > w_max, w_max, np.where(w < -w_max, -w_max, w))
        w[stalled] = 0.0
        lo, hi = self._travel[:, 0], self._travel[:, 1]
        phi = self.phi + w * self.dt
        phi = np.where(phi > hi, hi, np.where(phi < lo, lo, phi))
        at_limit = (phi == lo) | (phi == hi)
        self.phi = phi
        self._physics_stage(self.design.actuation.step_rest_lengths(phi, self.G_hw))
        self.steps += 1
        self.task_batch.advance(np.arange(N))
        self.motor_torque = self.design.actuation.X * np.einsum("kc,kcs->ks", self._gather("T"), self.G_hw)
        # NEXT_STEP: the envs that ended at the last step are reset now (their physics step is discarded).
        pending = self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(N, bool)
        active = np.flatnonzero(~pending)
        obs = np.empty((N, self.observation_structure.size), np.float32)
        reward = np.zeros(N)
        terminated = np.zeros(N, bool)
        truncated = np.zeros(N, bool)
        o, r, inf = self._outcome(active, a[active], stalled=stalled[active], at_limit=at_limit[active])
        obs[active], reward[active] = o, r
        terminated[active] = inf["diverged"] | inf["overload"]
        if self.max_episode_steps:
            truncated[active] = ~terminated[active] & (self.steps[active] >= self.max_episode_steps)
        info = self._full_info(active, inf)
        if pending.any():
            idx = np.flatnonzero(pending)
            self._reset_envs(idx)
            o, _, inf = self._outcome(idx, np.zeros((len(idx), self.n_spindles)))
            obs[idx] = o
            for k, v in inf.items():
                info[k][idx] = v
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = np.flatnonzero(terminated | truncated)
            if len(done):
                info["final_obs"] = obs.copy()
                info["_final_obs"] = terminated | truncated
                info["final_info"] = {k: v.copy() for k, v in info.items() if not k.startswith(("_", "final"))}
                info["_final_info"] = terminated | truncated
                self._reset_envs(done)
                o, _, inf = self._outcome(done, np.zeros((len(done), self.n_spindles)))
                obs[done] = o
                for k, v in inf.items():
                    info[k][done] = v
        else:
            self._autoreset = terminated | truncated
        self._last_obs[:] = obs
        return obs, reward, terminated, truncated, info

    def _full_info(self, idx: np.ndarray, info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Infos of the envs `idx` as arrays over all N envs, with Gymnasium's `_key` masks."""
        N = self.num_envs
        out = {}
        for k, v in info.items():
            full = np.zeros((N, *v.shape[1:]), v.dtype)
            full[idx] = v
            out[k] = full
        mask = np.zeros(N, bool)
        mask[idx] = True
        out.update({f"_{k}": mask.copy() for k in info})
        return out

    # --- the batch's outcome ---
    def _outcome(self, idx: np.ndarray, a: np.ndarray, *, stalled=None, at_limit=None):
        """(observation, reward, info) of the envs `idx` at their current state after actions `a`
        (len(idx), n_spindles), in arrays over those envs."""
        n = len(idx)
        tb = self.task_batch
        tensions = self._gather("T")[idx]
        torque = self.motor_torque[idx]
        qpos, qvel = self._gather("qpos")[idx], self._gather("qvel")[idx]
        R_tip, p_tip = self._gather("xmat")[idx, -1], self._gather("xpos")[idx, -1]
        e_rot, e_pos, errors, f_rot, f_pos = tb.tip_errors(R_tip, p_tip, idx)
        diverged = np.concatenate([b.diverged() for b in self.batches])[idx]
        out = self._obs[idx]
        per = out[:, self._sl_vertebrae].reshape(n, self._n_move, 13)
        per[..., 0:7] = qpos
        per[..., 7:13] = qvel
        flip = per[..., 3] < 0.0
        per[flip, 3:7] *= -1.0  # quaternion sign: w >= 0
        out[:, self._sl_vertebrae] = per.reshape(n, self._n_move * 13)
        out[:, self._sl_spindles] = self.phi[idx]
        out[:, self._sl_target] = tb.target[idx]
        out[:, self._sl_target_phi] = tb.target_phi[idx]
        if self._sl_preview is not None:
            out[:, self._sl_preview] = tb.preview_phi[idx]
        out[:, self._sl_errors] = errors
        if self._sl_scaled is not None:
            out[:, self._sl_scaled] = np.tanh(errors / self._error_scales)
        if self._sl_correction is not None or self._sl_integral is not None:
            correction = (tb.correction_map[idx] * errors[:, None, :]).sum(axis=-1)
            if self._sl_correction is not None:
                out[:, self._sl_correction] = correction
            if self._sl_integral is not None:
                on = (self.steps[idx] > 0) & (e_rot < self._gate[0]) & (e_pos < self._gate[1])
                self._integral[idx] = np.where(
                    on[:, None], self._integral[idx] + correction * self.dt, self._integral[idx]
                )
                out[:, self._sl_integral] = self._integral[idx]
        if self._sl_last_action is not None:
            out[:, self._sl_last_action] = a
        if self._sl_tensions is not None:
            out[:, self._sl_tensions] = tensions
        self._obs[idx] = out
        m = self._motor
        success = tb.is_success(e_rot, e_pos)
        q = StepQuantities(
            action=a,
            effort=np.sum(a * a, axis=-1) / a.shape[-1],
            spindle_angles=self.phi[idx],
            motor_torque=torque,
            torque_excess=np.sum(np.maximum(np.abs(torque) - m.max_torque, 0.0), axis=-1),
            orientation_error=e_rot,
            position_error=e_pos,
            success=success,
            obs=out,
            orientation_in_thresholds=e_rot * self._inv_thresholds[0],
            position_in_thresholds=e_pos * self._inv_thresholds[1],
            action_change=np.sum((a - self._last_action[idx]) ** 2, axis=-1) / a.shape[-1],
        )
        self._last_action[idx] = a  # a reset's call passes zeros
        reward, terms = self._term_task.reward(q)
        reward = np.broadcast_to(np.asarray(reward, dtype=np.float64), (n,)).copy()
        max_tension = tensions.max(axis=1)
        rods = np.array([self.plants[i].rods_touch() for i in idx], bool) if self._any_contact() else np.zeros(n, bool)
        keys = self._term_task.info_keys
        info = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy() for k, v in zip(keys, terms)}
        info.update(
            tip_orientation_error=e_rot,
            tip_position_error=e_pos,
            family_orientation_error=f_rot,
            family_position_error=f_pos,
            motor_torque=torque.copy(),
            is_success=success,
            diverged=diverged,
            overload=max_tension > self._tension_limit,
            max_tension=max_tension,
            spindle_angles=self.phi[idx].copy(),
            spindle_at_limit=np.zeros((n, self.n_spindles), bool) if at_limit is None else at_limit,
            motor_stalled=np.zeros((n, self.n_spindles), bool) if stalled is None else stalled,
            rods_touch=rods,
            target=tb.target[idx].copy(),
        )
        obs = out.astype(np.float32)
        if self._noise:  # each env's own generator, in the single env's order (none for a diverged step)
            for j, i in enumerate(idx):
                if not diverged[j]:
                    obs[j] = (out[j] + self._rngs[i].normal(0.0, self._noise, out.shape[1])).astype(np.float32)
        # A diverged env: its last observation, reward 0, errors unknown (as the single env).
        if diverged.any():
            bad = np.flatnonzero(diverged)
            obs[bad] = self._last_obs[idx[bad]]
            reward[bad] = 0.0
            for k in keys:
                info[k][bad] = 0.0
            for k in ("tip_orientation_error", "tip_position_error", "max_tension"):
                info[k][bad] = np.nan
            info["is_success"][bad] = False
            info["overload"][bad] = False
            info["motor_torque"][bad] = 0.0
            info["rods_touch"][bad] = False
        return obs, reward, info

    def _any_contact(self) -> bool:
        return any(b.data.ncon for b in self.batches)

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
