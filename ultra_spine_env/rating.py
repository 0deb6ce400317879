"""The springs' rating in the reward: the `over_rating` reward term (off unless the env config weights it).

A spring loaded past its rated load yields (docs/design.md §2; `info["over_rating"]` flags each cable above
its rating, the spine config's `spring_rating` / `spring_ratings`). The term is minus the overload at the
rating, each cable's tension above its rating in units of that rating, summed over the cables:

    over_rating = -sum_c max(0, T_c - r_c) / r_c

0 while every spring is within its rating; -0.1 for one cable 10 % over. Use it with a weight:

    env = gym.make("UltraSpine/Bend-v2", spine="rated", reward={"over_rating": 1.0, ...})

(`reward` replaces the config's mapping, so name the other terms too). It is registered on `PoseTask` (every
set-point and tracking task) when this module is imported; `load_env_config` imports it for a config whose
`reward` names it, so naming it is all a config needs.
"""

from __future__ import annotations

from typing import Any


def over_rating(q: Any) -> Any:
    """Minus the cables' tension above their springs' rating, in units of the rating, summed over cables
    (q: `ultra_spine_env.tasks.StepQuantities`; (n,) over its spines)."""
    xp = q.xp
    ratings = q.spring_ratings
    excess = xp.maximum(q.tensions - ratings, 0.0) / ratings
    return -xp.sum(excess, -1)


def register() -> None:
    """Register `over_rating` as the reward term of that name on `PoseTask` (and the tasks derived from it)."""
    from .tasks import PoseTask

    if PoseTask.reward_terms.get("over_rating") is not over_rating:
        PoseTask.reward_term("over_rating")(over_rating)


register()
