"""One design of the spine and what it holds: the design's variables (`Design`), the spine config and spindle
layout they make (`spine_config`, `layout_of`), and `evaluate`: the statics over a grid of the workspace against
the springs' ratings, the motor and the drums.

A design is the spine's vertebra mass, spacing and pretension (q_min), the springs of the vertical and saddle
cables (`springs.ExtensionSpring`, or a `springs.StatedSpring` such as Table 3's), a layout (`columns`,
`prototype`), its drum radius and the drum ratios of each spindle: the layout's own, Table 2's (columns), the
ratios `fit_ratios` fits to the design's own statics, or stated per spindle.

`evaluate` solves, at every pose of an n x n grid of |theta_x|, |theta_y| <= theta_max [rad per gap]:

- the exact inverse statics (`InverseStatics.solve`) and the reachable pose, where the spine settles with its
  spindles at the least-squares fit of those rest lengths (`SpineDesign.reachable_pose`: the envs' target), its
  cable tensions, its rods (MuJoCo's contacts) and the spindle angles against their travel;
- `InverseStatics.least_peak_tension` against each cable's rating: the smallest load factor (largest tension over
  rating) any tension set that holds the pose reaches, with the design's pretension and with cables just taut;
- the holding torque X sum_c G[c, s] T_c of each spindle at the reachable pose, against the motor's current limit
  (`max_torque`) and stall torque;

and the ratio mismatch the drums leave (`agents.paper.layouts.needed_ratios`: the largest relative difference of a
drum's ratio from the one the exact IK needs at the workspace's edge, elongating and contracting cables alike).

A pose is *held* when it is reached (an equilibrium near the fitted angles, inside the spindles' travel, rods
apart) and every cable's tension there lies between its spring's initial tension (just open: below it the coils
close, and a spring without initial tension must stay taut, T > 0), plus a slack margin, and its rating.
Units: m, kg, N, N/m, N m, rad.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ultra_spine_env.actuation import ActuationLayout, load_layout
from ultra_spine_env.config import SpineConfig, did_you_mean, load_spine_config
from ultra_spine_env.errors import ConfigError, ForwardStaticsError, InfeasibleStatics
from ultra_spine_env.geometry import node_positions
from ultra_spine_env.plant import SpineDesign

from ..paper.layouts import needed_ratios
from .springs import (
    INCH,
    NAMED_SPRINGS,
    TABLE3_SPRING,
    TABLE3_TUBE,
    ExtensionSpring,
    Spring,
    StatedSpring,
    Tube,
)

LAYOUTS = ("columns", "prototype")
#: Named drum ratios: the layout's own, Table 2's contracting ratios (the columns layout's four drums), fitted.
RATIO_CHOICES = ("layout", "table2", "fitted")
#: The paper's Table 2 (contracting column): 1:2.03:3.26:4.66.
TABLE2_RATIOS = (1.0, 2.03, 3.26, 4.66)
SPRING_KINDS = ("vertical", "saddle")
#: Bend's workspace [rad per gap] and the grid the paper's figures use (docs/paper.md: 7 x 7).
THETA_MAX = 0.15
GRID = 7
#: Newton steps of a study candidate's reachable poses (`evaluate` with thorough=False).
NEWTON_ITERATIONS = 25
#: The vertebra mass the paper projects [kg] (§4.1: 1.6 kg is a safety factor of 2 above it).
PROJECTED_MASS = 0.8


@dataclass(frozen=True)
class Design:
    """The design variables (module docstring). Units: kg, N/m, m.

    Attributes:
        layout: "columns" or "prototype" (configs/actuation), or a layout file's path.
        mass: mass of one vertebra [kg] (the layout's spindles add theirs where they sit).
        q_min: the inverse statics' minimum force density, the pretension [N/m] (of the saddles, and of the
            verticals unless `q_min_vertical` says otherwise).
        q_min_vertical: the vertical cables' own minimum force density [N/m] (None: q_min): the actuated cables
            pretensioned harder, so that the drums' mismatch leaves them taut.
        spacing: upright centroid spacing [m].
        drum_radius: the smallest drum radius X [m].
        travel_share: instead of `drum_radius`, the share of the spindles' travel the workspace's farthest pose
            (an edge or a corner) takes: X is then the drum radius that gives it (the spindle angles of the
            least-squares fit scale as 1 / X; a larger X holds the same poses with more torque, a smaller one runs
            out of travel: `sized_drum_radius`).
        ratios: "layout", "table2", "fitted", or the signed ratios of each spindle's windings (in the layout's
            order of spindles and windings).
        springs: the spring of each cable kind ("vertical", "saddle").
        base_spine: the spine config the other numbers come from (edge length, damping, ...).
    """

    layout: str = "columns"
    mass: float = 1.6
    q_min: float = 200.0
    q_min_vertical: float | None = None
    spacing: float = 0.075
    drum_radius: float = 0.01116
    travel_share: float | None = None
    ratios: str | tuple[tuple[float, ...], ...] = "layout"
    springs: Mapping[str, Spring] = field(default_factory=lambda: {"vertical": TABLE3_SPRING, "saddle": TABLE3_SPRING})
    base_spine: str = "paper"

    def __post_init__(self) -> None:
        _number("mass", self.mass, 0.0, 1000.0, lo_open=True)
        _number("q_min", self.q_min, 0.0, 1e6)
        if self.q_min_vertical is not None:
            _number("q_min_vertical", self.q_min_vertical, 0.0, 1e6)
        _number("spacing", self.spacing, 0.0, 10.0, lo_open=True)
        _number("drum_radius", self.drum_radius, 0.0, 1.0, lo_open=True)
        if self.travel_share is not None:
            _number("travel_share", self.travel_share, 0.0, 1.0, lo_open=True)
        if not isinstance(self.layout, str) or (self.layout not in LAYOUTS and not self.layout.endswith(".yaml")):
            raise ConfigError(
                f"unknown layout {self.layout!r}{did_you_mean(self.layout, LAYOUTS)}; expected one of "
                f"{list(LAYOUTS)} or a layout file (.yaml)",
                key="layout",
            )
        if isinstance(self.ratios, str) and self.ratios not in RATIO_CHOICES:
            raise ConfigError(
                f"unknown drum ratios {self.ratios!r}{did_you_mean(self.ratios, RATIO_CHOICES)}; expected one of "
                f"{list(RATIO_CHOICES)} or the ratios of each spindle",
                key="ratios",
            )
        unknown = sorted(set(self.springs) - set(SPRING_KINDS))
        if unknown:
            raise ConfigError(
                f"unknown cable kind {unknown[0]!r}{did_you_mean(unknown[0], SPRING_KINDS)}; springs are given for "
                f"{list(SPRING_KINDS)}",
                key=f"springs.{unknown[0]}",
            )
        missing = [k for k in SPRING_KINDS if k not in self.springs]
        if missing:
            raise ConfigError(f"no spring for the {missing[0]} cables", key=f"springs.{missing[0]}")
        for kind, spring in self.springs.items():
            if isinstance(spring, StatedSpring):
                _number(f"springs.{kind}.stiffness", spring.stiffness, 0.0, 1e7, lo_open=True)
                _number(f"springs.{kind}.rated_load", spring.rated_load, 0.0, 1e7, lo_open=True)
                _number(f"springs.{kind}.initial_tension", spring.initial_tension, 0.0, 1e7)
            elif not isinstance(spring, ExtensionSpring):
                raise ConfigError(f"not a spring: {spring!r}", key=f"springs.{kind}")

    def replace(self, **changes: Any) -> Design:
        """A copy with some variables changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-ready."""
        ratios = self.ratios if isinstance(self.ratios, str) else [list(r) for r in self.ratios]
        return {
            "layout": self.layout,
            "mass_kg": self.mass,
            "q_min_N_per_m": self.q_min,
            "q_min_vertical_N_per_m": self.q_min_vertical,
            "spacing_m": self.spacing,
            "drum_radius_m": self.drum_radius,
            "travel_share": self.travel_share,
            "ratios": ratios,
            "springs": {k: s.to_dict() for k, s in self.springs.items()},
            "base_spine": self.base_spine,
        }


def _number(key: str, value: Any, lo: float, hi: float, lo_open: bool = False) -> float:
    """`value` as a float, or a ConfigError naming `key`, the value and the expected range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"expected a finite number, got {value!r}", key=key)
    if (value <= lo if lo_open else value < lo) or value > hi:
        raise ConfigError(
            f"value {value!r} is out of range, expected {'(' if lo_open else '['}{lo:g}, {hi:g}]", key=key
        )
    return float(value)


