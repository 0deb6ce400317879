"""A design's variables and their checks: `Design` (the spine's vertebra mass, spacing and pretension, its springs,
layout, drum radius and drum ratios), the paper's own (`PAPER_DESIGN`), and a design from a design file's mapping
(`design_from_mapping`, `spring_from_mapping`) or from a spine config (`design_from_spine`).

The spine config and layout a design makes: `spine`; its evaluation over the workspace grid: `workspace`.
Units: m, kg, N, N/m, rad.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ultra_spine_env.actuation import load_layout
from ultra_spine_env.config import did_you_mean, load_spine_config
from ultra_spine_env.errors import ConfigError

from .springs import (
    INCH,
    NAMED_SPRINGS,
    TABLE3_SPRING,
    ExtensionSpring,
    Spring,
    StatedSpring,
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
#: The vertebra mass the paper projects [kg] (§4.1: 1.6 kg is a safety factor of 2 above it).
PROJECTED_MASS = 0.8


@dataclass(frozen=True)
class Design:
    """The design variables (`candidate`'s module docstring). Units: kg, N/m, m.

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
