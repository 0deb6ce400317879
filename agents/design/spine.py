"""The spine a design makes: its spine config (`spine_config`), its layout with the drum ratios resolved (the
layout's own, Table 2's, stated, or fitted to the design's own statics: `fit_ratios`) and the drum radius sized from
the share of the spindles' travel the workspace takes (`sized_drum_radius`), built into a `SpineDesign` (`build`);
the ratio mismatch the drums leave (`mismatch`), the pretension's floor and each cable's spring values.
Units: m, N, N/m, rad.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ultra_spine_env.actuation import ActuationLayout, load_layout
from ultra_spine_env.config import SpineConfig, load_spine_config
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.plant import SpineDesign

from ..paper.layouts import needed_ratios
from .variables import TABLE2_RATIOS, THETA_MAX, Design


def base_layout(design: Design) -> ActuationLayout:
    """The design's layout file with its own ratios and the design's drum radius."""
    layout = load_layout(design.layout)
    return dataclasses.replace(layout, drum_radius=design.drum_radius)


def with_ratios(layout: ActuationLayout, ratios: Sequence[Sequence[float]], name: str | None = None) -> ActuationLayout:
    """`layout` with each spindle's windings given `ratios` (per spindle, in winding order).

    Raises:
        ConfigError: a count that does not match the layout's spindles or windings, or a ratio of 0.
    """
    if len(ratios) != len(layout.spindles):
        raise ConfigError(
            f"{len(ratios)} spindles' ratios given, layout {layout.name!r} has {len(layout.spindles)}", key="ratios"
        )
    spindles = []
    for s, (sp, rs) in enumerate(zip(layout.spindles, ratios)):
        if len(rs) != len(sp.windings):
            raise ConfigError(
                f"spindle {sp.name} has {len(sp.windings)} drums, {len(rs)} ratios given", key=f"ratios[{s}]"
            )
        for j, r in enumerate(rs):
            if r == 0 or not math.isfinite(r):
                raise ConfigError(f"a drum of ratio {r!r} winds nothing", key=f"ratios[{s}][{j}]")
        windings = tuple(dataclasses.replace(w, ratio=float(r)) for w, r in zip(sp.windings, rs))
        spindles.append(dataclasses.replace(sp, windings=windings))
    return dataclasses.replace(layout, spindles=tuple(spindles), name=name or layout.name)


def layout_ratios(layout: ActuationLayout) -> list[list[float]]:
    """Each spindle's drum ratios, in winding order."""
    return [[w.ratio for w in sp.windings] for sp in layout.spindles]


def spine_config(design: Design, layout_name: str | None = None) -> SpineConfig:
    """The spine config of `design`: the base spine's numbers with the design's mass, spacing, q_min, routed
    cables, and each cable kind's spring constant and rating (the vertical spring's as `stiffness` and
    `spring_rating`, the saddle's in `spring_stiffnesses` / `spring_ratings` where it differs).

    Raises:
        ConfigError: a number the spine config refuses (named by its key).
    """
    v, s = design.springs["vertical"], design.springs["saddle"]
    changes: dict[str, Any] = {
        "mass": float(design.mass),
        "spacing": float(design.spacing),
        "q_min": float(design.q_min),
        "q_mins": {} if design.q_min_vertical is None else {"vertical": float(design.q_min_vertical)},
        "cable_model": "routed",
        "stiffness": float(v.stiffness),
        "spring_rating": float(v.rated_load),
        "spring_stiffnesses": {} if s.stiffness == v.stiffness else {"saddle": float(s.stiffness)},
        "spring_ratings": {} if s.rated_load == v.rated_load else {"saddle": float(s.rated_load)},
    }
    if layout_name is not None:
        changes["layout"] = layout_name
    return load_spine_config(design.base_spine).replace(**changes)


def kind_values(design: Design, spine: SpineDesign, attr: str) -> np.ndarray:
    """Each cable's value of its kind's spring attribute `attr` ("initial_tension", "rated_load", ...)."""
    by_kind = {k: float(getattr(sp, attr)) for k, sp in design.springs.items()}
    return np.array([by_kind[c.kind] for c in spine.inverse.geometry.cables])


