"""What a step knows of its spines, as values: the plant's reading, the task's errors against its targets, the
action and the episode's state before the step. The reward terms, the observation's entries and the info keys
all read one `StepQuantities` (`ultra_spine_env.core`); reading a field never changes state and never calls
back into the plant or the task.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class cached_property:  # noqa: N801 - functools.cached_property, without its lock (Python < 3.12 takes one)
    """A quantity worked out on first read and kept in the instance (a non-data descriptor: later reads are plain
    attribute lookups)."""

    def __init__(self, fn: Callable[[Any], Any]):
        self.fn, self.name, self.__doc__ = fn, fn.__name__, fn.__doc__

    def __get__(self, obj: Any, cls: type | None = None) -> Any:
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


class StepQuantities:
    """Everything a step knows of n spines (the single env: n = 1), each with a leading axis n: what the reward
    terms, the observation's entries and the info keys read. Built by `core.SpineStep` from values; every field is
    a value or a pure function of the others.

    Attributes:
        n: the spines.
        action: the clipped action in [-1, 1] (spindle speed commands), (n, n_spindles).
        last_action: the action of the step before (zeros before an episode's first step), (n, n_spindles).
        steps: control steps since each spine's reset, this one included, (n,).
        spindle_angles: [rad], (n, n_spindles).
        motor_torque: torque each spindle's motor holds [N m], (n, n_spindles).
        tensions: cable tensions [N], (n, n_cables).
        qpos, qvel: the moving vertebrae's free-joint positions and velocities, (n, n-1, 7) and (n, n-1, 6).
        spindle_at_limit, motor_stalled: per spindle, (n, n_spindles) bool.
        diverged: (n,) bool: the physics diverged (`physics.MAX_VALUE`).
        rods_touch: (n,) bool: neighbouring vertebrae's rods touch.
        hardware_G: the spines' drawn coupling matrices (n, n_cables, n_spindles).
        orientation_error, position_error: the tip's errors against the target pose [rad], [m], (n,).
        tip_errors: rotation vector from the tip to the target [rad] and target centroid minus tip centroid
            [m], (n, 6).
        family_orientation_error, family_position_error: the tip's errors against the pose family pose itself
            (the target's unreachable ideal) [rad], [m], (n,).
        success: both errors under the success thresholds, (n,) bool.
        target, target_phi: the targets now [rad per gap] (n, 3) and their nominal spindle angles [rad].
        correction_map: the targets' map of a tip error to a spindle correction (n, n_spindles, 6), or None.
        memory: each carried entry's value before this step (`observation.Carry`), by entry name.
        dt: the control period [s]; tension_limit: the spine's [N]; spring_ratings: each cable's rated load [N];
            success_orientation, success_position: the task's thresholds [rad], [m]; error_scales: the
            thresholds per tip error entry (6,); inverse_thresholds: their inverses (1 / success_orientation,
            1 / success_position); max_torque: the motor's current limit [N m]; zero: 0; spindle_mean: the
            weights of a mean over the spindles (n_spindles,) (numbers as 0-d arrays of the namespace, which
            numpy operates with quicker than with floats); xp: the array namespace of the step's arrays
            (`ultra_spine_env.arrays`: numpy, or torch on the warp backend's device).
    Worked out when read: `effort`, `torque_excess`, `orientation_in_thresholds`, `position_in_thresholds`,
    `error_in_thresholds`, `worst_in_thresholds`, `action_change`, `vertebrae`, `max_tension`, `over_rating`,
    `overload`, `correction`, `carried`.
    """

    def __init__(self, constants: dict[str, Any], **fields: Any):
        d = self.__dict__
        d.update(constants)
        d.update(fields)
        d["carried"] = {}  # each carried entry's value after this step (`observation.Carry`), filled in order

    @cached_property
    def effort(self) -> Any:
        """Mean of the squared action, (n,)."""
        a = self.action
        return (a * a) @ self.spindle_mean

    @cached_property
    def torque_excess(self) -> Any:
        """Sum over spindles of max(0, |torque| - the motor's limit) [N m], (n,)."""
        xp = self.xp
        return xp.sum(xp.maximum(xp.abs(self.motor_torque) - self.max_torque, self.zero), -1)

    @cached_property
    def orientation_in_thresholds(self) -> Any:
        """orientation_error / success_orientation, (n,)."""
        return self.orientation_error * self.inverse_thresholds[0]

    @cached_property
    def position_in_thresholds(self) -> Any:
        """position_error / success_position, (n,)."""
        return self.position_error * self.inverse_thresholds[1]

    @property
    def error_in_thresholds(self) -> Any:
        """The sum of the two tip errors in units of their success thresholds."""
        return self.orientation_in_thresholds + self.position_in_thresholds

    @property
    def worst_in_thresholds(self) -> Any:
        """The larger of the two tip errors in units of their success thresholds."""
        return self.xp.maximum(self.orientation_in_thresholds, self.position_in_thresholds)

    @cached_property
    def action_change(self) -> Any:
        """Mean of the squared change of the action since the last step, (n,)."""
        change = self.action - self.last_action
        return (change * change) @ self.spindle_mean

    @cached_property
    def vertebrae(self) -> Any:
        """The moving vertebrae's 13 observed numbers (n, n-1, 13): qpos with the quaternion's w >= 0, and qvel."""
        qpos, xp = self.qpos, self.xp
        per = xp.empty((*qpos.shape[:2], 13))
        per[..., :7] = qpos
        per[..., 7:] = self.qvel
        flip = qpos[..., 3] < 0.0
        if xp.any(flip):
            per[flip, 3:7] *= -1.0
        return per

    @cached_property
    def max_tension(self) -> Any:
        """The largest cable tension of each spine [N], (n,)."""
        return self.xp.amax(self.tensions, -1)

    @cached_property
    def over_rating(self) -> Any:
        """(n, n_cables) bool: the cables whose tension is above their spring's rating (`spring_ratings` [N])."""
        return self.tensions > self.spring_ratings

    @cached_property
    def overload(self) -> Any:
        """(n,) bool: a cable's tension exceeds the spine's tension_limit."""
        return self.max_tension > self.tension_limit

    @cached_property
    def correction(self) -> Any:
        """The tip errors mapped to spindle angles [rad] (n, n_spindles) through the targets' correction maps."""
        return self.xp.sum(self.correction_map * self.tip_errors[:, None, :], -1)
