"""A robot's hardware as a file: one spine's gear ratios, springs, rest-length offsets, masses, eyelet friction
and actuation delay, for the robot on the bench (docs/lab.md).

Every episode of an env draws its hardware from the reset seed (`plant.Hardware`); a lab has one robot, whose
numbers are what they are. `HardwareSpec` is that one robot: the arrays of `plant.Hardware` for one spine
plus what the randomisation does not draw today, each cable's rest-length offset [m] and the actuation delay
[s]. `save` writes it as JSON, `load` reads it back for a design (`plant.SpineDesign`) and refuses a file of
another spine config, cable model or spindle layout, naming both. Everything but the robot's identity may be
left out of a file written by hand: what is missing is the nominal value.

The file (format ``ultra-spine-hardware/1``)::

    {
      "format": "ultra-spine-hardware/1",
      "robot": {"spine": "paper", "cable_model": "routed", "layout": "columns", "n_vertebrae": 5,
                "cables": ["vert_A_0_1", ...], "spindles": ["column_A", ...]},
      "source": "drawn by UltraSpine/Bend-v2 ... seed 7",
      "drum_radius_m": 0.01116,
      "drums": [{"cable": "vert_A_0_1", "spindle": "column_A", "ratio": 0.893, "nominal_ratio": 1.0}, ...],
      "cables": [{"name": "vert_A_0_1", "stiffness_N_per_m": 1174.4, "damping_N_s_per_m": 10.0,
                  "rest_offset_m": 0.0}, ...],
      "vertebrae": [{"vertebra": 1, "mass_kg": 1.64, "mass_scale": 1.025}, ...],
      "eyelet_friction": [],
      "actuation_delay_s": 0.0,
      "identification": {...}          (optional: what `ultra-spine identify` found, with its intervals)
    }

A drum is a nonzero entry of the coupling matrix G (cable c wound by spindle s at the signed ratio G[c, s]);
the rest lengths of the robot are L0 = L0_neutral + rest_offset - X G phi (`actuation.Actuation`). No MuJoCo
here: the module reads and writes numbers (it imports `plant` only to build a `plant.Hardware`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .config import did_you_mean
from .errors import ConfigError

#: The file format's name and version.
FORMAT = "ultra-spine-hardware/1"
_TOP_KEYS = (
    "format",
    "robot",
    "source",
    "drum_radius_m",
    "drums",
    "cables",
    "vertebrae",
    "eyelet_friction",
    "actuation_delay_s",
    "identification",
)
_CABLE_KEYS = ("name", "stiffness_N_per_m", "damping_N_s_per_m", "rest_offset_m")
_DRUM_KEYS = ("cable", "spindle", "ratio", "nominal_ratio")
_VERTEBRA_KEYS = ("vertebra", "mass_kg", "mass_scale")
#: Largest actuation delay a file may give [s] (the env config's bound).
MAX_DELAY = 1.0


def robot_identity(design: Any) -> dict[str, Any]:
    """What a hardware file names of the robot it belongs to: the spine config, cable model, layout, vertebra
    count, cable names and spindle names of `design` (a `plant.SpineDesign`)."""
    return {
        "spine": design.spine_name,
        "cable_model": design.cable_model,
        "layout": design.layout.name,
        "n_vertebrae": int(design.spine_cfg.n_vertebrae),
        "cables": list(design.cable_names),
        "spindles": list(design.layout.spindle_names),
    }


def describe_robot(robot: Mapping[str, Any]) -> str:
    """A robot identity in words: "spine 'paper', routed cables, layout 'columns' (5 vertebrae, 32 cables, 4
    spindles)"."""
    return (
        f"spine {robot.get('spine')!r}, {robot.get('cable_model')} cables, layout {robot.get('layout')!r} "
        f"({robot.get('n_vertebrae')} vertebrae, {len(robot.get('cables') or ())} cables, "
        f"{len(robot.get('spindles') or ())} spindles)"
    )