def fit_ratios(spine: SpineDesign, theta_max: float = THETA_MAX) -> list[list[float]]:
    """The drum ratios that minimise the largest mismatch of `needed_ratios` at the workspace's edge, per
    spindle: each drum's ratio is the mean of the ratios the elongating and the contracting side need (the
    minimax of |needed / ratio - 1| over the two), the first drum (every side's reference) kept."""
    out = []
    for row in needed_ratios(spine, theta_max):
        e = np.asarray(row["elongating"]["ratios"])
        c = np.asarray(row["contracting"]["ratios"])
        fitted = 0.5 * (e + c)
        fitted[0] = row["ratios"][0]
        out.append([float(r) for r in np.round(fitted, 3)])
    return out


def mismatch(spine: SpineDesign, theta_max: float = THETA_MAX) -> tuple[float, list[dict]]:
    """(the largest mismatch over every spindle and both sides, `needed_ratios`' rows)."""
    rows = needed_ratios(spine, theta_max)
    return max(r["largest_mismatch"] for r in rows), rows


def build(design: Design, theta_max: float = THETA_MAX, name: str | None = None) -> tuple[SpineDesign, ActuationLayout]:
    """The nominal spine (`SpineDesign`, routed cables) and layout of `design`, its ratios resolved (fitted to
    its own statics for "fitted").

    Raises:
        ConfigError: a bad number, layout or ratio, or a spine that no tension set holds upright.
    """
    layout = base_layout(design)
    cfg = spine_config(design)
    if design.ratios == "table2":
        if len(layout.spindles) != 4 or any(len(sp.windings) != 4 or sp.vertebra for sp in layout.spindles):
            raise ConfigError(
                f"Table 2's ratios are for four drums on spindles at the base (the columns layout); layout "
                f"{layout.name!r} has others: use 'layout' or 'fitted'",
                key="ratios",
            )
        layout = with_ratios(layout, [TABLE2_RATIOS] * 4)
    elif design.ratios == "fitted":
        first = SpineDesign(cfg, "routed", layout)
        layout = with_ratios(layout, fit_ratios(first, theta_max))
    elif not isinstance(design.ratios, str):
        layout = with_ratios(layout, design.ratios)
    if design.travel_share is not None:
        X = sized_drum_radius(SpineDesign(cfg, "routed", layout), design.travel_share, theta_max)
        layout = dataclasses.replace(layout, drum_radius=float(np.round(X, 5)))
    if name is not None:
        layout = dataclasses.replace(layout, name=name)
    return SpineDesign(cfg, "routed", layout), layout


def sized_drum_radius(spine: SpineDesign, travel_share: float, theta_max: float = THETA_MAX) -> float:
    """The drum radius X [m] at which the farthest of the workspace's edges and corners takes `travel_share` of a
    spindle's travel: the least-squares angles scale as 1 / X, so X = X_0 max_pose max_s |phi_s| / (share travel_s)
    from the angles phi at `spine`'s own X_0."""
    from ..paper.layouts import corner_poses

    travel = np.minimum(-spine.actuation.travel[:, 0], spine.actuation.travel[:, 1])
    used = 0.0
    for tx, ty in corner_poses(theta_max):
        phi = _unclipped_angles(spine, spine.inverse.solve(tx, ty, 0.0).rest_lengths)
        used = max(used, float(np.max(np.abs(phi) / travel)))
    return spine.actuation.X * used / travel_share


def pretension_floor(spine: SpineDesign) -> np.ndarray:
    """Each cable's least tension the pretension allows at the upright pose, q_lo L [N] (the QP's lower bound)."""
    qp = spine.inverse.build_qp(*spine.neutral_pose)
    return qp.q_lo * qp.lengths


def _unclipped_angles(spine: SpineDesign, rest_lengths: np.ndarray) -> np.ndarray:
    """The least-squares spindle angles [rad] of `Actuation.fit_angles`, before its clipping to the travel."""
    return spine.actuation.fit_angles(rest_lengths, clip=False)
