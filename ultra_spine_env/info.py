"""A step's info: every key declared once (`INFO_KEYS`) with its unit, content, the `StepQuantities` attribute it
reports and what a diverged step reports instead; the docs' table is generated from it
(`info_keys_markdown`, docs/environments.md; a test keeps the two equal).

Add a key: one `InfoKey` in `INFO_KEYS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

NAN = math.nan
#: `InfoKey.on_divergence`: the value is reported as computed.
KEEP = "keep"


@dataclass(frozen=True)
class InfoKey:
    """One key of a step's info: what it holds, its unit, the `StepQuantities` attribute it reports (arrays over
    the spines; `copy` for an attribute that is the plant's or the task's own array) and what a diverged step
    reports instead (`KEEP`: the value as computed)."""

    name: str
    unit: str
    doc: str
    quantity: str
    on_divergence: Any = KEEP
    copy: bool = False


#: The info keys of every step, beside the reward terms' `reward_<term>` (0 on a diverged step).
INFO_KEYS = (
    InfoKey(
        "tip_orientation_error",
        "rad",
        "angle of the rotation from the top vertebra to the target's",
        "orientation_error",
        NAN,
    ),
    InfoKey(
        "tip_position_error", "m", "distance from the top vertebra's centroid to the target's", "position_error", NAN
    ),
    InfoKey(
        "family_orientation_error",
        "rad",
        "the tip's orientation error against the pose family pose itself (the target's unreachable ideal)",
        "family_orientation_error",
        NAN,
    ),
    InfoKey(
        "family_position_error",
        "m",
        "the tip's position error against the pose family pose",
        "family_position_error",
        NAN,
    ),
    InfoKey(
        "motor_torque", "N m", "the load torque each spindle's motor holds, per spindle", "motor_torque", 0.0, True
    ),
    InfoKey("is_success", "-", "both tip errors under the success thresholds", "success", False),
    InfoKey("diverged", "-", "the physics diverged (the episode ends; the observation is the last one)", "diverged"),
    InfoKey(
        "overload", "-", "a cable's tension exceeds the spine's tension_limit (the episode ends)", "overload", False
    ),
    InfoKey("max_tension", "N", "the largest cable tension", "max_tension", NAN),
    InfoKey(
        "over_rating",
        "-",
        "per cable (tendon order): its tension above its spring's rated load (the spine config's spring_rating: "
        "the paper's Table 3, 31.3 N)",
        "over_rating",
        False,
    ),
    InfoKey("spindle_angles", "rad", "the spindle angles, layout order", "spindle_angles", copy=True),
    InfoKey("spindle_at_limit", "-", "per spindle: its angle reached a travel limit", "spindle_at_limit", copy=True),
    InfoKey("motor_stalled", "-", "per spindle: the motor stalled against its load", "motor_stalled", copy=True),
    InfoKey("rods_touch", "-", "rods of neighbouring vertebrae touch", "rods_touch", False),
    InfoKey(
        "target", "rad", "the target (theta_x, theta_y, psi) per gap now (a reference's value now)", "target", copy=True
    ),
)


def info_keys_markdown() -> str:
    """Every key of a step's info as a Markdown table (docs/environments.md holds it; a test keeps the two
    equal): each `InfoKey` with its unit, content and what a diverged step reports, then the reward terms'
    `reward_<term>` (the terms every task has: `Task`'s own)."""
    from .tasks.base import Task

    def diverged(value: Any) -> str:
        if value is KEEP:
            return "as computed"
        if isinstance(value, float) and math.isnan(value):
            return "NaN"
        return "false" if value is False else repr(value)

    lines = ["| key | unit | content | on a diverged step |", "|---|---|---|---|"]
    for k in INFO_KEYS:
        lines.append(f"| `{k.name}` | {k.unit} | {k.doc} | {diverged(k.on_divergence)} |")
    terms = sorted(Task.reward_terms)
    lines.append(
        "| `reward_<term>` | - | weight * term of each reward term the env config weights (of "
        f"{', '.join(f'`{t}`' for t in terms)}); they sum to the reward | 0.0 |"
    )
    return "\n".join(lines)


def step_infos(q: Any, term_names: tuple[str, ...], terms: list, xp: Any) -> dict[str, Any]:
    """The info of n spines (arrays over them) from their quantities `q` and their weighted reward terms `terms`
    (in `term_names` order, each `reward_<term>`); a key of `InfoKey.copy` is a copy (its quantity is an array
    that the next step overwrites)."""
    n = q.n
    info = {f"reward_{k}": per_spine(v, n, xp) for k, v in zip(term_names, terms)}
    for key in INFO_KEYS:
        v = getattr(q, key.quantity)
        info[key.name] = xp.copy(v) if key.copy else v
    return info


def per_spine(value: Any, n: int, xp: Any) -> Any:
    """A reward or a weighted reward term (weight * term: a new array, or one number for all spines) as a float64
    array (n,)."""
    if getattr(value, "dtype", None) == xp.float64 and tuple(value.shape) == (n,):
        return value
    v = xp.array(value, dtype=xp.float64)
    return v if tuple(v.shape) == (n,) else xp.full(n, v)


def on_divergence(info: dict[str, Any], diverged: Any, term_names: tuple[str, ...], xp: Any) -> None:
    """Replace, in place, the diverged spines' (mask `diverged`) values by what a diverged step reports: 0 for the
    reward terms, `InfoKey.on_divergence` for the keys that have one."""
    for k in term_names:
        info[f"reward_{k}"][diverged] = 0.0
    for key in INFO_KEYS:
        if key.on_divergence is KEEP:
            continue
        value = key.on_divergence
        v = info[key.name] = xp.array(info[key.name], dtype=xp.float64 if isinstance(value, float) else None)
        v[diverged] = value
