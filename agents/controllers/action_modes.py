"""Action modes: what a policy's action means, if not the env's spindle speeds (a training config's
`action_mode`).

`SpindleOffsetAction` (`action_mode: offset`): the policy outputs a correction of the spindle angles,
a * max_offset [rad], around the target's nominal angles phi* (observed); the wrapper drives the spindles
there at full speed with the env's own speed actions. The policy then learns only the compensation of
the mismatch, not how to drive a spindle. `FeedbackOffsetAction` (`action_mode: feedback_offset`): the
same correction added to `ik_feedback`'s command; with `action_mode: filtered_offset` to `ik_filtered`'s
(its delay predictor drives the spindles toward it: the residual of the lab's robot, `faults="lab"`).
`OffsetController` and `FeedbackOffsetController` turn a policy trained so into a controller of the plain
env (for evaluation and recording).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ultra_spine_env.env_config import EnvConfig

from .baselines import IKFeedback, ObsLayout
from .filtered import IKFiltered

#: What a policy's action can be: the env's spindle speeds, or an angle offset (the classes here).
ACTION_MODES = ("speed", "offset", "feedback_offset", "filtered_offset")
#: The residual modes and the baseline whose command each one's offset is added to.
RESIDUAL_BASES: dict[str, type[IKFeedback]] = {"feedback_offset": IKFeedback, "filtered_offset": IKFiltered}
#: Largest spindle angle correction [rad] of `SpindleOffsetAction` by default.
MAX_OFFSET = 0.3


def offset_to_speed(
    obs: np.ndarray, action: np.ndarray, layout: ObsLayout, max_step: float, max_offset: float = MAX_OFFSET
) -> np.ndarray:
    """Speed commands (..., 4) that drive the spindles toward phi* + action * max_offset [rad]."""
    obs = np.asarray(obs, dtype=np.float64)
    cmd = obs[..., layout.target_spindles] + np.clip(action, -1.0, 1.0) * max_offset
    return np.clip((cmd - obs[..., layout.spindles]) / max_step, -1.0, 1.0).astype(np.float32)


class _AngleAction(gym.Wrapper):
    """An action that the wrapper turns into the env's speed commands from the last observation."""

    def __init__(self, env: gym.Env, max_offset: float):
        super().__init__(env)
        self.max_offset = max_offset
        self._obs: np.ndarray | None = None

    def _speed(self, obs: np.ndarray, action) -> np.ndarray:
        raise NotImplementedError

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(self._speed(self._obs, action))
        self._obs = obs
        return obs, reward, terminated, truncated, info


class SpindleOffsetAction(_AngleAction):
    """Action a in [-1, 1]^4: drive the spindles toward phi* + a * max_offset [rad] at full speed."""

    def __init__(self, env: gym.Env, max_offset: float = MAX_OFFSET):
        super().__init__(env, max_offset)
        u = env.unwrapped
        self.layout = ObsLayout(u.observation_structure)
        self.max_step = u.design.max_speed * u.dt  # [rad] per step

    def _speed(self, obs, action):
        return offset_to_speed(obs, action, self.layout, self.max_step, self.max_offset)


class FeedbackOffsetAction(_AngleAction):
    """Action a in [-1, 1]^4: a residual on `ik_feedback` (`mode` feedback_offset) or `ik_filtered`
    (filtered_offset). The spindles are driven toward the baseline's command plus a * max_offset [rad]; a zero
    action is the baseline itself."""

    def __init__(self, env: gym.Env, max_offset: float = MAX_OFFSET, mode: str = "feedback_offset"):
        super().__init__(env, max_offset)
        self.feedback = residual_base(mode).from_env(env)
        self.layout = self.feedback.layout
        self.max_step = self.feedback.max_step

    def reset(self, **kwargs: Any):
        self.feedback.reset()
        return super().reset(**kwargs)

    def _speed(self, obs, action):
        return feedback_offset_to_speed(self.feedback, obs, action, self.max_offset, 0)


def residual_base(mode: str) -> type[IKFeedback]:
    """The baseline a residual action mode adds its offset to.

    Raises:
        ValueError: a mode that is no residual's.
    """
    try:
        return RESIDUAL_BASES[mode]
    except KeyError:
        raise ValueError(f"action_mode {mode!r} is no residual; expected one of {list(RESIDUAL_BASES)}") from None


def feedback_offset_to_speed(
    feedback: IKFeedback, obs: np.ndarray, action: np.ndarray, max_offset: float, index: int
) -> np.ndarray:
    """Speed commands toward the baseline's command + action * max_offset [rad] (its `act`, which updates its
    episode state)."""
    obs = np.asarray(obs, dtype=np.float64)
    extra = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * max_offset
    return feedback.act(obs, index, extra)


class FeedbackOffsetController:
    """A policy trained through `FeedbackOffsetAction` (`mode` feedback_offset or filtered_offset), as a
    controller of the plain env."""

    def __init__(self, policy, env_config: EnvConfig, max_offset: float = MAX_OFFSET, mode: str = "feedback_offset"):
        self.policy = policy
        self.name = getattr(policy, "name", "policy")
        self.mode = mode
        self.feedback = residual_base(mode).from_config(env_config)
        self.max_offset = max_offset

    def reset(self) -> None:
        self.feedback.reset()
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        if episode_start is not None and np.any(episode_start):
            self.feedback.reset()
        action, state = self.policy.predict(obs, state, episode_start, deterministic)
        if obs.ndim == 1:
            return feedback_offset_to_speed(self.feedback, obs, action, self.max_offset, 0), state
        return np.stack(
            [
                feedback_offset_to_speed(self.feedback, o, a, self.max_offset, i)
                for i, (o, a) in enumerate(zip(obs, action))
            ]
        ), state


class OffsetController:
    """A policy trained through `SpindleOffsetAction`, as a controller of the plain env."""

    def __init__(self, policy, env_config: EnvConfig, max_offset: float = MAX_OFFSET):
        from ultra_spine_env.core import design_of, observation_structure_of
        from ultra_spine_env.plant import substeps

        self.policy = policy
        self.name = getattr(policy, "name", "policy")
        design = design_of(env_config)
        self.layout = ObsLayout(observation_structure_of(design, env_config))
        self.max_step = design.max_speed * substeps(env_config.control_dt, design.timestep)[1]
        self.max_offset = max_offset

    def reset(self) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        action, state = self.policy.predict(observation, state, episode_start, deterministic)
        return offset_to_speed(observation, action, self.layout, self.max_step, self.max_offset), state
