"""One episode of a controller and its figures: `run_episode` (with the episode's oracle), `EpisodeResult`,
and `summarize` over many. An episode depends only on its seed (the env is reset with it), so the same
seed gives the same targets, start state and hardware draw to every controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from ..controllers.oracle import Oracle, episode_oracle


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
    overloaded: bool = False  # ended by a cable tension above the spine's tension_limit
    target: tuple[float, ...] = ()  # (theta_x, theta_y, psi) [rad per gap]: the same for every controller
    oracle: Oracle | None = None  # the best static angles of this episode's hardware (controllers.oracle)
    # Along the run (every step after the reset; what tracking is judged by): RMS and largest errors.
    rms_orientation_error: float = float("nan")  # [rad]
    rms_position_error: float = float("nan")  # [m]
    max_orientation_error: float = float("nan")  # [rad]
    max_position_error: float = float("nan")  # [m]
    # Springs past their rating (`info["over_rating"]`, SpineConfig.spring_ratings): the share of the steps
    # with at least one cable over its rating, and the share of all cable-steps over it.
    over_rating_steps: float = float("nan")
    over_rating_cable_steps: float = float("nan")
    extra: dict = field(default_factory=dict)

    @property
    def settling_excess(self) -> float | None:
        """Settling time beyond the oracle's travel-time bound [s] (None: not settled, or no oracle)."""
        if self.settling_time is None or self.oracle is None:
            return None
        return self.settling_time - self.oracle.travel_time

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields with units in the keys (NaN becomes None)."""
        return {
            "seed": self.seed,
            "success": self.success,
            "orientation_error_rad": _finite_or_none(self.orientation_error),
            "position_error_m": _finite_or_none(self.position_error),
            "settling_time_s": self.settling_time,
            "peak_motor_torque_Nm": _finite_or_none(self.peak_motor_torque),
            "peak_tension_N": _finite_or_none(self.peak_tension),
            "diverged": self.diverged,
            "overloaded": self.overloaded,
            "steps": self.steps,
            "family_orientation_error_rad": _finite_or_none(self.family_orientation_error),
            "target_rad": list(self.target),
            "settling_excess_s": self.settling_excess,
            "rms_orientation_error_rad": _finite_or_none(self.rms_orientation_error),
            "rms_position_error_m": _finite_or_none(self.rms_position_error),
            "max_orientation_error_rad": _finite_or_none(self.max_orientation_error),
            "max_position_error_m": _finite_or_none(self.max_position_error),
            "over_rating_steps": _finite_or_none(self.over_rating_steps),
            "over_rating_cable_steps": _finite_or_none(self.over_rating_cable_steps),
            "oracle": None if self.oracle is None else json_safe(self.oracle.to_dict()),
        }


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def json_safe(x: Any) -> Any:
    """`x` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def mean_median_p95(values: Sequence[float] | np.ndarray) -> dict[str, float | None]:
    """Mean, median and 95th percentile of the finite `values` (None where there are none)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": None, "median": None, "p95": None}
    return {"mean": float(np.mean(x)), "median": float(np.median(x)), "p95": float(np.percentile(x, 95))}


#: Evaluations of several controllers on the same episodes: {label: (summary, results in seed order)}.
Evaluations = Mapping[str, tuple[dict[str, Any], list[EpisodeResult]]]

_ORACLES: dict[tuple, Oracle] = {}


def oracle_of(env: gym.Env, seed: int) -> Oracle:
    """The oracle of the episode `env` was just reset to with `seed` (cached: the same for every controller; the key
    holds the episode's hardware too, so a robot pinned across episodes gets its own)."""
    u = env.unwrapped
    hw = u.plant.hardware.spine(0)
    offset = getattr(u.plant.hardware, "rest_offset", None)
    hardware = (
        hw.G.tobytes(),
        hw.stiffness.tobytes(),
        hw.mass_scale.tobytes(),
        None if offset is None else offset.tobytes(),
    )
    key = (repr(u.config), seed, hardware)
    if key not in _ORACLES:
        if len(_ORACLES) > 10_000:
            _ORACLES.clear()
        _ORACLES[key] = episode_oracle(env)
    return _ORACLES[key]


def run_episode(env: gym.Env, controller, seed: int, oracle: bool = True) -> EpisodeResult:
    """One episode of `controller` from `env.reset(seed=seed)` (with the episode's oracle, `oracle_of`, for a
    set-point task)."""
    if hasattr(controller, "reset"):
        controller.reset()
    obs, info = env.reset(seed=seed)
    tracking = env.unwrapped.task.tracks
    best = oracle_of(env, seed) if oracle and not tracking else None
    sq_rot = sq_pos = max_rot = max_pos = 0.0
    target = tuple(float(x) for x in info.get("target", ()))
    dt = env.unwrapped.dt
    peak_torque = float(np.max(np.abs(info["motor_torque"])))
    peak_tension = info["max_tension"]
    success_since = 0 if info["is_success"] else None
    steps = 0
    over_steps = over_cable_steps = 0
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
        over = info["over_rating"]
        over_steps += bool(over.any())
        over_cable_steps += int(over.sum())
        e_rot, e_pos = info["tip_orientation_error"], info["tip_position_error"]
        sq_rot, sq_pos = sq_rot + e_rot * e_rot, sq_pos + e_pos * e_pos
        max_rot, max_pos = max(max_rot, e_rot), max(max_pos, e_pos)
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
        overloaded=bool(info.get("overload", False)),
        target=target,
        oracle=best,
        rms_orientation_error=math.sqrt(sq_rot / steps) if not info["diverged"] else float("nan"),
        rms_position_error=math.sqrt(sq_pos / steps) if not info["diverged"] else float("nan"),
        max_orientation_error=max_rot if not info["diverged"] else float("nan"),
        max_position_error=max_pos if not info["diverged"] else float("nan"),
        over_rating_steps=over_steps / steps if not info["diverged"] else float("nan"),
        over_rating_cable_steps=over_cable_steps / (steps * info["over_rating"].size)
        if not info["diverged"]
        else float("nan"),
    )


