"""The fault map's plan (`ultra-spine faults`; docs/faults.md, "The fault map"): the fault axes (`AXES`: each fault
grown alone from off through its levels, the other faults at the env id's defaults), the `lab` preset as one more
condition, and the conditions of a map (`plan_conditions`): each axis at a level with its env kwargs and the
digest of its resolved env config (conditions of the same config are run once).

`ultra_spine_agents.evaluation.faults` runs them (`FaultMap`) and re-exports every name here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import ultra_spine_env
from ultra_spine_env.config import did_you_mean, load_spine_config, load_yaml, resolve_config
from ultra_spine_env.env_config import EnvConfig, deep_merge, load_env_config
from ultra_spine_env.errors import ConfigError

#: Held-out seeds of the fault map (apart from training's small seeds and evaluate's 1 000 000).
FAULT_SEED = 3_000_000

#: The fault preset the map runs as one more condition (ultra_spine_env/configs/faults/lab.yaml).
PRESET = "lab"


def lab_sensors() -> dict[str, Any]:
    """The `sensors` block of the lab preset (configs/faults/lab.yaml), as its file has it."""
    preset = load_yaml(resolve_config(PRESET, "faults"))
    sensors = preset.get("sensors") if isinstance(preset, Mapping) else None
    if not isinstance(sensors, Mapping) or not isinstance(sensors.get("pose"), Mapping):
        raise ConfigError(f"the {PRESET} fault preset has no sensors.pose block", key="sensors")
    return {k: dict(v) for k, v in sensors.items()}


def _gear_ratio_error(level: float) -> dict[str, Any]:
    return {"randomization": {"gear_ratio_error": level}}


def _actuation_delay(level: float) -> dict[str, Any]:
    return {"actuation_delay": level}


def _pose_noise(level: float) -> dict[str, Any]:
    """The lab's motion capture with both noise stds times `level` (its latency, rate and the velocities estimated
    from the poses kept; the spindle encoders exact); at 0 exact sensors."""
    if level == 0:
        exact = {"position_std": 0.0, "orientation_std": 0.0, "latency": 0.0, "rate": None}
        return {"sensors": {"pose": exact, "velocity": {"estimator": "exact"}}}
    lab = lab_sensors()
    pose = dict(lab["pose"])
    for key in ("position_std", "orientation_std"):
        pose[key] = float(pose.get(key, 0.0)) * level
    sensors = {"pose": pose}
    if "velocity" in lab:
        sensors["velocity"] = dict(lab["velocity"])
    return {"sensors": sensors}


def _eyelet_friction(level: float) -> dict[str, Any]:
    return {"eyelet_friction": level}


def _spreads(level: float) -> dict[str, Any]:
    return {"randomization": {"stiffness_spread": level, "mass_spread": level}}


@dataclass(frozen=True)
class FaultAxis:
    """One fault, grown alone from off (0) through its levels.

    Attributes:
        name: the axis's name (`--axes`).
        title: the figure panel's x label.
        what: what the fault is in the simulator (its env keys).
        unit: the unit of a level.
        levels: the default levels.
        hi: the largest level accepted (the least is 0).
        env_kwargs: the env kwargs of the fault at a level (the other faults left at the env id's defaults).
        scale: a level times this is what tables and figures show (in `shown`).
        shown: the shown level's unit.
    """

    name: str
    title: str
    what: str
    unit: str
    levels: tuple[float, ...]
    hi: float
    env_kwargs: Callable[[float], dict[str, Any]]
    scale: float = 1.0
    shown: str = ""

    def label(self, level: float) -> str:
        """A level as tables show it."""
        x = level * self.scale
        if self.name == "pose_noise":
            return "exact" if level == 0 else f"{x:g} × lab"
        if self.name == "eyelet_friction":
            return f"μ = {x:g}"
        if self.name == "actuation_delay":
            return f"{x:g} ms"
        return f"±{x:g} %"


#: The fault axes, in the map's order.
AXES: dict[str, FaultAxis] = {
    a.name: a
    for a in (
        FaultAxis(
            "gear_ratio_error",
            "gear-ratio error [± %]",
            "randomization.gear_ratio_error: each drum's ratio off by a uniform draw in ±level per episode",
            "share",
            (0.0, 0.05, 0.1, 0.15, 0.2, 0.3),
            0.5,
            _gear_ratio_error,
            100.0,
            "%",
        ),
        FaultAxis(
            "actuation_delay",
            "actuation delay [ms]",
            "actuation_delay: every spindle command takes effect this long after its step (fixed, rounded to "
            "MuJoCo timesteps)",
            "s",
            (0.0, 0.025, 0.05, 0.1, 0.15),
            1.0,
            _actuation_delay,
            1e3,
            "ms",
        ),
        FaultAxis(
            "pose_noise",
            "pose noise [× the lab's motion capture]",
            "sensors.pose: the lab preset's motion capture (10 ms late, 100 Hz, velocities from the poses) with its "
            "position and orientation noise stds (0.5 mm, 2 mrad) times level; 0: exact sensors",
            "multiple of the lab's",
            (0.0, 0.5, 1.0, 2.0, 4.0),
            100.0,
            _pose_noise,
            1.0,
            "× lab",
        ),
        FaultAxis(
            "eyelet_friction",
            "eyelet friction μ",
            "eyelet_friction: the routed cables' eyelets' friction coefficient (the capstan law); 0: frictionless",
            "coefficient",
            (0.0, 0.1, 0.2, 0.3, 0.4),
            2.0,
            _eyelet_friction,
            1.0,
            "",
        ),
        FaultAxis(
            "spreads",
            "stiffness and mass spread [± %]",
            "randomization.stiffness_spread and mass_spread together: each cable's K and each vertebra's mass off "
            "by a uniform draw in ±level per episode",
            "share",
            (0.0, 0.05, 0.1, 0.2),
            0.5,
            _spreads,
            100.0,
            "%",
        ),
    )
}

#: The map's conditions by default: every axis, then the preset.
DEFAULT_AXES = (*AXES, PRESET)


def default_controllers() -> list[str]:
    """The baselines a map runs by default: every one of the baselines' registry but `zero`."""
    from ..controllers.registry import BASELINES

    return [name for name in BASELINES if name != "zero"]


@dataclass
class Condition:
    """One condition of the map: an axis at a level (or the preset), its env kwargs and its identity.

    Attributes:
        axis: an `AXES` name, or `PRESET`.
        level: the axis's level (in its unit), None for the preset.
        fault_kwargs: the env kwargs of the fault alone.
        env_kwargs: what the env is made with: `fault_kwargs` with the policies' observation keys.
        digest: the resolved env config's digest (conditions of the same config are run once).
        eyelet_friction: the config's eyelet friction coefficient (with friction the oracle is an estimate).
    """

    axis: str
    level: float | None
    fault_kwargs: dict[str, Any]
    env_kwargs: dict[str, Any]
    digest: str
    eyelet_friction: float

    @property
    def label(self) -> str:
        """The condition as tables show it."""
        return f"{self.axis} preset" if self.level is None else AXES[self.axis].label(self.level)


def resolve(env_id: str, env_kwargs: Mapping[str, Any]) -> tuple[EnvConfig, str, float]:
    """(the env config of `env_id` with `env_kwargs`, its digest, its eyelet friction coefficient): two kwargs of
    the same config (e.g. a gear-ratio error of 0 and a delay of 0) have the same digest.

    Raises:
        ConfigError: kwargs the env config refuses.
    """
    config = load_env_config(ultra_spine_env.ENV_IDS[env_id], **dict(env_kwargs))
    friction = config.eyelet_friction
    if friction is None:  # the spine config's
        friction = load_spine_config(config.spine).eyelet_friction
    friction = float(friction)
    identity = repr(dataclasses.replace(config, eyelet_friction=friction, faults=None))
    return config, hashlib.sha256(f"{env_id}\n{identity}".encode()).hexdigest()[:16], friction


def check_levels(axis: str, levels: Sequence[float]) -> tuple[float, ...]:
    """`levels` of the axis `axis`, checked and in ascending order.

    Raises:
        ValueError: an unknown axis, no levels, a level not finite or out of the axis's range, a repeated level.
    """
    if axis == PRESET:
        raise ValueError(f"{PRESET!r} is a fault preset, one condition: it has no levels")
    if axis not in AXES:
        raise ValueError(f"unknown fault axis {axis!r}{did_you_mean(axis, AXES)}; expected one of {', '.join(AXES)}")
    a = AXES[axis]
    if not levels:
        raise ValueError(f"{axis}: give at least one level")
    out = []
    for x in levels:
        x = float(x)
        if not math.isfinite(x) or not 0.0 <= x <= a.hi:
            raise ValueError(f"{axis} level {x:g} is out of range: expected 0 to {a.hi:g} ({a.unit})")
        if x in out:
            raise ValueError(f"{axis} level {x:g} is given twice")
        out.append(x)
    return tuple(sorted(out))


def plan_conditions(
    env_id: str,
    axes: Sequence[str] | None = None,
    levels: Mapping[str, Sequence[float]] | None = None,
    observation_kwargs: Mapping[str, Any] | None = None,
) -> list[Condition]:
    """The map's conditions: each of `axes` (default `DEFAULT_AXES`; `PRESET` names the preset) at its `levels`
    (default: the axis's), on `env_id`, each with `observation_kwargs` (the policies' observation keys).

    Raises:
        ValueError: an unknown env id or axis, an axis named twice, levels of an axis the map leaves out, a bad
            level (`check_levels`), or a condition the env config refuses (naming the axis and level).
    """
    if env_id not in ultra_spine_env.ENV_IDS:
        raise ValueError(
            f"{env_id!r} is not an env id{did_you_mean(env_id, ultra_spine_env.ENV_IDS)}; expected one of "
            f"{', '.join(ultra_spine_env.ENV_IDS)}"
        )
    axes = list(DEFAULT_AXES if axes is None else axes)
    if not axes:
        raise ValueError("give at least one fault axis")
    for name in axes:
        if name not in AXES and name != PRESET:
            known = [*AXES, PRESET]
            hint = did_you_mean(name, known)
            raise ValueError(f"unknown fault axis {name!r}{hint}; expected one of {', '.join(known)}")
        if axes.count(name) > 1:
            raise ValueError(f"fault axis {name!r} is named twice")
    levels = dict(levels or {})
    for name, values in levels.items():
        check_levels(name, values)
        if name not in axes:
            raise ValueError(f"levels are given for {name!r}, which the map's axes ({', '.join(axes)}) leave out")
    observation = dict(observation_kwargs or {})
    out = []
    for name in axes:
        points = [(None, {"faults": PRESET})] if name == PRESET else []
        if name != PRESET:
            axis = AXES[name]
            points = [(x, axis.env_kwargs(x)) for x in check_levels(name, levels.get(name, axis.levels))]
        for level, fault in points:
            kwargs = deep_merge(observation, fault)
            try:
                _, digest, friction = resolve(env_id, kwargs)
            except ConfigError as err:
                at = f"the {PRESET} preset" if level is None else f"{name} at {level:g}"
                raise ValueError(f"{at} on {env_id}: {err}") from None
            out.append(Condition(name, level, fault, kwargs, digest, friction))
    return out
