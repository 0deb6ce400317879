"""Paired, seeded evaluation of controllers (baselines or SB3 policies) on an env id.

Every controller meets the same targets and start states: episode i is reset with seed + i.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ultra_spine_env  # noqa: F401  (registers the ids)
from ultra_spine_env.errors import CheckpointError

#: Seeds of held-out evaluation episodes start here (training uses small seeds).
EVAL_SEED = 1_000_000


@dataclass
class EpisodeResult:
    """The final errors and peaks of one episode."""

    seed: int
    success: bool
    orientation_error: float  # [rad] at the last step
    position_error: float  # [m] at the last step
    settling_time: float | None  # [s] from which the episode stayed successful to its end, None if never
    peak_motor_torque: float  # [N m]
    peak_tension: float  # [N]
    diverged: bool
    steps: int
    family_orientation_error: float = float("nan")  # [rad] against the pose family pose itself
    extra: dict = field(default_factory=dict)


class SB3Policy:
    """An SB3 model with the observation normalisation it was trained with."""

    def __init__(self, model, obs_rms=None, clip_obs: float = 10.0, epsilon: float = 1e-8):
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.name = "policy"

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_rms is None:
            return obs
        return np.clip(
            (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon), -self.clip_obs, self.clip_obs
        ).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.model.predict(self.normalize(np.asarray(observation)), state, episode_start, deterministic)

    def reset(self) -> None:
        pass


def load_policy(path: str | Path) -> SB3Policy:
    """Load an SB3 model zip and the `vecnormalize.pkl` beside it (if any).

    Raises:
        CheckpointError: the file is missing or not a readable SB3 model.
    """
    from stable_baselines3 import PPO, SAC, TD3

    path = Path(path)
    if path.is_dir():
        path = path / "model.zip"
    if not path.is_file():
        raise CheckpointError(f"no policy file at {path}")
    model = None
    errors = []
    for cls in (SAC, PPO, TD3):
        try:
            model = cls.load(path, device="cpu")
            break
        except Exception as err:  # noqa: BLE001 - try the next algorithm, report all below
            errors.append(f"{cls.__name__}: {type(err).__name__}: {err}")
    if model is None:
        raise CheckpointError(f"{path} is not a readable SB3 model ({'; '.join(errors)[:500]})")
    obs_rms, clip_obs, eps = None, 10.0, 1e-8
    for candidate in (path.with_name(path.stem + "_vecnormalize.pkl"), path.with_name("vecnormalize.pkl")):
        if candidate.is_file():
            try:
                with candidate.open("rb") as fh:
                    vn = pickle.load(fh)
            except Exception as err:  # noqa: BLE001
                raise CheckpointError(f"normalisation stats {candidate} are unreadable: {err}") from None
            obs_rms, clip_obs, eps = vn.obs_rms, vn.clip_obs, vn.epsilon
            break
    policy = SB3Policy(model, obs_rms, clip_obs, eps)
    policy.name = path.stem if path.stem != "model" else path.parent.name
    return policy


def run_episode(env: gym.Env, controller, seed: int) -> EpisodeResult:
    """One episode of `controller` from `env.reset(seed=seed)`."""
    if hasattr(controller, "reset"):
        controller.reset()
    obs, info = env.reset(seed=seed)
    dt = env.unwrapped.dt
    peak_torque = float(np.max(np.abs(info["motor_torque"])))
    peak_tension = info["max_tension"]
    success_since = 0 if info["is_success"] else None
    steps = 0
    episode_start = np.array([True])
    while True:
        action, _ = controller.predict(obs, None, episode_start, True)
        episode_start = np.array([False])
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        if info["diverged"]:
            break
        peak_torque = max(peak_torque, float(np.max(np.abs(info["motor_torque"]))))
        peak_tension = max(peak_tension, info["max_tension"])
        if info["is_success"]:
            success_since = steps if success_since is None else success_since
        else:
            success_since = None
        if terminated or truncated:
            break
    return EpisodeResult(
        seed=seed,
        success=bool(info["is_success"]),
        orientation_error=float(info["tip_orientation_error"]),
        position_error=float(info["tip_position_error"]),
        settling_time=None if success_since is None else success_since * dt,
        peak_motor_torque=peak_torque,
        peak_tension=float(peak_tension),
        diverged=bool(info["diverged"]),
        steps=steps,
        family_orientation_error=float(info.get("family_orientation_error", float("nan"))),
    )


def summarize(results: list[EpisodeResult]) -> dict[str, Any]:
    """Success rate, mean/median/95th percentile of the final errors, settling time, peaks."""
    rot = np.array([r.orientation_error for r in results])
    pos = np.array([r.position_error for r in results])
    ok = np.isfinite(rot)
    settle = [r.settling_time for r in results if r.settling_time is not None]

    def stats(x):
        x = x[np.isfinite(x)]
        if x.size == 0:
            return {"mean": None, "median": None, "p95": None}
        return {"mean": float(np.mean(x)), "median": float(np.median(x)), "p95": float(np.percentile(x, 95))}

    return {
        "episodes": len(results),
        "success_rate": float(np.mean([r.success for r in results])),
        "orientation_error_rad": stats(rot),
        "position_error_m": stats(pos),
        "settling_time_s": {"mean": float(np.mean(settle)) if settle else None, "settled_episodes": len(settle)},
        "peak_motor_torque_Nm": float(np.max([r.peak_motor_torque for r in results])),
        "peak_tension_N": float(np.max([r.peak_tension for r in results])),
        "diverged": int(np.sum([r.diverged for r in results])),
        "finite_episodes": int(ok.sum()),
    }


def evaluate(
    controller,
    env_id: str,
    episodes: int,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[dict[str, Any], list[EpisodeResult]]:
    """Run `episodes` paired episodes (seeds seed, seed+1, ...) and summarise them."""
    env = gym.make(env_id, **(env_kwargs or {}))
    results = []
    try:
        for i in range(episodes):
            results.append(run_episode(env, controller, seed + i))
            if progress is not None:
                progress(1)
    finally:
        env.close()
    return summarize(results), results
