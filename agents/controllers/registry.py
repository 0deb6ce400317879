"""The model-based baselines by name: what `--controller NAME`, the evaluation's specs and DAgger's teachers take."""

from __future__ import annotations

import gymnasium as gym

from .baselines import IKAdaptive, IKFeedback, IKOpenLoop, ModelSource, ZeroController, _Baseline
from .filtered import IKFiltered

BASELINES: dict[str, type[_Baseline]] = {
    "ik_open_loop": IKOpenLoop,
    "ik_feedback": IKFeedback,
    "ik_filtered": IKFiltered,
    "ik_adaptive": IKAdaptive,
    "zero": ZeroController,
}


def make_baseline(name: str, env: gym.Env, model: ModelSource = None) -> _Baseline:
    """The baseline called `name` for `env`: on the env's nominal design, or on the hardware `model` (a hardware
    file's path, a `HardwareSpec` or a `CalibratedDesign`: `baselines.internal_model`).

    Raises:
        ValueError: an unknown name (naming the known ones).
    """
    try:
        cls = BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; expected one of {sorted(BASELINES)}") from None
    return cls.from_env(env, model)
