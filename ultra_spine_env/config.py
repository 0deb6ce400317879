"""Configuration as data: YAML files loaded into frozen, typed dataclasses.

Every field declares its type and its allowed range in the dataclass metadata; `from_mapping`
checks unknown keys, types and ranges and raises `ConfigError` naming the file, the key, the value
and what was expected.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from .errors import ConfigError

T = TypeVar("T")

#: The configs the registered ids need (spine, actuation, env), shipped inside the package.
CONFIG_DIR = Path(__file__).resolve().parent / "configs"


def spec(
    doc: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple | None = None,
    default: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field with a docstring, a numeric range and/or a set of choices."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, (list, dict, set)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def did_you_mean(name: str, options) -> str:
    """ " (did you mean 'x'?)" for the option closest to a misspelt `name`, "" when none is close."""
    close = difflib.get_close_matches(str(name), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def type_error(value: Any, expected: str) -> str:
    """The message of a value of the wrong type: "type error: expected <expected>, got <value> (<its type>)"."""
    return f"type error: expected {expected}, got {value!r} ({type(value).__name__})"


def _expected_range(meta: Mapping[str, Any]) -> str:
    lo, hi = meta.get("lo"), meta.get("hi")
    left = "(" if meta.get("lo_open") else "["
    if lo is None and hi is None:
        return ""
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"


def _check_value(value: Any, tp: Any, meta: Mapping[str, Any], key: str, source: str | None) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for candidate in (a for a in args if a is not type(None)):
            try:
                return _check_value(value, candidate, meta, key, source)
            except ConfigError as err:
                errors.append(err)
        raise (
            errors[0]
            if len(errors) == 1
            else ConfigError(
                f"value {value!r} fits none of the expected forms: "
                + "; ".join(str(e).split(": ")[-1] for e in errors),
                source=source,
                key=key,
            )
        )
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(type_error(value, "a list"), source=source, key=key)
        item_tp = args[0] if args else Any
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_check_value(v, item_tp, meta, f"{key}[{i}]", source) for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"expected a list of {len(args)} values, got {value!r}", source=source, key=key)
        return tuple(_check_value(v, a, meta, f"{key}[{i}]", source) for i, (a, v) in enumerate(zip(args, value)))
    if dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, source=source, prefix=f"{key}.")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(type_error(value, "true or false"), source=source, key=key)
        return value
    if tp in (int, float):
        expected = "a whole number (int)" if tp is int else "a number (float)"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(type_error(value, expected), source=source, key=key)
        if tp is int and not float(value).is_integer():
            raise ConfigError(type_error(value, expected), source=source, key=key)
        value = tp(value)
        if not math.isfinite(value):
            raise ConfigError(f"expected a finite number, got {value!r}", source=source, key=key)
        lo, hi = meta.get("lo"), meta.get("hi")
        bad = (lo is not None and (value <= lo if meta.get("lo_open") else value < lo)) or (
            hi is not None and value > hi
        )
        if bad:
            raise ConfigError(
                f"value {value!r} is out of range, expected {_expected_range(meta)}", source=source, key=key
            )
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(type_error(value, "a string"), source=source, key=key)
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(
                f"value {value!r} is not one of {list(choices)}{did_you_mean(value, choices)}", source=source, key=key
            )
        return value
    if tp is dict or origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(type_error(value, "a mapping of keys"), source=source, key=key)
        return value
    if tp is Any:
        return value
    raise TypeError(f"unsupported config field type {tp!r} for {key}")


def from_mapping(cls: type[T], data: Any, *, source: str | Path | None = None, prefix: str = "") -> T:
    """Build the frozen dataclass `cls` from a mapping, checking keys, types and ranges.

    Raises:
        ConfigError: unknown key, missing key, wrong type, or value out of range.
    """
    source = str(source) if source is not None else None
    if not isinstance(data, Mapping):
        raise ConfigError(f"expected a mapping of keys, got {data!r}", source=source, key=prefix.rstrip(".") or None)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown key(s) {unknown}{did_you_mean(unknown[0], fields)}; expected keys are {sorted(fields)}",
            source=source,
            key=prefix + str(unknown[0]),
        )
    kwargs = {}
    for name, f in fields.items():
        key = prefix + name
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError("missing required key", source=source, key=key)
            continue
        kwargs[name] = _check_value(data[name], hints[name], f.metadata, key, source)
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        try:
            check()
        except ConfigError as err:
            if err.source is None:
                raise ConfigError(str(err), source=source, key=None) from None
            raise
    return obj


def fields_markdown(cls: type, *, keys: Mapping[str, Any] | None = None) -> str:
    """Every field of the config dataclass `cls` as a Markdown table, from the fields' `spec`s: its dotted key,
    type, allowed range or choices, default ("required" without one) and meaning. A nested dataclass's fields
    follow its row as `field.sub` (those of a list of dataclasses as `field[].sub`), the keys `--set` and
    `gym.make` overrides take. `keys` gives the allowed names of mapping fields by dotted key: an iterable of
    names (e.g. `{"reward": Task.reward_terms}`) or a sentence. The documentation site calls it when it is
    built (docs/hooks.py), so its tables are the code's."""
    lines = ["| key | type | range or choices | default | meaning |", "|---|---|---|---|---|"]
    _field_rows(cls, "", dict(keys or {}), lines)
    return "\n".join(lines)


