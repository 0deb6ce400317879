"""The design study's search space (`ultra_spine_agents.design.study`, docs/design-study.md): the continuous
variables and their ranges (`VARIABLES`: masses [kg], spring rates [N/m], spacing [m], the springs' wire [in] and
their shares of the tube), the layouts and drum ratios searched, a study's settings (`StudySpec`, study.json), the
candidates a study starts from (`seed_trials`), Optuna's distributions and an asked trial's parameters
(`distributions`, `suggest`), and the `Design` of a parameter set (`design_of`).

`ultra_spine_agents.design.study` re-exports the public names here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ultra_spine_env.errors import ConfigError

from .candidate import GRID, LAYOUTS, THETA_MAX, Design
from .springs import (
    INCH,
    TABLE3_OUTER_DIAMETER,
    TABLE3_STIFFNESS,
    TABLE3_TUBE,
    Tube,
    spring_for,
    spring_in_tube,
    tube_shares,
)

#: The continuous variables and their default ranges: name -> (low, high, step, unit).
VARIABLES: dict[str, tuple[float, float, float, str]] = {
    "mass": (0.8, 1.6, 0.05, "kg"),
    "q_min": (20.0, 400.0, 10.0, "N/m"),
    "q_min_vertical": (100.0, 1200.0, 20.0, "N/m"),
    "spacing": (0.055, 0.085, 0.0025, "m"),
    "travel_share": (0.5, 0.95, 0.01, ""),
    "vertical_wire_in": (0.015, 0.070, 0.001, "in"),
    "vertical_index_share": (0.0, 1.0, 0.02, ""),
    "vertical_coils_share": (0.0, 1.0, 0.02, ""),
    "vertical_initial": (0.0, 1.0, 0.05, ""),
    "saddle_wire_in": (0.015, 0.070, 0.001, "in"),
    "saddle_index_share": (0.0, 1.0, 0.02, ""),
    "saddle_coils_share": (0.0, 1.0, 0.02, ""),
    "saddle_initial": (0.0, 1.0, 0.05, ""),
}
#: What the spring variables are: the wire [in] (stocked in thousandths), the index and active coils as shares of
#: what the tube leaves room for (`springs.spring_in_tube`), the initial tension as a share of the most coiling
#: gives (the preferred range's top).
#: The drum ratios each layout may take (`candidate.RATIO_CHOICES`; Table 2's are the columns layout's).
LAYOUT_RATIOS = {"columns": ("layout", "table2", "fitted"), "prototype": ("layout", "fitted")}
SAMPLERS = ("tpe", "nsga2", "random")

#: A design the search starts from: the paper's, with a spring near Table 3's designed by the formulas (0.032 in
#: music wire, index 6.8: 0.25 in outer diameter; about 6.96 lbf/in) on every cable.
SEED_PARAMS = {
    "layout": "columns",
    "ratios_columns": "layout",
    "mass": 1.6,
    "q_min": 200.0,
    "q_min_vertical": 200.0,
    "spacing": 0.075,
    "travel_share": 0.9,
}


def seed_trials(spec: StudySpec) -> list[dict[str, Any]]:
    """The candidates a study starts from: the paper's design (`seed_params`) with every layout and drum-ratio choice
    the study searches, so that the sampler has met each."""
    dists = distributions(spec)
    base = {k: v for k, v in seed_params(spec).items() if not k.startswith("ratios_")}
    out = []
    for layout in spec.layouts:
        for ratios in LAYOUT_RATIOS[layout]:
            params = {**base, "layout": layout, f"ratios_{layout}": ratios}
            out.append({k: v for k, v in params.items() if k in dists})
    return out


def seed_params(spec: StudySpec) -> dict[str, Any]:
    """`SEED_PARAMS` with Table 3's spring (`springs.spring_for`) on both cable kinds, as shares of the study's tube
    (on the variables' steps and within their ranges)."""
    spring = spring_for(0.032 * INCH, TABLE3_OUTER_DIAMETER, TABLE3_STIFFNESS)
    index_share, coils_share = tube_shares(spring, spec.tube)
    params = dict(SEED_PARAMS)
    for kind in ("vertical", "saddle"):
        params.update(
            {
                f"{kind}_wire_in": 0.032,
                f"{kind}_index_share": index_share,
                f"{kind}_coils_share": coils_share,
                f"{kind}_initial": 0.0,
            }
        )
    out = {}
    for k, v in params.items():
        if k in spec.variables:
            lo, hi, step = spec.variables[k]
            v = min(hi, max(lo, lo + round((v - lo) / step) * step))
        out[k] = v
    return out


@dataclass
class StudySpec:
    """A study's settings (study.json).

    Attributes:
        candidates: designs to evaluate in all.
        minutes: the time box [min] (0: none): no new candidate starts after it.
        grid, theta_max: the workspace grid (poses per axis) and its extent [rad per gap].
        layouts: the layouts searched.
        tube: where the springs must fit.
        seed: the sampler's seed.
        sampler: "tpe" (multi-objective TPE, multivariate: the default, which found designs that hold the whole
            workspace in fewer candidates than NSGA-II here), "nsga2" (NSGA-II) or "random".
        population: NSGA-II's population per generation.
        max_stiffness: the largest spring constant a cable may have [N/m] (0: no limit): the spine stays compliant
            (the paper's springs: 1220 N/m) and the envs simulate it at their timestep (Euler at 4 ms holds a spine
            of 5000 N/m springs; at 35 kN/m it diverges: docs/design-study.md).
        slack_margin: the tension [N] every cable keeps above its spring's initial tension at a held pose (2 N: the
            spread of a spring maker's initial tension, about 15 % of the study's largest, survives it).
        variables: the continuous variables' ranges, (low, high, step) by name (`VARIABLES`).
    """

    candidates: int = 500
    minutes: float = 9.0
    grid: int = GRID
    theta_max: float = THETA_MAX
    layouts: tuple[str, ...] = LAYOUTS
    tube: Tube = TABLE3_TUBE
    seed: int = 0
    sampler: str = "tpe"
    population: int = 24
    max_stiffness: float = 5000.0
    slack_margin: float = 2.0
    variables: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: {k: v[:3] for k, v in VARIABLES.items()}
    )

    def __post_init__(self) -> None:
        checks = (
            ("candidates", self.candidates, 1, 1e6),
            ("minutes", self.minutes, 0.0, 1e5),
            ("grid", self.grid, 2, 101),
            ("theta_max", self.theta_max, 0.0, 0.26),
            ("population", self.population, 2, 1e4),
            ("max_stiffness", self.max_stiffness, 0.0, 1e7),
            ("slack_margin", self.slack_margin, 0.0, 1e4),
        )
        for key, value, lo, hi in checks:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise ConfigError(f"value {value!r} is out of range, expected [{lo:g}, {hi:g}]", key=key)
        if self.theta_max <= 0:
            raise ConfigError(f"value {self.theta_max!r} is out of range, expected (0, 0.26]", key="theta_max")
        from ultra_spine_env.config import did_you_mean

        for name in self.layouts:
            if name not in LAYOUTS:
                raise ConfigError(
                    f"unknown layout {name!r}{did_you_mean(name, LAYOUTS)}; expected one of {list(LAYOUTS)}",
                    key="layouts",
                )
        if not self.layouts:
            raise ConfigError("no layout to search", key="layouts")
        if self.sampler not in SAMPLERS:
            raise ConfigError(
                f"unknown sampler {self.sampler!r}{did_you_mean(self.sampler, SAMPLERS)}; expected one of "
                f"{list(SAMPLERS)}",
                key="sampler",
            )
        for name, bounds in self.variables.items():
            if name not in VARIABLES:
                raise ConfigError(
                    f"unknown variable {name!r}{did_you_mean(name, VARIABLES)}; expected one of {list(VARIABLES)}",
                    key=f"variables.{name}",
                )
            lo, hi, step = bounds
            if not (lo <= hi and step > 0):
                raise ConfigError(f"range {list(bounds)} needs low <= high and a step > 0", key=f"variables.{name}")
            if lo < 0:
                raise ConfigError(f"range {list(bounds)} is negative: {name} is a size", key=f"variables.{name}")

    def to_dict(self) -> dict:
        """JSON-ready."""
        d = dataclasses.asdict(self)
        d["tube"] = self.tube.to_dict()
        d["layouts"] = list(self.layouts)
        d["variables"] = {k: list(v) for k, v in self.variables.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> StudySpec:
        """The inverse of `to_dict`."""
        d = dict(d)
        t = d.pop("tube")
        tube = Tube(t["inner_diameter_m"], t["length_m"], t["springs"], t["clearance_m"])
        variables = {k: tuple(v) for k, v in d.pop("variables").items()}
        return cls(tube=tube, variables=variables, layouts=tuple(d.pop("layouts")), **d)


# --- the search space ---
def distributions(spec: StudySpec) -> dict[str, Any]:
    """Every parameter's Optuna distribution (the ratios' per layout: `ratios_<layout>`)."""
    import optuna.distributions as od

    out: dict[str, Any] = {"layout": od.CategoricalDistribution(list(spec.layouts))}
    for layout in spec.layouts:
        out[f"ratios_{layout}"] = od.CategoricalDistribution(list(LAYOUT_RATIOS[layout]))
    for name, (lo, hi, step) in spec.variables.items():
        out[name] = od.FloatDistribution(lo, hi, step=step) if hi > lo else od.FloatDistribution(lo, lo + step)
    return out


def suggest(trial: Any, spec: StudySpec) -> dict[str, Any]:
    """The parameters of an asked Optuna trial."""
    params: dict[str, Any] = {"layout": trial.suggest_categorical("layout", list(spec.layouts))}
    layout = params["layout"]
    key = f"ratios_{layout}"
    params[key] = trial.suggest_categorical(key, list(LAYOUT_RATIOS[layout]))
    for name, (lo, hi, step) in spec.variables.items():
        params[name] = trial.suggest_float(name, lo, hi, step=step) if hi > lo else lo
    return params


def design_of(params: dict[str, Any], tube: Tube = TABLE3_TUBE) -> Design:
    """The `Design` of a parameter set (`suggest`'s), its springs sized for `tube`."""
    springs = {
        kind: spring_in_tube(
            params[f"{kind}_wire_in"] * INCH,
            params[f"{kind}_index_share"],
            params[f"{kind}_coils_share"],
            params[f"{kind}_initial"],
            tube,
        )
        for kind in ("vertical", "saddle")
    }
    layout = params["layout"]
    return Design(
        layout=layout,
        mass=params["mass"],
        q_min=params["q_min"],
        q_min_vertical=params["q_min_vertical"],
        spacing=params["spacing"],
        travel_share=params["travel_share"],
        ratios=params[f"ratios_{layout}"],
        springs=springs,
    )
