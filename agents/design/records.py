"""The design study's records (`ultra_spine_agents.design.study`, docs/design-study.md): one candidate evaluated
into its record (`run_candidate`: plain data in and out, so any process or Ray task can run it; `compact` keeps a
candidates.jsonl line short), the Pareto front of the records (`pareto_front`) and the design chosen on it by a
stated rule (`choose`, `CHOICE_RULE`: tensions within `RATING_MARGIN` of the rating, drum ratios within
`MISMATCH_LIMIT` of the statics' needs).

`ultra_spine_agents.design.study` re-exports the public names here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from typing import Any

from .candidate import OBJECTIVES, evaluate
from .search_space import StudySpec, design_of


def run_candidate(number: int, params: dict[str, Any], spec: dict) -> dict:
    """Evaluate one candidate (in any process: its arguments and result are plain data) into its record: number,
    params, objectives, feasible, constraints, the compact metrics and the seconds it took."""
    start = time.perf_counter()
    s = StudySpec.from_dict(spec)
    try:
        design = design_of(params, s.tube)
        result = evaluate(
            design,
            s.grid,
            s.theta_max,
            s.tube,
            max_stiffness=s.max_stiffness or None,
            thorough=False,
            slack_margin=s.slack_margin,
        )
    except Exception as err:  # noqa: BLE001 - a candidate that cannot be built or solved counts against itself
        from .candidate import worst_objectives

        return {
            "number": number,
            "params": params,
            "objectives": worst_objectives(),
            "feasible": False,
            "constraints": {"design": 1.0},
            "error": f"{type(err).__name__}: {err}",
            "metrics": None,
            "seconds": time.perf_counter() - start,
        }
    return {
        "number": number,
        "params": params,
        "design": result["design"],
        "ratios": result.get("ratios"),
        "objectives": result["objectives"],
        "feasible": result["feasible"],
        "constraints": result["constraints"],
        "error": result["error"],
        "metrics": compact(result["metrics"]),
        "seconds": time.perf_counter() - start,
    }


def compact(metrics: dict | None) -> dict | None:
    """`evaluate`'s metrics without the per-pose list (candidates.jsonl keeps a line per candidate short)."""
    if metrics is None:
        return None
    out = {k: v for k, v in metrics.items() if k not in ("poses", "needed_ratios")}
    out["needed_mismatch"] = [r["largest_mismatch"] for r in metrics.get("needed_ratios", [])]
    return out


# --- the front and the choice ---
def _signed(record: dict) -> list[float]:
    """The objectives as values to minimise."""
    o = record["objectives"]
    return [-o[n] if d == "maximize" else o[n] for n, d, _ in OBJECTIVES]


def pareto_front(records: Iterable[dict]) -> list[dict]:
    """The feasible records that no other feasible record dominates (at least as good in every objective, better in
    one), in the order given."""
    feasible = [r for r in records if r["feasible"] and r["metrics"] is not None]
    values = [_signed(r) for r in feasible]
    front = []
    for i, vi in enumerate(values):
        dominated = any(
            all(a <= b for a, b in zip(vj, vi)) and any(a < b for a, b in zip(vj, vi))
            for j, vj in enumerate(values)
            if j != i
        )
        if not dominated:
            front.append(feasible[i])
    return front


#: The chosen design's margins: its largest tension at most this share of its rating, its drum ratios within this
#: mismatch of the statics' needs (`choose`).
RATING_MARGIN = 0.9
MISMATCH_LIMIT = 0.10
#: The rule that picks the design on the front (docs/design-study.md says why).
CHOICE_RULE = (
    "on the Pareto front, the designs that hold the most of the workspace grid (all of it if any does); of those, "
    f"the ones whose largest tension is at most {RATING_MARGIN:.0%} of its rating and whose drum ratios are within "
    f"{MISMATCH_LIMIT:.0%} of the statics' needs (where none is, the margin on the ratios is dropped, then the one on "
    "the rating); of those, the largest vertebra mass (the most margin over the projected 0.8 kg); then the lowest "
    "peak tension over rating; then the largest torque margin"
)


def held_share(record: dict) -> float:
    """The share of the workspace grid a record's design holds (its `held` objective without the tie-break)."""
    return (record.get("metrics") or {}).get("held_share", 0.0)


def choose(front: list[dict]) -> dict | None:
    """The design `CHOICE_RULE` picks on `front` (None for an empty front)."""
    if not front:
        return None
    best = max(held_share(r) for r in front)
    top = [r for r in front if held_share(r) >= best - 1e-12]
    for rating, ratios in ((RATING_MARGIN, MISMATCH_LIMIT), (RATING_MARGIN, math.inf), (math.inf, math.inf)):
        margins = [
            r for r in top if r["objectives"]["peak_over_rating"] <= rating and r["objectives"]["mismatch"] <= ratios
        ]
        if margins:
            top = margins
            break
    return min(
        top,
        key=lambda r: (
            -r["objectives"]["mass"],
            r["objectives"]["peak_over_rating"],
            -r["objectives"]["torque_margin"],
            r["number"],
        ),
    )
