"""What every task shares: reward terms as named functions, termination and truncation, tip pose errors.

A task owns its target (or reference), its observation entries, its reward terms, success, termination,
truncation and the episode's length; it reads the step's `StepQuantities` (`ultra_spine_env.quantities`),
never the plant or MuJoCo. Reward terms are plain functions of a `StepQuantities`, registered by name on a
task class; the env config's `reward` mapping gives each term its weight, and reward = sum of weight * term
in the order of that mapping.

Add a term:

    from ultra_spine_env.tasks import PoseTask

    @PoseTask.reward_term("spindle_travel")
    def spindle_travel(q):
        return -np.abs(q.spindle_angles).sum(axis=-1)

    env = gym.make("UltraSpine/Bend-v3", reward={"spindle_travel": 0.1})

A term gets arrays with a leading batch axis: of one spine (n = 1) from the single env, of N from the
vector env. Write it with numpy along the last axis and it serves both; write it with `q.xp` (the step's
array namespace, `ultra_spine_env.arrays`: numpy, or torch on the warp backend's device) and it serves the
warp backend too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar

from ..arrays import NUMPY
from ..config import did_you_mean
from ..errors import ConfigError
from ..quantities import StepQuantities
from ..rotations import quat_log_batch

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
    """exp(-(e_rot / success_orientation + e_pos / success_position)): 1 at the target, steepest there."""
    return q.xp.exp(-q.error_in_thresholds)


def precision_worst(q: StepQuantities):
    """exp(-max(e_rot / success_orientation, e_pos / success_position)): the precision of the worse of the two
    errors, the one that success waits for. With four spindles and gear ratios that are off, the tip cannot
    null both errors; `precision` pays for their sum, so it can rest where one error is well within its
    threshold and the other is just outside. This term pays for whichever error is worse, so it rises along
    the success test's own boundary."""
    return q.xp.exp(-q.worst_in_thresholds)


def over_rating(q: StepQuantities):
    """Minus the cables' tension above their springs' rating, in units of the rating, summed over the cables:
    -sum_c max(0, T_c - r_c) / r_c (the spine config's `spring_rating` / `spring_ratings`), 0 while every spring is
    within its rating, -0.1 for one cable 10 % over (off unless a config weights it: a spring past its rated load
    yields; `info["over_rating"]` flags each cable)."""
    xp = q.xp
    ratings = q.spring_ratings
    return -xp.sum(xp.maximum(q.tensions - ratings, q.zero) / ratings, -1)


class Task:
    """Base of the tasks: the reward-term registry and the reward's weighted sum."""

    name: ClassVar[str] = "task"
    #: Whether the task follows a reference that moves along the episode (the one answer to "is this tracking?").
    tracks: ClassVar[bool] = False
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

    def __init__(self, weights: Mapping[str, float], episode_steps: int | None = None):
        unknown = sorted(set(weights) - set(self.reward_terms))
        if unknown:
            raise ConfigError(
                f"unknown reward term(s) {unknown}{did_you_mean(unknown[0], self.reward_terms)}; task {self.name!r} "
                f"has {sorted(self.reward_terms)}",
                key=f"reward.{unknown[0]}",
            )
        for k, w in weights.items():
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not (0.0 <= w <= 1e6):
                raise ConfigError(f"weight {w!r} is out of range, expected a number in [0, 1e6]", key=f"reward.{k}")
        #: (name, weight, function) of the terms in use, in the config's order.
        self.terms = tuple((k, float(w), self.reward_terms[k]) for k, w in weights.items())
        xp = getattr(self, "xp", NUMPY)
        self._weighted = tuple((xp.asarray(w), fn) for _, w, fn in self.terms)  # weights as 0-d arrays (quicker)
        self.term_names = tuple(k for k, _, _ in self.terms)
        self.info_keys = tuple(f"reward_{k}" for k in self.term_names)
        #: The episode's length in control steps, at which it is truncated (None: no end).
        self.episode_steps = episode_steps

    def reward(self, q: StepQuantities) -> tuple[Any, list]:
        """(reward, [weight * term, ...] in `term_names` order); sums in that order."""
        values = [w * fn(q) for w, fn in self._weighted]
        total = values[0] if values else 0.0
        for v in values[1:]:
            total = total + v
        return total, values

    def terminated(self, q: StepQuantities) -> Any:
        """(n,) bool: the episodes that end here: the physics diverged, or a cable's tension passed the spine's
        tension_limit."""
        return q.diverged | q.overload

    def truncated(self, q: StepQuantities, terminated: Any) -> Any:
        """(n,) bool: the episodes cut short at their length (`episode_steps`), unless they ended anyway."""
        if self.episode_steps is None:
            return q.xp.zeros(q.n, bool)
        return (q.steps >= self.episode_steps) & ~terminated


Task.reward_terms = {
    "orientation": orientation,
    "position": position,
    "effort": effort,
    "action_rate": action_rate,
    "torque": torque,
    "success": success,
    "precision": precision,
    "precision_worst": precision_worst,
    "over_rating": over_rating,
}


def _subclasses(cls: type) -> list[type]:
    out = []
    for sub in cls.__subclasses__():
        out.append(sub)
        out.extend(_subclasses(sub))
    return out


# --- tip pose errors ---
def tip_errors(q_tip: Any, p_tip: Any, ref_E: Any, ref_p: Any, xp: Any = NUMPY) -> tuple[Any, ...]:
    """Tip errors of n spines, tips q (n, 4) (quaternions w x y z), p (n, 3) [m], against two references each
    (the target pose's top vertebra and the family pose's), given as their `rotations.quat_error_matrix` (n, 2,
    4, 4) and centroids (n, 2, 3): orientation and position errors [rad, m] (n,), rotation vector + position
    difference (n, 6) against the first, and the two errors against the second; arrays of the namespace `xp`
    (`ultra_spine_env.arrays`), base frame.

    The rotation vector is that of q_ref * conj(q_tip), the error rotation taken in the base frame (the rotation
    vector of R_tip^T R_ref expressed in the base frame is the same)."""
    rotvec, angle = quat_log_batch((ref_E @ q_tip[:, None, :, None])[..., 0], xp)
    dpos = ref_p - p_tip[:, None]
    dist = xp.sqrt(xp.sum(dpos * dpos, -1))
    errors = xp.concatenate([rotvec[:, 0], dpos[:, 0]], axis=1)
    return angle[:, 0], dist[:, 0], errors, angle[:, 1], dist[:, 1]