def summarize(results: list[EpisodeResult]) -> dict[str, Any]:
    """Success rate (of all episodes, and of the oracle's reachable ones), mean/median/95th percentile of
    the final errors [rad, m], of the settling time [s] and of its excess over the oracle's travel-time
    bound [s] (over the episodes that settled), peak motor torque [N m] and cable tension [N] (the
    largest over all episodes), and the number of episodes that diverged or overloaded a cable.

    Errors of diverged episodes are NaN and left out of the statistics (`finite_episodes` counts the
    rest); statistics of no value are None.
    """
    if not results:
        raise ValueError("summarize needs at least one episode")
    rot = np.array([r.orientation_error for r in results])
    pos = np.array([r.position_error for r in results])
    ok = np.isfinite(rot)
    settle = np.array([r.settling_time for r in results if r.settling_time is not None], dtype=float)
    with_oracle = [r for r in results if r.oracle is not None]
    reachable = [r for r in with_oracle if r.oracle.reachable]
    excess = np.array([r.settling_excess for r in with_oracle if r.settling_excess is not None], dtype=float)
    return {
        "episodes": len(results),
        "success_rate": float(np.mean([r.success for r in results])),
        "reachable_episodes": len(reachable) if with_oracle else None,
        "success_reachable": float(np.mean([r.success for r in reachable])) if reachable else None,
        "settling_excess_s": {**mean_median_p95(excess), "settled_episodes": int(excess.size)},
        "rms_orientation_error_rad": mean_median_p95([r.rms_orientation_error for r in results]),
        "rms_position_error_m": mean_median_p95([r.rms_position_error for r in results]),
        "max_orientation_error_rad": mean_median_p95([r.max_orientation_error for r in results]),
        "max_position_error_m": mean_median_p95([r.max_position_error for r in results]),
        "orientation_error_rad": mean_median_p95(rot),
        "position_error_m": mean_median_p95(pos),
        "settling_time_s": {**mean_median_p95(settle), "settled_episodes": int(settle.size)},
        "peak_motor_torque_Nm": float(np.nanmax([r.peak_motor_torque for r in results])),
        "peak_tension_N": float(np.nanmax([r.peak_tension for r in results])),
        "over_rating_steps": mean_median_p95([r.over_rating_steps for r in results]),
        "over_rating_cable_steps": mean_median_p95([r.over_rating_cable_steps for r in results]),
        "diverged": int(np.sum([r.diverged for r in results])),
        "overloaded": int(np.sum([r.overloaded for r in results])),
        "finite_episodes": int(ok.sum()),
    }
