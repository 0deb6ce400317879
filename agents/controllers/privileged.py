"""Privileged controllers: they read the episode's drawn hardware, which no sensor of the spine measures.

They are experts to learn from (the distillation of `ultra_spine_agents.training.distill`, the datasets of
`ultra-spine dataset`) and a reference of what knowing the hardware is worth, never a controller for the
hardware itself. Each holds the env whose spines it drives (a single env or a vector env: spine i is the
batch's row i) and, at the first action of an episode, reads that spine's hardware there.

- `OracleFeedback` (``oracle_feedback``): `IKFeedback`'s law around the episode's oracle angles (the best
  static spindle angles of the drawn hardware, `controllers.oracle.episode_oracle`) instead of the nominal
  model's: a full-speed drive to them, the sway damping of `ik_feedback`, and by default no integral
  correction (`gain` 0: the oracle angles are already the hardware's best).
- `OracleFiltered` (``oracle_filtered``): `ik_filtered`'s law (the delay predictor, the filtered tip error)
  around the oracle angles, with the episode's true actuation delay read from the hardware: the expert of the
  lab's robot (`faults="lab"`), whose delay and sensors `oracle_feedback` meets as `ik_feedback` does. Its
  integral correction is kept (gain 1.5 [1/s]): with eyelet friction the frictionless oracle angles are off.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from ultra_spine_env.design import SpineDesign
from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.observation import ObservationStructure

from .baselines import IKFeedback
from .filtered import IKFiltered
from .oracle import episode_oracle


class OracleFeedback(IKFeedback):
    """`ik_feedback` around the episode's oracle angles (module docstring).

    Args:
        design, structure, control_dt: as `IKFeedback`'s.
        env: the env (or vector env) whose spines it drives; `from_env` sets it.
        gain: the integral correction's gain [1/s] (`IKFeedback`; 0: none).
        **kwargs: `IKFeedback`'s other settings (sway_damping [s], relinearize [rad], ...).
    """

    name = "oracle_feedback"

    def __init__(
        self,
        design: SpineDesign,
        structure: ObservationStructure,
        control_dt: float,
        env: gym.Env | gym.vector.VectorEnv | None = None,
        gain: float = 0.0,
        **kwargs: Any,
    ):
        super().__init__(design, structure, control_dt, gain=gain, **kwargs)
        self.env = env
        self._oracle_phi: dict[int, np.ndarray | None] = {}
        self._current: np.ndarray | None = None

    @classmethod
    def from_env(cls, env, **kwargs: Any) -> OracleFeedback:
        """The controller of `env` (a gym env or vector env, possibly wrapped), reading its hardware."""
        u = env.unwrapped
        kwargs.setdefault("action_curve", u.config.action_curve)
        return cls(u.design, u.observation_structure, u.dt, env=u, **kwargs)

    def reset(self) -> None:
        super().reset()
        self._oracle_phi.clear()

    def episode_angles(self, index: int) -> np.ndarray | None:
        """The oracle angles [rad] of the episode spine `index` of the env has just been reset to (None where
        forward statics found no equilibrium: the nominal angles are used then)."""
        if self.env is None:
            raise ValueError("oracle_feedback reads the env's hardware: build it with OracleFeedback.from_env(env)")
        oracle = episode_oracle(self.env, spine=index)
        return np.array(oracle.phi) if math.isfinite(oracle.orientation_error) else None

    def target_angles(self, target: np.ndarray) -> np.ndarray:
        return super().target_angles(target) if self._current is None else self._current

    def pinv_jacobian(self, target: np.ndarray) -> np.ndarray:
        if self._current is None:
            return super().pinv_jacobian(target)
        key = (*np.round(np.asarray(target, dtype=float), 9), *np.round(self._current, 9))
        cached = self._jac_cache.get(key)
        if cached is None:
            try:
                cached = self.pinv_jacobian_at(self._current, target)
            except ForwardStaticsError:  # no nominal equilibrium at the oracle angles: the target's linearisation
                cached = self.pinv_jacobian_at(IKFeedback.target_angles(self, target), target)
            self._jac_cache[key] = cached
        return cached

    def act(self, obs: np.ndarray, index: int, extra: np.ndarray | None = None) -> np.ndarray:
        if index not in self._state:  # the episode's first action (predict forgets an index at its start)
            self._oracle_phi[index] = self.episode_angles(index)
        self._current = self._oracle_phi.get(index)
        try:
            return super().act(obs, index, extra)
        finally:
            self._current = None


class OracleFiltered(OracleFeedback, IKFiltered):
    """`ik_filtered` around the episode's oracle angles, knowing the episode's actuation delay (module docstring).

    Args:
        design, structure, control_dt, env: as `OracleFeedback`'s.
        gain: the integral correction's gain [1/s] (default `ik_filtered`'s 1.5).
        **kwargs: `IKFiltered`'s other settings (filter_s [s], sway_damping [s], spindle_gain, ...).
    """

    name = "oracle_filtered"

    def __init__(self, design, structure, control_dt, env=None, gain: float = 1.5, **kwargs: Any):
        super().__init__(design, structure, control_dt, env=env, gain=gain, **kwargs)

    def act(self, obs: np.ndarray, index: int, extra: np.ndarray | None = None) -> np.ndarray:
        if index not in self._predictors and self.env is not None:  # the episode's first action: its true delay
            delay = self.env.plant.hardware.spine(index).delay
            steps = 0 if delay is None else int(round(float(delay) / self.design.timestep))
            self.known_delay = min(steps, self.delay_bound)
        return super().act(obs, index, extra)


#: The privileged controllers by name.
PRIVILEGED = {"oracle_feedback": OracleFeedback, "oracle_filtered": OracleFiltered}


def make_privileged(name: str, env: gym.Env | gym.vector.VectorEnv, **kwargs: Any) -> OracleFeedback:
    """The privileged controller called `name` for `env` (whose hardware it reads).

    Raises:
        ValueError: an unknown name.
    """
    try:
        cls = PRIVILEGED[name]
    except KeyError:
        raise ValueError(f"unknown privileged controller {name!r}; expected one of {sorted(PRIVILEGED)}") from None
    return cls.from_env(env, **kwargs)
