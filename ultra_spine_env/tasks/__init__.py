"""Tasks: what the spine is asked to do (targets, observation entries, reward terms, success).

| task | targets |
|---|---|
| `bend` | (theta_x, theta_y) per gap, psi = 0 |
| `bend_twist` | (theta_x, theta_y, psi) per gap |
| `track`, `track_twist` | a reference (theta_x, theta_y[, psi])(t) to follow (`TrackTask`) |
"""

from __future__ import annotations

from ..env_config import EnvConfig
from ..errors import ConfigError
from ..plant import SpineDesign
from .base import StepQuantities, Task, pose_error, pose_errors
from .pose import PoseTask, PoseTaskBatch
from .track import TrackTask, TrackTaskBatch

__all__ = [
    "PoseTask",
    "PoseTaskBatch",
    "StepQuantities",
    "Task",
    "make_task",
    "make_task_batch",
    "pose_error",
    "pose_errors",
]


def make_task_batch(tasks: list[Task]):
    """The stacked form of a vector env's tasks (`PoseTaskBatch`, `TrackTaskBatch`)."""
    return TrackTaskBatch(tasks) if isinstance(tasks[0], TrackTask) else PoseTaskBatch(tasks)


def make_task(design: SpineDesign, config: EnvConfig) -> Task:
    """The task named by `config.task`, on `design`."""
    w = config.workspace
    if config.is_tracking:
        for key in ("observe_spindle_correction", "observe_correction_integral"):
            if getattr(config, key):
                raise ConfigError(f"{key} is for the set-point tasks (bend, bend_twist), not a tracking task", key=key)
        t = config.track
        return TrackTask(
            design,
            config.task,
            w.theta_max,
            w.psi_max,
            config.success_orientation,
            config.success_position,
            config.reward,
            control_dt=config.control_dt,
            steps=int(round(t.duration / config.control_dt)),
            profile=t.profile,
            waypoints=t.waypoints,
            bend_amplitude=t.bend_amplitude,
            max_speed_fraction=t.max_speed_fraction,
            knot_spacing=t.knot_spacing,
            preview=tuple(t.preview),
        )
    return PoseTask(
        design,
        config.task,
        w.theta_max,
        w.psi_max,
        config.success_orientation,
        config.success_position,
        config.reward,
        spindle_correction=config.observe_spindle_correction,
        correction_integral=config.observe_correction_integral,
    )