def _field_rows(cls: type, prefix: str, keys: dict[str, Any], lines: list[str]) -> None:
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key, tp, meta = prefix + f.name, hints[f.name], f.metadata
        if f.default is not dataclasses.MISSING:
            default = _yaml_value(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = _yaml_value(f.default_factory())
        else:
            default = "required"
        allowed = _expected_range(meta) and f"`{_expected_range(meta)}`"
        if meta.get("choices"):
            allowed = ", ".join(f"`{c}`" for c in meta["choices"])
        if key in keys:
            names = keys[key]
            allowed = names if isinstance(names, str) else "keys: " + ", ".join(f"`{n}`" for n in sorted(names))
        cells = (f"`{key}`", _type_name(tp), allowed, default, meta.get("doc", ""))
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
        for nested, suffix in _nested_dataclasses(tp):
            _field_rows(nested, f"{key}{suffix}.", keys, lines)


def _nested_dataclasses(tp: Any) -> list[tuple[type, str]]:
    """The dataclasses inside a field's type, with the key suffix of their fields ("" or "[]" for a list)."""
    if dataclasses.is_dataclass(tp):
        return [(tp, "")]
    args = [a for a in typing.get_args(tp) if a is not type(None) and a is not Ellipsis]
    if typing.get_origin(tp) is tuple:
        return [(a, "[]") for a in dict.fromkeys(args) if dataclasses.is_dataclass(a)]
    return [n for a in args for n in _nested_dataclasses(a)]


def _type_name(tp: Any) -> str:
    """A field's type in words: `float`, `float or null`, `list of float`, `[float, float]`, `mapping`, ..."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        names = [_type_name(a) for a in args if a is not type(None)]
        if type(None) in args:
            names.append("null")
        return ", ".join(names[:-1]) + " or " + names[-1]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if tp is dict or origin is dict:
        return "mapping"
    if tp is Any:
        return "any"
    return getattr(tp, "__name__", str(tp))


def _yaml_value(value: Any) -> str:
    """A default as a YAML config writes it (`true`, `null`, `[0.1, 0.2]`); a dataclass's: its fields'."""
    if dataclasses.is_dataclass(value):
        return "its fields' defaults"
    if isinstance(value, tuple):
        value = list(value)
    text = yaml.safe_dump(value, default_flow_style=True).strip()  # a scalar's ends with "\n..."
    return f"`{text.removesuffix('...').strip()}`"


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file; a missing file or a YAML syntax error becomes a `ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}", source=str(path))
    try:
        with path.open() as fh:
            return yaml.safe_load(fh)
    except yaml.YAMLError as err:
        raise ConfigError(f"not valid YAML: {err}", source=str(path)) from None


def config_names(kind: str) -> list[str]:
    """Names of the configs of `kind` ("spine", "actuation", "env") shipped with the package."""
    return sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.yaml"))


def resolve_config(path_or_name: str | Path, kind: str) -> Path:
    """A config path, or the name of one shipped under the package's `configs/<kind>/` (with or without
    `.yaml`): a path that exists wins, then a shipped name."""
    p = Path(path_or_name)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    if p.name == str(path_or_name) or p.suffix == "":
        candidate = CONFIG_DIR / kind / (p.name if p.suffix else f"{p.name}.yaml")
        if candidate.is_file():
            return candidate
    if p.is_file():
        return p
    raise ConfigError(
        f"no {kind} config {str(path_or_name)!r}: not a file, and not one of the shipped names {config_names(kind)}",
        source=str(path_or_name),
    )


@dataclasses.dataclass(frozen=True)
class VertebraParts:
    """A vertebra's mass by part, for `inertia: parts` (the core takes what the rods and nodes leave of `mass`)."""

    rod_mass: float = spec("mass of each of the four rods (tube, spring, cable) [kg]", lo=0.0, hi=100.0, default=0.02)
    node_mass: float = spec("mass of the fitting at each node [kg]", lo=0.0, hi=100.0, default=0.01)
    core_radius: float = spec(
        "radius of the core, a solid sphere at the centroid [m]", lo=0.0, lo_open=True, hi=1.0, default=0.03
    )


