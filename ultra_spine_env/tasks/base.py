"""What every task shares: reward terms as named functions, the quantities they read, tip pose errors.

A task owns its target (or reference), its observation entries, its reward terms, success and
termination; it reads the plant, never MuJoCo. Reward terms are plain functions of a
`StepQuantities`, registered by name on a task class; the env config's `reward` mapping gives each
term its weight, and reward = sum of weight * term in the order of that mapping.

Add a term:

    from ultra_spine_env.tasks import PoseTask

    @PoseTask.reward_term("spindle_travel")
    def spindle_travel(q):
        return -np.abs(q.spindle_angles).sum(axis=-1)

    env = gym.make("UltraSpine/Bend-v0", reward={"spindle_travel": 0.1})

A term gets floats and arrays of one env from the single env, and arrays with a leading batch axis
from the vector env: write it with numpy along the last axis and it serves both.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ConfigError
from ..rotations import log_map


@dataclass
class StepQuantities:
    """What a reward term may read after a step (single env: floats and (k,) arrays; vector env: (N,)
    and (N, k) arrays).

    Attributes:
        action: the clipped action in [-1, 1] (spindle speed commands).
        effort: mean of the squared action.
        spindle_angles: [rad].
        motor_torque: torque each spindle's motor holds [N m].
        torque_excess: sum over spindles of max(0, |torque| - the motor's limit) [N m].
        orientation_error: angle of the rotation from the top vertebra to the target's [rad].
        position_error: distance from the top vertebra's centroid to the target's [m].
        success: whether both errors are under the success thresholds.
        obs: the observation before noise (float64; `observation_structure` names its slices).
        orientation_in_thresholds, position_in_thresholds: orientation_error / success_orientation and
            position_error / success_position; their sum is `error_in_thresholds`, their larger
            `worst_in_thresholds` (below 1 when the step is a success, up to the rounding of the thresholds'
            inverses), each worked out only when a term reads it.
        action_change: mean of the squared change of the action since the last step (the action before
            an episode's first step counts as zeros).
    """

    action: Any
    effort: Any
    spindle_angles: Any
    motor_torque: Any
    torque_excess: Any
    orientation_error: Any
    position_error: Any
    success: Any
    obs: Any
    orientation_in_thresholds: Any = 0.0
    position_in_thresholds: Any = 0.0
    action_change: Any = 0.0

    @property
    def error_in_thresholds(self) -> Any:
        """The sum of the two tip errors in units of their success thresholds."""
        return self.orientation_in_thresholds + self.position_in_thresholds

    @property
    def worst_in_thresholds(self) -> Any:
        """The larger of the two tip errors in units of their success thresholds."""
        return np.maximum(self.orientation_in_thresholds, self.position_in_thresholds)


RewardTerm = Callable[[StepQuantities], Any]


def orientation(q: StepQuantities):
    """Minus the tip orientation error [rad]."""
    return -q.orientation_error


def position(q: StepQuantities):
    """Minus the tip position error [m]."""
    return -q.position_error


def effort(q: StepQuantities):
    """Minus the mean squared action."""
    return -q.effort


def action_rate(q: StepQuantities):
    """Minus the mean squared change of the action since the last step: a cost on commands that swing from
    step to step (hunting about the target) rather than on commands as such (`effort`)."""
    return -q.action_change


def torque(q: StepQuantities):
    """Minus the motor torque above the limit, summed over spindles [N m]."""
    return -q.torque_excess


def success(q: StepQuantities):
    """1 while the tip is within the success thresholds, else 0."""
    return 1.0 * q.success


def precision(q: StepQuantities):
    """exp(-(e_rot / success_orientation + e_pos / success_position)): 1 at the target, steepest there.
    A float for one env (as the other terms), an array over a vector env's batch; numpy's exp in both,
    so the two agree bit for bit."""
    value = np.exp(-q.error_in_thresholds)
    return float(value) if np.ndim(value) == 0 else value


def precision_worst(q: StepQuantities):
    """exp(-max(e_rot / success_orientation, e_pos / success_position)): the precision of the worse of the two
    errors, the one that success waits for. With four spindles and gear ratios that are off, the tip cannot
    null both errors; `precision` pays for their sum, so it can rest where one error is well within its
    threshold and the other is just outside. This term pays for whichever error is worse, so it rises along
    the success test's own boundary."""
    value = np.exp(-q.worst_in_thresholds)
    return float(value) if np.ndim(value) == 0 else value


class Task:
    """Base of the tasks: the reward-term registry and the reward's weighted sum."""

    name: ClassVar[str] = "task"
    #: Registered reward terms of this task class, by name (each class has its own dict).
    reward_terms: ClassVar[dict[str, RewardTerm]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.reward_terms = dict(cls.reward_terms)  # a subclass starts with its parent's terms

    @classmethod
    def reward_term(cls, name: str) -> Callable[[RewardTerm], RewardTerm]:
        """Decorator: register `fn(q: StepQuantities)` as the reward term `name` of this task (and its subclasses
        defined later); give it a weight in the env config's `reward` mapping to use it."""
        if not name.isidentifier():
            raise ValueError(f"a reward term's name must be an identifier, got {name!r}")

        def register(fn: RewardTerm) -> RewardTerm:
            cls.reward_terms[name] = fn
            for sub in _subclasses(cls):
                sub.reward_terms.setdefault(name, fn)
            return fn

        return register

    def __init__(self, weights: Mapping[str, float]):
        unknown = sorted(set(weights) - set(self.reward_terms))
        if unknown:
            raise ConfigError(
                f"unknown reward term(s) {unknown}; task {self.name!r} has {sorted(self.reward_terms)}",
                key=f"reward.{unknown[0]}",
            )
        for k, w in weights.items():
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not (0.0 <= w <= 1e6):
                raise ConfigError(f"weight {w!r} is out of range, expected a number in [0, 1e6]", key=f"reward.{k}")
        #: (name, weight, function) of the terms in use, in the config's order.
        self.terms = tuple((k, float(w), self.reward_terms[k]) for k, w in weights.items())
        self.term_names = tuple(k for k, _, _ in self.terms)
        self.info_keys = tuple(f"reward_{k}" for k in self.term_names)

    def reward(self, q: StepQuantities) -> tuple[Any, list]:
        """(reward, [weight * term, ...] in `term_names` order); sums in that order."""
        values = [w * fn(q) for _, w, fn in self.terms]
        total = values[0] if values else 0.0
        for v in values[1:]:
            total = total + v
        return total, values


Task.reward_terms = {
    "orientation": orientation,
    "position": position,
    "effort": effort,
    "action_rate": action_rate,
    "torque": torque,
    "success": success,
    "precision": precision,
    "precision_worst": precision_worst,
}


def _subclasses(cls: type) -> list[type]:
    out = []
    for sub in cls.__subclasses__():
        out.append(sub)
        out.extend(_subclasses(sub))
    return out


# --- tip pose errors ---
def pose_errors(R_tip: np.ndarray, p_tip: np.ndarray, refs: tuple[np.ndarray, np.ndarray, list]) -> list[tuple]:
    """Tip errors against two top-vertebra references at once, refs = (R (2, 3, 3), p (2, 3), p as lists),
    in scalar code after one matrix product: per reference (angle [rad], distance [m], rotation vector
    tip -> reference [rad] and position difference [m] as one list of 6), base frame.

    The rotation vector of R_tip^T R_ref, expressed in the base frame, equals that of R_ref R_tip^T
    (the error rotation taken in the base frame), which is what is computed here.
    """
    out = []
    px, py, pz = p_tip.tolist()
    for E, (qx, qy, qz) in zip((refs[0] @ R_tip.T).tolist(), refs[2]):
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = E
        dx, dy, dz = qx - px, qy - py, qz - pz
        # rotations.log_map, inline
        angle = math.acos(min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) / 2.0)))
        if angle < 1e-7:
            scale = 0.5
        elif math.pi - angle < 1e-6:
            scale = None
        else:
            scale = angle / (2.0 * math.sin(angle))
        if scale is None:
            rx, ry, rz = log_map(np.array(E)).tolist()
        else:
            rx, ry, rz = (r21 - r12) * scale, (r02 - r20) * scale, (r10 - r01) * scale
        out.append(
            (math.sqrt(rx * rx + ry * ry + rz * rz), math.sqrt(dx * dx + dy * dy + dz * dz), [rx, ry, rz, dx, dy, dz])
        )
    return out


def pose_error(R_tip: np.ndarray, p_tip: np.ndarray, R_ref: np.ndarray, p_ref: np.ndarray):
    """Tip errors against one top-vertebra reference (R_ref (3, 3), p_ref (3,)): (angle [rad], distance
    [m], rotation vector tip -> reference in the base frame [rad], position difference [m])."""
    rotvec = log_map(R_ref @ R_tip.T)
    dpos = p_ref - p_tip
    return math.sqrt(rotvec @ rotvec), math.sqrt(dpos @ dpos), rotvec, dpos