@dataclass(frozen=True, eq=False)
class HardwareSpec:
    """One robot's hardware (module docstring), the arrays in the design's cable and spindle order.

    Attributes:
        robot: the robot it belongs to (`robot_identity`).
        G: coupling matrix (n_cables, n_spindles): the drums' signed gear ratios (zero where nothing is wound).
        stiffness: each cable's spring constant (n_cables,) [N/m].
        damping: each cable's damping (n_cables,) [N s/m].
        rest_offset: each cable's rest length minus the nominal one at the same spindle angles (n_cables,) [m].
        mass_scale: each moving vertebra's mass (and inertia) over the config's (n_moving,) [-].
        friction: each eyelet's friction coefficient (n_eyelets,) [-] (empty: frictionless, or not modelled).
        delay: the actuation delay [s]: a command takes effect this long after it is given.
        source: where the numbers come from (a seed's draw, an identification, by hand).
        identification: what an identification reported (estimates, intervals, what the data determine), or None.
    """

    robot: dict[str, Any]
    G: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    rest_offset: np.ndarray
    mass_scale: np.ndarray
    friction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    delay: float = 0.0
    source: str = ""
    identification: dict[str, Any] | None = None

    # --- construction ---
    @classmethod
    def nominal(cls, design: Any, source: str = "nominal") -> HardwareSpec:
        """The nominal robot of `design`: its coupling matrix, the config's K, damping and masses, no offsets,
        no friction, no delay."""
        from .hardware import nominal_stiffness

        cfg, n_c = design.spine_cfg, len(design.cable_names)
        return cls(
            robot_identity(design),
            design.actuation.G.copy(),
            nominal_stiffness(design),
            np.full(n_c, float(cfg.damping)),
            np.zeros(n_c),
            np.ones(cfg.n_vertebrae - 1),
            np.zeros(0),
            0.0,
            source,
        )

    @classmethod
    def from_hardware(
        cls,
        hardware: Any,
        design: Any,
        rest_offset: np.ndarray | None = None,
        delay: float = 0.0,
        source: str = "",
    ) -> HardwareSpec:
        """The spec of one spine's `plant.Hardware` (unbatched, `Hardware.spine(i)`) of `design`, with the
        rest-length offsets [m] (default none) and actuation delay [s] it does not hold."""
        n_c = len(design.cable_names)
        friction = np.zeros(0) if hardware.friction is None else np.array(hardware.friction, dtype=float)
        spec = cls(
            robot_identity(design),
            np.array(hardware.G, dtype=float),
            np.array(hardware.stiffness, dtype=float),
            np.array(hardware.damping, dtype=float),
            np.zeros(n_c) if rest_offset is None else np.array(rest_offset, dtype=float),
            np.array(hardware.mass_scale, dtype=float),
            friction,
            float(delay),
            source,
        )
        spec.check(design)
        return spec

    def with_changes(self, **changes: Any) -> HardwareSpec:
        """A copy with some fields changed (`dataclasses.replace`)."""
        return replace(self, **changes)

    # --- what it means ---
    def masses(self, design: Any) -> np.ndarray:
        """Each moving vertebra's mass (n_moving,) [kg]: the config's (with the layout's spindles) times
        `mass_scale`."""
        return design.spine_cfg.vertebra_masses() * self.mass_scale

    def rest_lengths(self, design: Any, phi: np.ndarray) -> np.ndarray:
        """This robot's rest lengths [m] at spindle angles `phi` [rad]: L0_neutral + rest_offset - X G phi."""
        return design.actuation.rest_lengths(np.asarray(phi, dtype=float), self.G) + self.rest_offset

    def gear_ratio_error(self, design: Any) -> np.ndarray:
        """Each wound drum's relative ratio error G / G_nominal - 1, in the order of `np.nonzero(G_nominal)`."""
        G0 = design.actuation.G
        mask = G0 != 0
        return self.G[mask] / G0[mask] - 1.0

    def to_hardware(self):
        """The `hardware.Hardware` of one spine (unbatched arrays, as `Hardware.spine(i)` gives them)."""
        from .hardware import Hardware

        return Hardware(
            self.G.copy(),
            self.stiffness.copy(),
            self.damping.copy(),
            self.mass_scale.copy(),
            self.friction.copy(),
            np.asarray(self.delay),
            self.rest_offset.copy(),
        )

    def check(self, design: Any, source: str | None = None) -> None:
        """Raise ConfigError unless this spec fits `design` (its robot, array shapes, drums where the layout has
        them) and every number is physical (finite, K > 0, damping >= 0, masses > 0, 0 <= delay <= 1 s)."""
        mine = robot_identity(design)
        if _identity_key(self.robot) != _identity_key(mine):
            raise ConfigError(
                f"hardware of {describe_robot(self.robot)} does not fit this env's {describe_robot(mine)}: "
                "a hardware file belongs to one spine config, cable model and layout",
                source=source,
            )
        n_c, n_s, n_m = len(mine["cables"]), len(mine["spindles"]), mine["n_vertebrae"] - 1
        shapes = {
            "G": (self.G, (n_c, n_s)),
            "stiffness": (self.stiffness, (n_c,)),
            "damping": (self.damping, (n_c,)),
            "rest_offset": (self.rest_offset, (n_c,)),
            "mass_scale": (self.mass_scale, (n_m,)),
        }
        for name, (value, shape) in shapes.items():
            if np.shape(value) != shape:
                raise ConfigError(f"{name} has shape {np.shape(value)}, expected {shape}", source=source)
            if not np.all(np.isfinite(value)):
                raise ConfigError(f"{name} has non-finite entries: {np.asarray(value).tolist()}", source=source)
        G0 = design.actuation.G
        stray = np.argwhere((self.G != 0) & (G0 == 0))
        if len(stray):
            c, s = stray[0]
            raise ConfigError(
                f"drum of cable {mine['cables'][c]} on spindle {mine['spindles'][s]}: layout {mine['layout']!r} "
                "winds no such drum",
                source=source,
            )
        flipped = np.argwhere((G0 != 0) & (np.sign(self.G) != np.sign(G0)))
        if len(flipped):
            c, s = flipped[0]
            raise ConfigError(
                f"drum of cable {mine['cables'][c]} on spindle {mine['spindles'][s]} has ratio {self.G[c, s]:.6g}, "
                f"the layout's is {G0[c, s]:.6g}: a drum's ratio keeps its sign (and is not 0)",
                source=source,
            )
        _positive("stiffness", self.stiffness, mine["cables"], source, "N/m")
        _positive("mass_scale", self.mass_scale, [f"vertebra {k}" for k in range(1, n_m + 1)], source, "")
        if np.any(self.damping < 0):
            k = int(np.argmin(self.damping))
            raise ConfigError(
                f"damping of {mine['cables'][k]} is {self.damping[k]:.6g} N s/m, expected >= 0", source=source
            )
        if np.any(np.abs(self.rest_offset) > 0.05):
            k = int(np.argmax(np.abs(self.rest_offset)))
            raise ConfigError(
                f"rest_offset of {mine['cables'][k]} is {self.rest_offset[k]:.6g} m: more than 5 cm off the nominal "
                "rest length (metres expected)",
                source=source,
            )
        if np.size(self.friction) and (not np.all(np.isfinite(self.friction)) or np.any(self.friction < 0)):
            raise ConfigError(f"eyelet_friction must be finite and >= 0, got {self.friction.tolist()}", source=source)
        if not (math.isfinite(self.delay) and 0.0 <= self.delay <= MAX_DELAY):
            raise ConfigError(f"actuation_delay_s is {self.delay!r}, expected in [0, {MAX_DELAY}] s", source=source)

    # --- the file ---
    def to_dict(self, design: Any) -> dict[str, Any]:
        """The JSON document of this spec (module docstring)."""
        self.check(design)
        names, spindles = self.robot["cables"], self.robot["spindles"]
        G0 = design.actuation.G
        masses = self.masses(design)
        doc: dict[str, Any] = {
            "format": FORMAT,
            "robot": dict(self.robot),
            "source": self.source,
            "drum_radius_m": float(design.actuation.X),
            "drums": [
                {
                    "cable": names[c],
                    "spindle": spindles[s],
                    "ratio": float(self.G[c, s]),
                    "nominal_ratio": float(G0[c, s]),
                }
                for c, s in np.argwhere(G0 != 0)
            ],
            "cables": [
                {
                    "name": name,
                    "stiffness_N_per_m": float(k),
                    "damping_N_s_per_m": float(b),
                    "rest_offset_m": float(o),
                }
                for name, k, b, o in zip(names, self.stiffness, self.damping, self.rest_offset)
            ],
            "vertebrae": [
                {"vertebra": v + 1, "mass_kg": float(m), "mass_scale": float(s)}
                for v, (m, s) in enumerate(zip(masses, self.mass_scale))
            ],
            "eyelet_friction": [float(x) for x in self.friction],
            "actuation_delay_s": float(self.delay),
        }
        if self.identification is not None:
            doc["identification"] = _json_safe(self.identification)
        return doc