#: The paper's own design: Table 3's springs on every cable, 1.6 kg, q_min 200 N/m, 7.5 cm, X = 11.16 mm, 1:2:3:4.
PAPER_DESIGN = Design()


def spring_from_mapping(kind: str, value: Any) -> Spring:
    """A spring from a design file's entry: a name (`NAMED_SPRINGS`: "table3"), stated numbers (stiffness [N/m],
    rated_load [N], initial_tension [N]) or a music wire spring (wire_diameter_in, index, active_coils, initial).

    Raises:
        ConfigError: an unknown spring name or key, or a number out of range (naming `springs.<kind>.<key>`).
    """
    key = f"springs.{kind}"
    if isinstance(value, str):
        if value not in NAMED_SPRINGS:
            raise ConfigError(
                f"unknown spring {value!r}{did_you_mean(value, NAMED_SPRINGS)}; expected one of {list(NAMED_SPRINGS)}, "
                "stated numbers (stiffness, rated_load, initial_tension) or a music wire spring (wire_diameter_in, "
                "index, active_coils, initial)",
                key=key,
            )
        return NAMED_SPRINGS[value]
    if not isinstance(value, Mapping):
        raise ConfigError(f"expected a spring name or a mapping, got {value!r}", key=key)
    stated = {"stiffness", "rated_load", "initial_tension"}
    wire = {"wire_diameter_in", "index", "active_coils", "initial"}
    keys = set(value)
    if keys <= stated and {"stiffness", "rated_load"} <= keys:
        return StatedSpring(
            _number(f"{key}.stiffness", value["stiffness"], 0.0, 1e7, lo_open=True),
            _number(f"{key}.rated_load", value["rated_load"], 0.0, 1e7, lo_open=True),
            _number(f"{key}.initial_tension", value.get("initial_tension", 0.0), 0.0, 1e7),
            name=kind,
        )
    if keys <= wire and {"wire_diameter_in", "index", "active_coils"} <= keys:
        try:
            return ExtensionSpring(
                _number(f"{key}.wire_diameter_in", value["wire_diameter_in"], 0.0, 1.0, lo_open=True) * INCH,
                _number(f"{key}.index", value["index"], 0.0, 100.0, lo_open=True),
                _number(f"{key}.active_coils", value["active_coils"], 0.0, 1000.0, lo_open=True),
                _number(f"{key}.initial", value.get("initial", 0.0), 0.0, 1.0),
            )
        except ValueError as err:
            raise ConfigError(str(err), key=key) from None
    bad = sorted(keys - stated - wire)
    raise ConfigError(
        (f"unknown key(s) {bad}{did_you_mean(bad[0], stated | wire)}; " if bad else "incomplete spring; ")
        + "expected stiffness and rated_load (initial_tension), or wire_diameter_in, index and active_coils (initial)",
        key=f"{key}.{bad[0]}" if bad else key,
    )


