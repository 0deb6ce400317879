"""The vectorised training env: SB3's `VecEnv` over the native vector env, the action modes over a batch, and
`make_vec_env` (a training config's env: native, warp, or SB3's dummy or subproc, monitored and seeded).

The native vector env's warp backend (`vec_env: warp`: the spines as MuJoCo Warp worlds on the config's
`device`) returns torch tensors on its device; `SB3VectorEnv` moves them to numpy at SB3's boundary (one copy
per step of the observations, rewards, episode ends and the few info keys SB3 reads).

`SB3VectorEnv` turns an `UltraSpineVectorEnv` (SAME_STEP autoresets) into SB3's `VecEnv`: `step_async`
/ `step_wait`, `reset` with the seeds of `seed()` (env i gets seed + i, as SB3's DummyVecEnv), per-env
`infos` with `terminal_observation`, `TimeLimit.truncated` and `is_success`, `get_attr`, `set_attr`,
`env_method`. VecNormalize, VecMonitor and EvalCallback work on it.

`ActionModeVecEnv` applies a training config's `action_mode` (`offset`, `feedback_offset`; see
`ultra_spine_agents.controllers.action_modes`) to a whole batch, so those configs train on the native env too.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper, VecMonitor

import ultra_spine_env
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.vector import UltraSpineVectorEnv

from ..controllers.action_modes import (
    RESIDUAL_BASES,
    FeedbackOffsetAction,
    SpindleOffsetAction,
    feedback_offset_to_speed,
    offset_to_speed,
    residual_base,
)
from ..controllers.baselines import ObsLayout
from .config import TrainConfig

#: Per-env entries of SB3's infos (beside terminal_observation and TimeLimit.truncated).
SB3_INFO_KEYS = ("is_success", "tip_orientation_error", "tip_position_error")


def make_native_vec_env(
    env_id: str,
    n_envs: int,
    env_kwargs: dict | None = None,
    threads: int | None = None,
    backend: str = "mujoco",
    device: str | None = None,
) -> SB3VectorEnv:
    """`SB3VectorEnv` of `n_envs` envs of `env_id` (SAME_STEP autoresets, as SB3 expects), on the C engine or
    (`backend="warp"`) as MuJoCo Warp worlds on `device`."""
    if env_id not in ultra_spine_env.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; expected one of {list(ultra_spine_env.ENV_IDS)}")
    extra = {"threads": threads} if backend == "mujoco" else {"backend": backend, "device": device}
    venv = UltraSpineVectorEnv(
        n_envs,
        ultra_spine_env.ENV_IDS[env_id],
        autoreset_mode=AutoresetMode.SAME_STEP,
        **extra,
        **dict(env_kwargs or {}),
    )
    return SB3VectorEnv(venv)


def to_numpy(x: Any) -> Any:
    """A torch tensor (the warp backend's) as a numpy array on the host; anything else as it is."""
    return x.detach().cpu().numpy() if hasattr(x, "detach") else x


class SB3VectorEnv(VecEnv):
    """SB3's `VecEnv` over an `UltraSpineVectorEnv` (module docstring)."""

    def __init__(self, venv: UltraSpineVectorEnv):
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("SB3VectorEnv needs a vector env with autoreset_mode SAME_STEP")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.render_mode = None

    def reset(self):
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, info = self.venv.reset(seed=seeds)
        obs, info = to_numpy(obs), self._host_info(info)
        self.reset_infos = [self._env_info(info, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        obs, rewards, terminated, truncated = map(to_numpy, (obs, rewards, terminated, truncated))
        dones = terminated | truncated
        step_info = self._host_info(info.get("final_info", info))
        now_info = self._host_info(info)
        final_obs = to_numpy(info["final_obs"]) if "final_obs" in info else None
        infos = []
        for i in range(self.num_envs):
            d = self._env_info(step_info if dones[i] else now_info, i)
            d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if dones[i]:
                d["terminal_observation"] = final_obs[i]
            infos.append(d)
        return obs, rewards.astype(np.float32), dones, infos

    @staticmethod
    def _host_info(info: dict) -> dict:
        """The info keys SB3 reads, as numpy arrays."""
        return {k: to_numpy(info[k]) for k in SB3_INFO_KEYS if k in info}

    @staticmethod
    def _env_info(info: dict, i: int) -> dict:
        return {k: info[k][i].item() for k in SB3_INFO_KEYS if k in info}

    def close(self) -> None:
        self.venv.close()

    def _targets(self, indices) -> list:
        return [self.venv.plants[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: None | int | Iterable[int] = None) -> list[Any]:
        """An attribute of each env: of the vector env itself (config, dt, ...) or of each env's plant."""
        idx = list(self._get_indices(indices))
        if hasattr(self.venv, attr_name):
            return [getattr(self.venv, attr_name)] * len(idx)
        return [getattr(p, attr_name) for p in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: None | int | Iterable[int] = None) -> None:
        for p in self._targets(indices):
            setattr(p, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(p, method_name)(*method_args, **method_kwargs) for p in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


class ActionModeVecEnv(VecEnvWrapper):
    """A training config's `action_mode` over a whole batch: the policy's actions become spindle speeds
    from the last observations (`offset`: around the target's nominal angles; `feedback_offset`: a
    residual on `ik_feedback`, each env with its own integrator state)."""

    def __init__(self, venv: VecEnv, mode: str, max_offset: float, design, structure, control_dt: float):
        super().__init__(venv)
        if mode not in ("offset", *RESIDUAL_BASES):
            raise ValueError(f"action_mode must be one of {['offset', *RESIDUAL_BASES]}, got {mode!r}")
        self.mode, self.max_offset = mode, max_offset
        self.layout = ObsLayout(structure)
        self.max_step = design.max_speed * control_dt
        self.feedback = residual_base(mode)(design, structure, control_dt) if mode in RESIDUAL_BASES else None
        self._obs: np.ndarray | None = None
        self._start = np.ones(venv.num_envs, bool)

    def reset(self):
        self._obs = self.venv.reset()
        if self.feedback is not None:
            self.feedback.reset()
        self._start[:] = True
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        obs = np.asarray(self._obs, dtype=np.float64)
        if self.mode == "offset":
            speeds = offset_to_speed(obs, actions, self.layout, self.max_step, self.max_offset)
        else:
            for i in np.flatnonzero(self._start):
                self.feedback.forget(int(i))
            speeds = np.stack(
                [
                    feedback_offset_to_speed(self.feedback, o, a, self.max_offset, i)
                    for i, (o, a) in enumerate(zip(obs, actions))
                ]
            )
        self._start[:] = False
        self.venv.step_async(speeds)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs
        self._start = np.asarray(dones, bool).copy()
        return obs, rewards, dones, infos


def check_device(device: str) -> None:
    """ConfigError unless the training config's `device` exists here (a CUDA device needs torch with CUDA)."""
    if device == "cpu":
        return
    import torch

    index = int(device.partition(":")[2] or 0)
    if not torch.cuda.is_available() or index >= torch.cuda.device_count():
        raise ConfigError(
            f"device {device!r}: no such CUDA device here (torch {torch.__version__}, "
            f"{torch.cuda.device_count()} CUDA devices); set device: cpu (Warp's CPU device: slow, the same kernels)",
            key="device",
        )


def jax_threads_running() -> bool:
    """Whether JAX has started its backend, and with it its thread pool, in this process (importing JAX
    starts none; an SBX model's first array does)."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):  # another JAX: assume it runs
        return True


def make_vec_env(
    cfg: TrainConfig, n_envs: int, seed: int, monitor_dir: Path | None = None, kind: str | None = None
) -> VecEnv:
    """The vectorised training env, monitored, its envs seeded seed, seed+1, ... at the first reset; `kind`
    (default: the config's `vec_env`) is native, dummy or subproc."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    kind = kind or cfg.vec_env
    if kind in ("native", "warp"):
        if kind == "warp":
            check_device(cfg.device)
            venv = make_native_vec_env(cfg.env_id, n_envs, cfg.env_kwargs, backend="warp", device=cfg.device)
        else:
            venv = make_native_vec_env(cfg.env_id, n_envs, cfg.env_kwargs, threads=cfg.env_threads or None)
        if monitor_dir is not None:
            Path(monitor_dir).mkdir(parents=True, exist_ok=True)
        filename = None if monitor_dir is None else str(Path(monitor_dir) / "monitor.csv")
        inner = venv.venv
        venv = VecMonitor(venv, filename=filename, info_keywords=("is_success",))
        if cfg.action_mode != "speed":
            venv = ActionModeVecEnv(
                venv, cfg.action_mode, cfg.max_offset, inner.design, inner.observation_structure, inner.dt
            )
        venv.seed(seed)
        return venv
    vec_cls = SubprocVecEnv if (kind == "subproc" and n_envs > 1) else DummyVecEnv
    # Forked workers, unless JAX (an SBX algo) already runs its threads here: a fork could deadlock on them,
    # so the workers are spawned (slower to start), and import the package from the id's module prefix.
    spawn = jax_threads_running()
    kwargs = {"start_method": "spawn" if spawn else "fork"} if vec_cls is SubprocVecEnv else None
    env_id = f"ultra_spine_env:{cfg.env_id}" if spawn and vec_cls is SubprocVecEnv else cfg.env_id
    wrapper, wrapper_kwargs = None, None
    if cfg.action_mode == "offset":
        wrapper, wrapper_kwargs = SpindleOffsetAction, {"max_offset": cfg.max_offset}
    elif cfg.action_mode != "speed":
        wrapper, wrapper_kwargs = FeedbackOffsetAction, {"max_offset": cfg.max_offset, "mode": cfg.action_mode}
    return sb3_make_vec_env(
        env_id,
        n_envs=n_envs,
        seed=seed,
        env_kwargs=dict(cfg.env_kwargs),
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        vec_env_cls=vec_cls,
        vec_env_kwargs=kwargs,
        monitor_kwargs={"info_keywords": ("is_success",)},
        wrapper_class=wrapper,
        wrapper_kwargs=wrapper_kwargs,
    )