INERTIA_MODELS = ("rods", "point_masses", "parts")
#: The cable kinds a spine config's per-cable tables (`spring_ratings`, `spring_stiffnesses`) may name.
CABLE_KINDS = ("vertical", "saddle")
_CABLE_NAME = re.compile(r"vert_[A-D]_\d+_\d+|saddle_(DA|CA|CB|DB)_\d+_\d+")
INTEGRATORS = ("euler", "implicitfast")
#: (integrator, timestep [s]) per cable model where the config leaves them out: the fastest setting whose
#: top vertebra stays within 0.5 mm and 2.5 mrad of an RK4 reference over 5 s episodes from upright, bent
#: and twisted starts, with the spindles driven at every timestep, and with at least 2.5 times margin to the
#: stability limit (`ultra-spine bench --only accuracy`, docs/benchmarks.md).
SIMULATION_DEFAULTS = {"routed": ("euler", 0.004), "segmented": ("euler", 0.0005)}


@dataclasses.dataclass(frozen=True)
class SpineConfig:
    """The robot's numbers (docs/design.md). Units in brackets."""

    n_vertebrae: int = spec("vertebra count, the bottom one fixed", lo=2, hi=50)
    edge_length: float = spec("tetrahedron edge length L [m]", lo=0.0, lo_open=True, hi=10.0)
    spacing: float = spec("upright centroid-to-centroid spacing [m]", lo=0.0, lo_open=True, hi=10.0)
    mass: float = spec("mass of one vertebra [kg]", lo=0.0, lo_open=True, hi=1000.0)
    stiffness: float = spec("spring constant K of every cable [N/m]", lo=0.0, lo_open=True, hi=1e7)
    damping: float = spec("cable damping [N s/m] (NTRT's value; not in the paper)", lo=0.0, hi=1e5)
    q_min: float = spec("minimum cable force density of the inverse statics [N/m]", lo=0.0, hi=1e6)
    gravity: float = spec("gravitational acceleration along -z [m/s^2]", lo=0.0, hi=100.0)
    cable_model: str = spec("cable model", choices=("segmented", "routed"))
    timestep: float | None = spec(
        "MuJoCo timestep [s] (none: the cable model's default, SIMULATION_DEFAULTS)",
        lo=0.0,
        lo_open=True,
        hi=0.05,
        default=None,
    )
    integrator: str | None = spec(
        "MuJoCo integrator (none: the cable model's default, SIMULATION_DEFAULTS)", choices=INTEGRATORS, default=None
    )
    inertia: str = spec(
        "how a vertebra's mass is spread: uniform rods from the centroid to the nodes (NTRT's model), "
        "point masses at the nodes (the statics' load model), or parts (core, rods, nodes)",
        choices=INERTIA_MODELS,
        default="rods",
    )
    parts: VertebraParts = spec("the parts of `inertia: parts`", default=VertebraParts())
    rod_radius: float = spec(
        "radius of the vertebra rods (the prototype's tubes) [m]; neighbouring vertebrae's rods collide",
        lo=0.0,
        lo_open=True,
        hi=1.0,
        default=0.00635,
    )
    rod_contacts: bool = spec("collide the rods of neighbouring vertebrae", default=True)
    tension_limit: float = spec(
        "cable tension limit [N] (an episode ends above it)", lo=0.0, lo_open=True, hi=1e7, default=300.0
    )
    spring_rating: float = spec(
        "the springs' rated largest load [N] (Table 3: 7.03 lbf; info['over_rating'] reports cables above it)",
        lo=0.0,
        lo_open=True,
        hi=1e7,
        default=31.3,
    )
    spring_ratings: dict = spec(
        "ratings [N] of particular cables, by cable name or kind ('vertical', 'saddle'), over spring_rating",
        default={},
    )
    spring_stiffnesses: dict = spec(
        "spring constants K [N/m] of particular cables, by cable name or kind ('vertical', 'saddle'), over "
        "stiffness (the MuJoCo model, the statics and the nominal hardware use them)",
        default={},
    )
    q_mins: dict = spec(
        "minimum force densities [N/m] of particular cables, by cable name or kind ('vertical', 'saddle'), over "
        "q_min (e.g. the actuated verticals pretensioned harder than the saddles)",
        default={},
    )
    layout: str | None = spec(
        "the spine's own actuation layout (configs/actuation name or path): an env config uses it unless a "
        "layout is given explicitly (none: the env config's)",
        default=None,
    )
    eyelet_friction: float = spec(
        "friction coefficient of every eyelet a routed cable passes (capstan: the tension changes by exp(mu theta) "
        "over a wrap angle theta while the cable slides; 0: frictionless)",
        lo=0.0,
        hi=2.0,
        default=0.0,
    )
    extra_mass: tuple[float, ...] = spec(
        "mass on each moving vertebra beyond `mass` [kg], vertebra 1 first (the spindles mounted there: "
        "SpineDesign adds them from the layout)",
        lo=0.0,
        hi=1000.0,
        default=(),
    )

    def validate(self) -> None:
        if self.extra_mass and len(self.extra_mass) != self.n_vertebrae - 1:
            raise ConfigError(
                f"extra_mass has {len(self.extra_mass)} values, expected one per moving vertebra "
                f"({self.n_vertebrae - 1})",
                key="extra_mass",
            )
        for table in ("spring_ratings", "spring_stiffnesses", "q_mins"):
            for key in getattr(self, table):
                if key not in CABLE_KINDS and not _CABLE_NAME.fullmatch(str(key)):
                    raise ConfigError(
                        f"unknown cable or kind {key!r}{did_you_mean(key, CABLE_KINDS)}; expected a kind "
                        f"{list(CABLE_KINDS)} or a cable name (e.g. 'vert_A_0_3', 'saddle_DA_0_1')",
                        key=f"{table}.{key}",
                    )
        for key, value in self.spring_ratings.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1e7:
                raise ConfigError(f"rating {value!r} is not a load in (0, 1e7] N", key=f"spring_ratings.{key}")
        for key, value in self.q_mins.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1e6:
                raise ConfigError(f"force density {value!r} is not in [0, 1e6] N/m", key=f"q_mins.{key}")
        for key, value in self.spring_stiffnesses.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1e7:
                raise ConfigError(
                    f"spring constant {value!r} is not a stiffness in (0, 1e7] N/m", key=f"spring_stiffnesses.{key}"
                )

    def simulation(self, cable_model=None) -> tuple[str, float]:
        """(integrator, timestep [s]) for `cable_model` (a name or a `CableSet`; default: the config's): the
        config's own, else the cable model's default."""
        model = getattr(cable_model, "model", cable_model) or self.cable_model
        integrator, timestep = SIMULATION_DEFAULTS[model]
        return self.integrator or integrator, self.timestep or timestep

    def vertebra_masses(self) -> np.ndarray:
        """Each moving vertebra's mass (n-1,) [kg]: `mass` plus its `extra_mass`."""
        extra = np.asarray(self.extra_mass, dtype=float) if self.extra_mass else 0.0
        return np.full(self.n_vertebrae - 1, float(self.mass)) + extra

    def spring_rating_of(self, cables) -> np.ndarray:
        """The rated load [N] of each of `cables` (`geometry.Cable`s): by name, else by kind, else
        `spring_rating`."""
        r = self.spring_ratings
        return np.array([float(r.get(c.name, r.get(c.kind, self.spring_rating))) for c in cables])

    def stiffness_of(self, cables) -> np.ndarray:
        """The spring constant K [N/m] of each of `cables` (`geometry.Cable`s): by name, else by kind, else
        `stiffness`."""
        k = self.spring_stiffnesses
        return np.array([float(k.get(c.name, k.get(c.kind, self.stiffness))) for c in cables])

    def q_min_of(self, cables) -> np.ndarray:
        """The minimum force density [N/m] of each of `cables` (`geometry.Cable`s): by name, else by kind, else
        `q_min`."""
        q = self.q_mins
        return np.array([float(q.get(c.name, q.get(c.kind, self.q_min))) for c in cables])

    @property
    def height(self) -> float:
        """Tetrahedron height h = L / sqrt(2) [m]."""
        return self.edge_length / math.sqrt(2.0)

    def replace(self, **changes: Any) -> SpineConfig:
        """A copy with some fields changed, validated like a loaded file."""
        data = dataclasses.asdict(self)
        data.update(changes)
        return from_mapping(SpineConfig, data, source="<override>")


def load_spine_config(path_or_name: str | Path = "paper", **overrides: Any) -> SpineConfig:
    """Load `configs/spine/<name>.yaml` (or a path) into a `SpineConfig`; keyword overrides win."""
    path = resolve_config(path_or_name, "spine")
    data = load_yaml(path)
    if isinstance(data, Mapping) and overrides:
        data = {**data, **overrides}
    return from_mapping(SpineConfig, data, source=path)