def design_from_mapping(data: Any, source: str | None = None) -> Design:
    """A `Design` from a design file's mapping (keys: layout, mass, q_min, spacing, drum_radius, ratios, springs,
    base_spine; missing keys keep the paper's values).

    Raises:
        ConfigError: an unknown key, layout, spring or kind, or a value out of range.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"expected a mapping of design keys, got {data!r}", source=source)
    known = (
        "layout",
        "mass",
        "q_min",
        "q_min_vertical",
        "spacing",
        "drum_radius",
        "travel_share",
        "ratios",
        "springs",
        "base_spine",
    )
    unknown = sorted(set(data) - set(known))
    try:
        if unknown:
            raise ConfigError(
                f"unknown key(s) {unknown}{did_you_mean(unknown[0], known)}; expected keys are {list(known)}",
                key=unknown[0],
            )
        springs = dict(PAPER_DESIGN.springs)
        raw = data.get("springs", {})
        if not isinstance(raw, Mapping):
            raise ConfigError(f"expected a mapping of cable kinds to springs, got {raw!r}", key="springs")
        for kind, value in raw.items():
            if kind not in SPRING_KINDS:
                raise ConfigError(
                    f"unknown cable kind {kind!r}{did_you_mean(kind, SPRING_KINDS)}; expected {list(SPRING_KINDS)}",
                    key=f"springs.{kind}",
                )
            springs[kind] = spring_from_mapping(kind, value)
        ratios = data.get("ratios", "layout")
        if not isinstance(ratios, str):
            if not isinstance(ratios, Sequence) or not all(isinstance(r, Sequence) for r in ratios):
                raise ConfigError(f"expected a name or a list of each spindle's ratios, got {ratios!r}", key="ratios")
            ratios = tuple(
                tuple(_number(f"ratios[{i}][{j}]", x, -100.0, 100.0) for j, x in enumerate(r))
                for i, r in enumerate(ratios)
            )
        names = ("layout", "mass", "q_min", "q_min_vertical", "spacing", "drum_radius", "travel_share", "base_spine")
        kwargs = {k: data[k] for k in names if k in data}
        return Design(ratios=ratios, springs=springs, **kwargs)
    except ConfigError as err:
        if err.source is None and source is not None:
            message = str(err).split(": ", 1)[-1] if err.key else str(err)
            raise ConfigError(message, source=source, key=err.key) from None
        raise


def design_from_spine(spine: str = "rated") -> Design:
    """The `Design` of a spine config (a name or path) and the layout it names (its `layout`, else `columns`): its
    mass, spacing, q_min (and the verticals' q_mins), its layout's drums and radius, and each kind's spring as stated
    numbers (stiffness and rating; the initial tension, which a spine config does not hold, as 0: a spring that must
    only stay taut)."""
    from ultra_spine_env.config import resolve_config

    cfg = load_spine_config(spine)
    layout_ref = cfg.layout or "columns"
    layout = load_layout(layout_ref)
    springs = {}
    for kind in SPRING_KINDS:
        stiffness = float(cfg.spring_stiffnesses.get(kind, cfg.stiffness))
        rating = float(cfg.spring_ratings.get(kind, cfg.spring_rating))
        springs[kind] = StatedSpring(stiffness, rating, 0.0, name=f"{kind} spring")
    qv = cfg.q_mins.get("vertical")
    return Design(
        layout=layout_ref if layout_ref in LAYOUTS else str(resolve_config(layout_ref, "actuation")),
        mass=cfg.mass,
        q_min=cfg.q_min,
        q_min_vertical=None if qv is None else float(qv),
        spacing=cfg.spacing,
        drum_radius=layout.drum_radius,
        springs=springs,
    )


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


def grid_poses(theta_max: float = THETA_MAX, n: int = GRID) -> list[tuple[float, float]]:
    """The n x n grid of (theta_x, theta_y) over |theta| <= theta_max [rad per gap], row by row."""
    g = np.linspace(-theta_max, theta_max, n)
    return [(float(tx), float(ty)) for tx in g for ty in g]


def evaluate(
    design: Design,
    grid: int = GRID,
    theta_max: float = THETA_MAX,
    tube: Tube = TABLE3_TUBE,
    taut_lp: bool = False,
    strict: bool = False,
    max_stiffness: float | None = None,
    thorough: bool = True,
    slack_margin: float = 0.0,
) -> dict:
    """Everything the study knows of `design` (module docstring), JSON-ready: its variables, the springs'
    constraints, the per-pose results and the objectives.

    Args:
        grid: poses per axis of the workspace grid.
        theta_max: the workspace [rad per gap].
        tube: where the springs must fit.
        taut_lp: also solve `least_peak_tension` with cables just taut (q >= 0), not only with the pretension.
        strict: a design given by hand: a rating below the pretension, or drum ratios whose spindle angles leave
            the travel somewhere in the workspace, raise a ConfigError (in a study they count against it).
        max_stiffness: the largest spring constant allowed [N/m] (a constraint; None: none).
        slack_margin: the tension [N] a cable must keep above its spring's initial tension to count as taut (0: just
            taut, T > F_i; a margin for the spring maker's tolerances and the controllers' moves about a pose).
        thorough: find each reachable pose as the envs do (`SpineDesign.reachable_pose`: Newton from the IK pose,
            then a continuation from upright where it fails); else by Newton alone from the IK pose, at most
            NEWTON_ITERATIONS steps (a study's candidates: a pose without an equilibrium near its IK counts as not
            reached, and a candidate takes well under a second).

    Returns:
        dict with ``design``, ``constraints`` (each <= 0 when met), ``feasible``, ``metrics``, ``objectives`` and
        ``error`` (why the design could not be built, else None).
    """
    out: dict[str, Any] = {"design": design.to_dict(), "error": None}
    constraints: dict[str, float] = {}
    for kind, spring in design.springs.items():
        for name, v in spring.misfits(tube).items():
            constraints[f"{kind}.{name}"] = float(v)
        if max_stiffness:
            constraints[f"{kind}.stiffness_over_max_N_per_m"] = float(spring.stiffness - max_stiffness)
    out["constraints"] = constraints
    try:
        spine, layout = build(design, theta_max)
        worst_mismatch, ratio_rows = mismatch(spine, theta_max)
    except (ConfigError, InfeasibleStatics, ForwardStaticsError) as err:
        if strict and isinstance(err, ConfigError):
            raise
        if strict:
            raise ConfigError(f"the design cannot hold its workspace's edge: {err}", key="design") from None
        out.update(error=str(err), feasible=False, metrics=None, objectives=worst_objectives())
        return out
    out["ratios"] = layout_ratios(layout)
    out["design"]["drum_radius_m"] = layout.drum_radius  # sized from travel_share where the design gives one
    ratings = kind_values(design, spine, "rated_load")
    opening = kind_values(design, spine, "initial_tension") + slack_margin  # the least tension that keeps a cable taut
    floor = pretension_floor(spine)
    for kind in SPRING_KINDS:
        mask = np.array([c.kind == kind for c in spine.inverse.geometry.cables])
        excess = float(np.max(floor[mask] - ratings[mask]))
        constraints[f"{kind}.pretension_over_rating_N"] = excess
        if strict and excess >= 0:
            raise ConfigError(
                f"rating {design.springs[kind].rated_load:.4g} N is below the pretension: q_min = {design.q_min:g} N/m "
                f"pulls the upright {kind} cables with up to {float(np.max(floor[mask])):.4g} N",
                key=f"springs.{kind}.rated_load",
            )
    metrics = _grid_metrics(design, spine, grid, theta_max, ratings, opening, slack_margin, taut_lp, strict, thorough)
    metrics.update(
        mismatch=worst_mismatch,
        needed_ratios=ratio_rows,
        vertebra_mass_kg=float(design.mass),
        moving_mass_kg=float(np.sum(spine.spine_cfg.vertebra_masses())),
        springs={k: s.to_dict() for k, s in design.springs.items()},
    )
    out["metrics"] = metrics
    out["feasible"] = all(v <= 0.0 for v in constraints.values())
    out["objectives"] = objectives_of(metrics)
    return out


#: The study's objectives: (name, direction, what it is).
OBJECTIVES = (
    (
        "held",
        "maximize",
        "share of the workspace grid held within the springs' ratings (module docstring), plus a tie-break worth "
        "less than one pose: each pose not held by its share of cables working",
    ),
    ("peak_over_rating", "minimize", "largest cable tension over its rating at the grid's reachable poses"),
    ("torque_margin", "maximize", "1 - largest holding torque / the motor's current limit"),
    ("mass", "maximize", "vertebra mass the design holds [kg] (the projected 0.8 kg times its safety factor)"),
    ("mismatch", "minimize", "largest relative mismatch of a drum ratio from the exact IK's need"),
)


def objectives_of(metrics: dict) -> dict[str, float]:
    """The objectives (`OBJECTIVES`) from `evaluate`'s metrics."""
    return {
        "held": metrics["held_score"],
        "peak_over_rating": metrics["peak_over_rating"],
        "torque_margin": metrics["torque_margin"],
        "mass": metrics["vertebra_mass_kg"],
        "mismatch": metrics["mismatch"],
    }


