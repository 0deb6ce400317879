"""Tasks: what the spine is asked to do (targets, observation entries, reward terms, success, the episode's end).

| task | targets | class |
|---|---|---|
| `bend` | (theta_x, theta_y) per gap, psi = 0 | `PoseTask` |
| `bend_twist` | (theta_x, theta_y, psi) per gap | `PoseTask` |
| `track`, `track_twist` | a reference (theta_x, theta_y[, psi])(t) to follow | `TrackTask` |

Each task holds the targets of N spines (N = 1 for one env) over a leading axis, and owns their success
thresholds, whether it tracks a moving reference (`Task.tracks`), termination, truncation and the episode's
length. `TASKS` is the one registry of task names (the env config's `task` takes its keys).
"""

from __future__ import annotations

from ..errors import ConfigError
from ..quantities import StepQuantities
from .base import Task, tip_errors
from .pose import PoseTask
from .track import TrackTask

__all__ = ["PoseTask", "StepQuantities", "TASKS", "Task", "TrackTask", "task_class", "tip_errors"]

#: The task class of each `task` name of an env config.
TASKS: dict[str, type[PoseTask]] = {
    "bend": PoseTask,
    "bend_twist": PoseTask,
    "track": TrackTask,
    "track_twist": TrackTask,
}


def task_class(name: str) -> type[PoseTask]:
    """The class of the task `name` (an env config's `task`)."""
    try:
        return TASKS[name]
    except KeyError:
        raise ConfigError(f"unknown task {name!r}; expected one of {sorted(TASKS)}", key="task") from None