def _identity_key(robot: Mapping[str, Any]) -> tuple:
    return (
        robot.get("spine"),
        robot.get("cable_model"),
        robot.get("layout"),
        robot.get("n_vertebrae"),
        tuple(robot.get("cables") or ()),
        tuple(robot.get("spindles") or ()),
    )


def _positive(name: str, values: np.ndarray, labels, source, unit: str) -> None:
    if np.any(values <= 0):
        k = int(np.argmin(values))
        raise ConfigError(f"{name} of {labels[k]} is {values[k]:.6g} {unit}, expected > 0".rstrip(), source=source)


def _json_safe(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def save(spec: HardwareSpec, path: str | Path, design: Any) -> Path:
    """Write `spec` (of `design`) to `path` as JSON (module docstring), whole or not at all (a temporary file
    renamed into place). Returns the path."""
    path = Path(path)
    text = json.dumps(spec.to_dict(design), indent=2) + "\n"
    if not path.parent.is_dir():
        raise ConfigError(f"folder {str(path.parent)!r} does not exist", source=str(path))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def from_dict(doc: Any, design: Any, source: str | None = None) -> HardwareSpec:
    """The `HardwareSpec` of a hardware document for `design` (what `load` reads; missing entries nominal).

    Raises:
        ConfigError: not a hardware document, another robot's (naming both), an unknown key (with "did you
            mean"), a cable, spindle or drum the design lacks, or a number that is not physical.
    """
    if not isinstance(doc, Mapping):
        raise ConfigError(f"a hardware file is a JSON object, got {type(doc).__name__}", source=source)
    _known(doc, _TOP_KEYS, "", source)
    if doc.get("format") != FORMAT:
        raise ConfigError(f"format is {doc.get('format')!r}, expected {FORMAT!r}", source=source, key="format")
    robot = doc.get("robot")
    mine = robot_identity(design)
    if not isinstance(robot, Mapping):
        raise ConfigError("the file names no robot (key 'robot': spine, cable_model, layout, ...)", source=source)
    if _identity_key(robot) != _identity_key(mine):
        raise ConfigError(
            f"this hardware file belongs to {describe_robot(robot)}, not to this env's {describe_robot(mine)}: "
            "identify (or draw) the hardware of this robot instead",
            source=source,
        )
    spec = HardwareSpec.nominal(design)
    names, spindles = mine["cables"], mine["spindles"]
    cable_index = {n: i for i, n in enumerate(names)}
    spindle_index = {n: i for i, n in enumerate(spindles)}
    X = doc.get("drum_radius_m")
    if X is not None and not math.isclose(_number(X, "drum_radius_m", source), design.actuation.X, rel_tol=1e-9):
        raise ConfigError(
            f"drum_radius_m is {X}, the layout's is {design.actuation.X}: ratios are relative to the layout's drum "
            "radius",
            source=source,
            key="drum_radius_m",
        )
    G = spec.G.copy()
    for k, drum in enumerate(_list(doc, "drums", source)):
        key = f"drums[{k}]"
        _known(drum, _DRUM_KEYS, key, source)
        c = _lookup(drum, "cable", cable_index, key, source)
        s = _lookup(drum, "spindle", spindle_index, key, source)
        if "ratio" not in drum:
            raise ConfigError("a drum needs its 'ratio'", source=source, key=key)
        if design.actuation.G[c, s] == 0:
            raise ConfigError(
                f"layout {mine['layout']!r} winds no drum of cable {names[c]} on spindle {spindles[s]}",
                source=source,
                key=key,
            )
        G[c, s] = _number(drum["ratio"], f"{key}.ratio", source)
    stiffness, damping, offset = spec.stiffness.copy(), spec.damping.copy(), spec.rest_offset.copy()
    for k, cable in enumerate(_list(doc, "cables", source)):
        key = f"cables[{k}]"
        _known(cable, _CABLE_KEYS, key, source)
        c = _lookup(cable, "name", cable_index, key, source)
        if "stiffness_N_per_m" in cable:
            stiffness[c] = _number(cable["stiffness_N_per_m"], f"{key}.stiffness_N_per_m", source)
        if "damping_N_s_per_m" in cable:
            damping[c] = _number(cable["damping_N_s_per_m"], f"{key}.damping_N_s_per_m", source)
        if "rest_offset_m" in cable:
            offset[c] = _number(cable["rest_offset_m"], f"{key}.rest_offset_m", source)
    scale = spec.mass_scale.copy()
    nominal_mass = design.spine_cfg.vertebra_masses()
    for k, vert in enumerate(_list(doc, "vertebrae", source)):
        key = f"vertebrae[{k}]"
        _known(vert, _VERTEBRA_KEYS, key, source)
        v = vert.get("vertebra")
        if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= len(scale):
            raise ConfigError(f"vertebra is {v!r}, expected a moving vertebra 1..{len(scale)}", source=source, key=key)
        by_mass = by_scale = None
        if "mass_kg" in vert:
            by_mass = _number(vert["mass_kg"], f"{key}.mass_kg", source) / nominal_mass[v - 1]
        if "mass_scale" in vert:
            by_scale = _number(vert["mass_scale"], f"{key}.mass_scale", source)
        if by_mass is not None and by_scale is not None and not math.isclose(by_mass, by_scale, rel_tol=1e-6):
            raise ConfigError(
                f"mass_kg {vert['mass_kg']} is {by_mass:.6g} times the config's {nominal_mass[v - 1]:.6g} kg, but "
                f"mass_scale says {by_scale:.6g}: give one of them",
                source=source,
                key=key,
            )
        value = by_mass if by_mass is not None else by_scale
        if value is not None:
            scale[v - 1] = value
    friction = np.asarray(
        [_number(x, f"eyelet_friction[{i}]", source) for i, x in enumerate(doc.get("eyelet_friction") or [])], float
    )
    delay = _number(doc.get("actuation_delay_s", 0.0), "actuation_delay_s", source)
    ident = doc.get("identification")
    out = HardwareSpec(
        dict(mine), G, stiffness, damping, offset, scale, friction, delay, str(doc.get("source", "")), ident
    )
    out.check(design, source)
    return out


def load(path: str | Path, design: Any) -> HardwareSpec:
    """Read a hardware file for `design` (`from_dict`).

    Raises:
        ConfigError: a missing or unreadable file, or any problem `from_dict` names (the path in the message).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("no such hardware file", source=str(path))
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"not a readable JSON hardware file ({err})", source=str(path)) from None
    return from_dict(doc, design, str(path))


def _known(doc: Any, keys: tuple[str, ...], where: str, source: str | None) -> None:
    if not isinstance(doc, Mapping):
        raise ConfigError(f"expected a JSON object, got {doc!r}", source=source, key=where or None)
    for k in doc:
        if k not in keys:
            raise ConfigError(
                f"unknown key {k!r}{did_you_mean(k, keys)}; expected {', '.join(keys)}",
                source=source,
                key=f"{where}.{k}" if where else k,
            )


def _list(doc: Mapping[str, Any], key: str, source: str | None) -> list:
    value = doc.get(key) or []
    if not isinstance(value, list):
        raise ConfigError(f"expected a list, got {type(value).__name__}", source=source, key=key)
    return value


def _lookup(entry: Mapping[str, Any], key: str, index: Mapping[str, int], where: str, source: str | None) -> int:
    name = entry.get(key)
    if name not in index:
        raise ConfigError(
            f"{key} {name!r} is not one of this robot's{did_you_mean(name, index)}: {', '.join(index)}",
            source=source,
            key=where,
        )
    return index[name]


def _number(value: Any, key: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"expected a finite number, got {value!r}", source=source, key=key)
    return float(value)


def resolve(value: Any, design: Any) -> HardwareSpec | None:
    """The pinned hardware an env config's `hardware` names, for `design`: None (none pinned: every episode draws
    its own), a hardware file's path, its document (a dict), a `HardwareSpec`, or one spine's
    `hardware.Hardware` (as `env.unwrapped.hardware` gives it; its rest-length offsets and delay, where it has
    none, nominal). ConfigError for a file of another robot, naming both."""
    if value is None:
        return None
    from .hardware import Hardware

    if isinstance(value, HardwareSpec):
        spec = value
    elif isinstance(value, Hardware):
        delay = 0.0 if value.delay is None else float(value.delay)
        spec = HardwareSpec.from_hardware(value, design, value.rest_offset, delay, source="a Hardware value")
    elif isinstance(value, Mapping):
        spec = from_dict(value, design, "<hardware document>")
    elif isinstance(value, (str, Path)):
        spec = load(value, design)
    else:
        raise ConfigError(
            f"hardware must be a hardware file's path, its document, a HardwareSpec or a Hardware, got "
            f"{type(value).__name__}",
            key="hardware",
        )
    spec.check(design)
    return spec


def pinned_kwargs(spec: HardwareSpec, design: Any) -> dict[str, Any]:
    """The env kwargs that run every episode on the robot `spec` of `design`: `hardware` (its document, which a
    dataset's env spec stores as JSON) and, where the robot has eyelet friction, `eyelet_friction` at its mean
    (an env models eyelets only with friction on)."""
    kwargs: dict[str, Any] = {"hardware": spec.to_dict(design)}
    if np.size(spec.friction) and np.any(spec.friction > 0):
        kwargs["eyelet_friction"] = float(np.mean(spec.friction))
    return kwargs