def worst_objectives() -> dict[str, float]:
    """The objectives of a design that could not be built: the worst of each (finite, for the optimiser)."""
    return {"held": 0.0, "peak_over_rating": 1e3, "torque_margin": -1e3, "mass": 0.0, "mismatch": 1e3}


def _grid_metrics(
    design: Design,
    spine: SpineDesign,
    grid: int,
    theta_max: float,
    ratings: np.ndarray,
    opening: np.ndarray,
    slack_margin: float,
    taut_lp: bool,
    strict: bool,
    thorough: bool,
) -> dict:
    from ultra_spine_env.physics import SpinePhysics

    act = spine.actuation
    motor = spine.layout.motor
    K = np.broadcast_to(spine.forward.stiffness, ratings.shape)
    geometry, local = spine.inverse.geometry, spine.inverse.local_nodes
    physics = SpinePhysics.from_config(spine.spine_cfg, spine.cable_set)
    lo, hi = act.travel[:, 0], act.travel[:, 1]
    poses = []
    for tx, ty in grid_poses(theta_max, grid):
        pose: dict[str, Any] = {"pose_rad": [tx, ty]}
        poses.append(pose)
        try:
            sol = spine.inverse.solve(tx, ty, 0.0)
        except InfeasibleStatics as err:
            pose.update(status="no_ik", reason=str(err))
            continue
        pose["ik_held"] = bool(np.all((sol.tensions >= opening) & (sol.tensions <= ratings)))
        pose["ik_peak_over_rating"] = float(np.max(sol.tensions / ratings))
        try:
            factor, _ = spine.inverse.least_peak_tension(tx, ty, 0.0, pretension=True, ratings=ratings)
        except InfeasibleStatics:
            factor = math.inf
        pose["lp_over_rating"] = factor
        if taut_lp:
            try:
                pose["lp_taut_over_rating"] = spine.inverse.least_peak_tension(
                    tx, ty, 0.0, pretension=False, ratings=ratings
                )[0]
            except InfeasibleStatics:
                pose["lp_taut_over_rating"] = math.inf
        phi_free = _unclipped_angles(spine, sol.rest_lengths)
        if np.any(phi_free < lo - 1e-9) or np.any(phi_free > hi + 1e-9):
            s = int(np.argmax(np.maximum(lo - phi_free, phi_free - hi)))
            if strict:
                raise ConfigError(
                    f"the drums do not reach the workspace: at theta = ({tx:g}, {ty:g}) rad per gap spindle "
                    f"{spine.layout.spindles[s].name} needs {phi_free[s]:.3g} rad, its travel is "
                    f"[{lo[s]:g}, {hi[s]:g}] rad (drum radius {act.X:g} m, ratios "
                    f"{layout_ratios(spine.layout)[s]}): larger drums or ratios",
                    key="ratios",
                )
            pose.update(status="out_of_travel", phi_needed_rad=phi_free.tolist())
            continue
        try:
            if thorough:  # the envs' target: Newton from the IK pose, then a continuation from upright
                phi, (R, p) = spine.reachable_pose(np.array([tx, ty, 0.0]))
            else:  # Newton alone from the IK pose: an equilibrium near it, or none (a study's many candidates)
                phi = act.fit_angles(sol.rest_lengths)
                R, p, _ = spine.forward.solve(
                    act.rest_lengths(phi), init=(sol.R, sol.p), max_iter=NEWTON_ITERATIONS, continuation=False
                )
        except (ForwardStaticsError, InfeasibleStatics) as err:
            pose.update(status="no_equilibrium", reason=str(err))
            continue
        rest = act.rest_lengths(phi)
        lengths = geometry.lengths(node_positions(R, p, local).reshape(-1, 3))
        T = K * np.maximum(lengths - rest, 0.0)
        physics.reset()
        physics.set_vertebra_poses(R, p)
        physics.forward()
        torque = act.X * (T @ act.G)
        working = (T >= opening) & (T > 0.0) & (T <= ratings)
        collide = bool(physics.rods_touch())
        pose.update(
            status="collide" if collide else "reached",
            phi_rad=phi.tolist(),
            peak_over_rating=float(np.max(T / ratings)),
            max_tension_N=float(np.max(T)),
            min_tension_N=float(np.min(T)),
            below_opening=int(np.sum((T < opening) | (T <= 0.0))),
            slack_N=float(np.min(T - opening + slack_margin)),
            over_rating=int(np.sum(T > ratings)),
            max_torque_Nm=float(np.max(np.abs(torque))),
            held=bool(not collide and np.all(working)),
            working_share=0.0 if collide else float(np.mean(working)),
        )
    n = len(poses)
    held = sum(bool(p.get("held")) for p in poses)
    reached = [p for p in poses if p["status"] in ("reached", "collide")]
    solved = [p for p in poses if "ik_held" in p]
    statuses = ("reached", "collide", "out_of_travel", "no_equilibrium", "no_ik")
    counts = {s: sum(p["status"] == s for p in poses) for s in statuses}
    torque = max((p["max_torque_Nm"] for p in reached), default=math.inf)
    peak = max((p["peak_over_rating"] for p in reached), default=1e3)
    lp = [p["lp_over_rating"] for p in solved]
    metrics = {
        "grid": grid,
        "theta_max_rad": theta_max,
        "poses": poses,
        "counts": counts,
        "held_share": sum(bool(p.get("held")) for p in poses) / n,
        # The held share with a tie-break worth less than one pose: the poses not held, each by its share of
        # cables working (0 where not reached or rods touch), so that the sampler sees designs come closer.
        "held_score": (held + sum(p.get("working_share", 0.0) for p in poses if not p.get("held")) / n) / n,
        "ik_held_share": sum(bool(p.get("ik_held")) for p in poses) / n,
        "lp_held_share": sum(f <= 1.0 + 1e-9 for f in lp) / n,
        "peak_over_rating": min(peak, 1e3),
        "lp_peak_over_rating": min(max(lp, default=1e3), 1e3),
        "max_torque_Nm": torque,
        "motor_max_torque_Nm": motor.max_torque,
        "motor_stall_torque_Nm": motor.stall_torque,
        "torque_margin": max(1.0 - torque / motor.max_torque, -1e3),
        "stall_margin": max(1.0 - torque / motor.stall_torque, -1e3),
        "ratings_N": {k: float(s.rated_load) for k, s in design.springs.items()},
        "max_travel_share": max(
            (float(np.max(np.abs(p["phi_rad"]) / np.minimum(-lo, hi))) for p in reached), default=math.nan
        ),
        "slack_margin_N": slack_margin,
        "min_slack_N": min((p["slack_N"] for p in reached), default=-math.inf),
    }
    upright = spine.inverse.least_peak_tension(0.0, 0.0, 0.0, pretension=True, ratings=ratings)[0]
    metrics["lp_upright_over_rating"] = upright
    if taut_lp:
        taut = [p["lp_taut_over_rating"] for p in solved]
        metrics["lp_taut_peak_over_rating"] = min(max(taut, default=1e3), 1e3)
        metrics["lp_taut_held_share"] = sum(f <= 1.0 + 1e-9 for f in taut) / n
        metrics["lp_taut_upright_over_rating"] = spine.inverse.least_peak_tension(
            0.0, 0.0, 0.0, pretension=False, ratings=ratings
        )[0]
    if np.ptp(ratings) == 0:  # one rating for every cable: the load factors are tensions over it
        r = float(ratings[0])
        metrics["least_peak_tension_N"] = {
            "pretensioned": {"upright": upright * r, "workspace": metrics["lp_peak_over_rating"] * r},
        }
        if taut_lp:
            metrics["least_peak_tension_N"]["taut"] = {
                "upright": metrics["lp_taut_upright_over_rating"] * r,
                "workspace": metrics["lp_taut_peak_over_rating"] * r,
            }
    return metrics
