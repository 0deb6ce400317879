"""The environment's configuration: `configs/env/<name>.yaml` plus keyword overrides, typed and checked."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import config_names, did_you_mean, from_mapping, load_yaml, resolve_config, spec
from .errors import ConfigError
from .sensors import Sensors
from .tasks import TASKS


@dataclass(frozen=True)
class Workspace:
    """Where targets (and `ik` starts) are sampled: uniform in the box below [rad per gap]."""

    theta_max: float = spec("largest |theta_x| and |theta_y| [rad per gap]", lo=0.0, hi=0.26)
    psi_max: float = spec("largest |psi| [rad per gap]", lo=0.0, hi=0.3)


@dataclass(frozen=True)
class TrackConfig:
    """The reference of the tracking tasks (`ultra_spine_env.tasks.track`)."""

    profile: str = spec(
        "reference: random (a spline through waypoints) or bend_and_return",
        choices=("random", "bend_and_return"),
        default="random",
    )
    waypoints: int = spec("waypoints of a random reference", lo=1, hi=100, default=2)
    bend_amplitude: float = spec("largest theta_x of bend_and_return [rad per gap]", lo=0.0, hi=0.26, default=0.12)
    max_speed_fraction: float = spec(
        "a reference is slowed down until its nominal spindle angles move at most this share of max_speed",
        lo=0.0,
        lo_open=True,
        hi=1.0,
        default=0.6,
    )
    knot_spacing: float = spec(
        "the reachable poses are solved every this [s] and interpolated", lo=0.02, hi=10.0, default=0.25
    )
    preview: tuple[float, ...] = spec(
        "times ahead of the reference in the observation [s]", lo=0.0, hi=60.0, default=(0.1, 0.2, 0.4)
    )


@dataclass(frozen=True)
class Randomization:
    """Hardware mismatch and domain randomisation, drawn at each reset from the env's seeded RNG."""

    gear_ratio_error: float = spec("relative drum ratio error, uniform in +-value", lo=0.0, hi=0.5, default=0.0)
    stiffness_spread: float = spec("relative spread of each cable's K", lo=0.0, hi=0.5, default=0.0)
    mass_spread: float = spec("relative spread of each vertebra's mass", lo=0.0, hi=0.5, default=0.0)
    damping_spread: float = spec("relative spread of each cable's damping", lo=0.0, hi=0.9, default=0.0)
    eyelet_friction_spread: float = spec(
        "relative spread of each eyelet's friction coefficient, uniform in +-value (with eyelet friction on)",
        lo=0.0,
        hi=1.0,
        default=0.0,
    )
    actuation_delay: float = spec(
        "extra delay of the spindle commands [s], uniform in [0, value] per episode (on top of the config's)",
        lo=0.0,
        hi=1.0,
        default=0.0,
    )

    @property
    def hardware_varies(self) -> bool:
        """True when the simulated hardware differs from the nominal model."""
        return any((self.gear_ratio_error, self.stiffness_spread, self.mass_spread, self.damping_spread))


@dataclass(frozen=True)
class EnvConfig:
    """Everything `UltraSpineEnv` needs; see configs/env/bend.yaml for the documented defaults."""

    spine: str = spec("spine config name or path (configs/spine)")
    cable_model: str = spec("cable model", choices=("segmented", "routed"))
    layout: str = spec("actuation layout name or path (configs/actuation)")
    task: str = spec("the task: a set-point or a reference to follow (tasks.TASKS)", choices=tuple(TASKS))
    control_dt: float = spec("control period [s]", lo=0.0, lo_open=True, hi=1.0)
    start: str = spec("default reset start", choices=("neutral", "ik"))
    observe_tensions: bool = spec("append cable tensions [N] to the observation")
    workspace: Workspace = spec("target workspace")
    success_orientation: float = spec(
        "success threshold on the tip orientation error [rad]", lo=0.0, lo_open=True, hi=3.2
    )
    success_position: float = spec("success threshold on the tip position error [m]", lo=0.0, lo_open=True, hi=1.0)
    reward: dict = spec("weight of each reward term, by name (the task's registered terms; >= 0)")
    randomization: Randomization = spec("hardware mismatch and randomisation")
    episode_duration: float = spec(
        "the episode's length [s], at which the task truncates it (a tracking task's reference spans it)",
        lo=0.0,
        lo_open=True,
        hi=600.0,
        default=5.0,
    )
    track: TrackConfig = spec("the reference of the tracking tasks", default=TrackConfig())
    observe_scaled_errors: bool = spec(
        "append the tip errors in units of the success thresholds, through tanh (fine near the target)", default=False
    )
    observe_spindle_correction: bool = spec(
        "append the tip error mapped to spindle angles through the nominal tip Jacobian at the target "
        "(the correction ik_feedback integrates; set-point tasks only)",
        default=False,
    )
    observe_correction_integral: bool = spec(
        "append the time integral of the spindle correction since the reset, taken while both tip errors are "
        "within 3 success thresholds (a policy's integrator state; set-point tasks only)",
        default=False,
    )
    action_curve: str = spec(
        "spindle speed of an action entry a: linear (a * max_speed) or cubic (a^3 * max_speed: the same top "
        "speed, finer near rest)",
        choices=("linear", "cubic"),
        default="linear",
    )
    observe_last_action: bool = spec(
        "append the last step's action (the clipped spindle speed commands; zeros after a reset)", default=False
    )
    eyelet_friction: float | None = spec(
        "friction coefficient of the routed cables' eyelets (the capstan law, docs/design.md §2; none: the spine "
        "config's eyelet_friction, 0 in the paper's)",
        lo=0.0,
        hi=2.0,
        default=None,
    )
    actuation_delay: float = spec(
        "delay of the spindle commands [s]: a step's action takes effect this long after it, rounded to MuJoCo "
        "timesteps (0: at once)",
        lo=0.0,
        hi=1.0,
        default=0.0,
    )
    observe_gear_ratio_error: bool = spec(
        "append the episode's relative gear ratio error of each wound drum (privileged: no sensor measures it; "
        "for a critic during training, with an actor that does not see it)",
        default=False,
    )

    sensors: Sensors = spec(
        "what the observation measures, and how well: vertebra poses (motion capture), velocities, spindle encoders "
        "(ultra_spine_env.sensors; exact by default)",
        default=Sensors(),
    )
    hardware: Any = spec(
        "one robot's hardware, pinned across episodes: a hardware file's path (docs/lab.md), its document, a "
        "HardwareSpec or a Hardware; its drums, springs, rest-length offsets, masses, eyelet friction and delay "
        "replace the drawn ones (none: every episode draws its own)",
        default=None,
    )
    faults: str | None = spec(
        "the fault preset the config was loaded with (configs/faults/<name>.yaml, laid under the keys given; "
        "none: no preset)",
        default=None,
    )
    observe_history: int = spec(
        "append the last this many control steps' spindle angles, tip errors (raw and in success-threshold units "
        "through tanh) and actions, newest first (a short memory from which a policy can identify the hardware; "
        "0: none)",
        lo=0,
        hi=50,
        default=0,
    )

    @property
    def privileged_entries(self) -> tuple[str, ...]:
        """The observation entries this config publishes that no sensor of the spine measures (each switched on
        by `observe_<name>`): for a critic in training, never for a deployed policy's input."""
        return ("gear_ratio_error",) if self.observe_gear_ratio_error else ()


def deep_merge(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict:
    """`base` with `overrides` laid over it: mappings merge key by key, a config dataclass becomes its mapping,
    anything else (lists too, and the value of `hardware`: a robot, taken whole) replaces."""
    out = dict(base)
    for key, value in overrides.items():
        if key == "hardware":
            out[key] = value
        elif isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        elif dataclasses.is_dataclass(value):
            out[key] = dataclasses.asdict(value)
        else:
            out[key] = value
    return out


def spine_layout(spine: Any) -> str | None:
    """The layout a spine config names for itself (its `layout` key: a name or a path), None where it names none
    (or `spine` is no readable config: the env config's checks report that)."""
    from .errors import ConfigError

    if not isinstance(spine, (str, Path)):
        return None
    try:
        resolve_config(spine, "spine")
    except ConfigError:
        return None
    path = resolve_config(spine, "spine")
    data = load_yaml(path)
    layout = data.get("layout") if isinstance(data, Mapping) else None
    if not isinstance(layout, str):
        return None
    beside = path.parent / layout  # a layout file given by a path relative to the spine config's own folder
    return str(beside) if Path(layout).suffix in (".yaml", ".yml") and beside.is_file() else layout


def fault_presets() -> list[str]:
    """The fault presets shipped with the package (configs/faults/<name>.yaml)."""
    return config_names("faults")


def _with_faults(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> Mapping[str, Any]:
    """The env config's data with its fault preset (`faults`, given or in the file) laid over it: the preset's keys
    over the file's, the keys given (`overrides`, merged later) over both. A preset is a name or a path."""
    name = overrides.get("faults", data.get("faults"))
    if name is None:
        return data
    if not isinstance(name, str):
        raise ConfigError(f"faults must be a preset's name or path, got {name!r}", key="faults")
    try:
        preset_path = resolve_config(name, "faults")
    except ConfigError:
        raise ConfigError(
            f"unknown fault preset {name!r}{did_you_mean(name, fault_presets())}; expected one of {fault_presets()} or "
            "a path to a YAML file of env-config keys",
            key="faults",
        ) from None
    preset = load_yaml(preset_path)
    if not isinstance(preset, Mapping):
        raise ConfigError("a fault preset is a mapping of env-config keys", source=str(preset_path))
    if "faults" in preset:
        raise ConfigError("a fault preset cannot name another preset", source=str(preset_path), key="faults")
    return {**deep_merge(data, preset), "faults": name}


def load_env_config(path_or_name: str | Path = "bend", **overrides: Any) -> EnvConfig:
    """Load `configs/env/<name>.yaml` (or a path); nested keyword overrides are merged in, then checked.

    The layout: a `layout` override wins; else the layout the spine config names for itself (its `layout`
    key, e.g. `spine="rated"` brings its drums); else the env config file's.
    """
    path = resolve_config(path_or_name, "env")
    data = load_yaml(path)
    if isinstance(data, Mapping):
        data = _with_faults(data, overrides)
    if isinstance(data, Mapping) and overrides:
        data = deep_merge(data, overrides)
    if isinstance(data, Mapping) and "layout" not in overrides:
        own = spine_layout(data.get("spine"))
        if own is not None:
            data = {**data, "layout": own}
    source = f"{path} (with overrides {sorted(overrides)})" if overrides else path
    randomization = data.get("randomization") if isinstance(data, Mapping) else None
    if isinstance(randomization, Mapping) and "observation_noise" in randomization:
        raise ConfigError(
            "randomization.observation_noise is gone (ids v3): the sensors say what each observed quantity's noise "
            "is, in its units (sensors.pose.position_std [m], orientation_std [rad], sensors.spindles.std [rad]; "
            "faults='lab' for a lab's)",
            source=str(source),
            key="randomization.observation_noise",
        )
    if isinstance(data, Mapping) and isinstance(data.get("track"), Mapping) and "duration" in data["track"]:
        raise ConfigError(
            "track.duration is now episode_duration (the task owns the episode's length; a reference spans it)",
            source=str(source),
            key="track.duration",
        )
    return from_mapping(EnvConfig, data, source=source)
