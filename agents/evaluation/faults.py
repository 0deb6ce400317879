"""The fault map: how each controller fares as one fault of a lab's robot at a time grows (`ultra-spine faults`;
docs/faults.md, "The fault map").

Each fault axis alone (`AXES`: the other faults off, the env id's defaults) at its levels, and the `lab` preset
(`faults="lab"`) as one more condition. Every controller meets the same paired episodes: episode i is reset with
seed + i in every condition, so a level's episodes have the fault-free episodes' targets and start states, with
the fault added. Per condition and controller the map holds every episode's success, the success rate with its
Wilson 95 % interval, the means of the final tip errors, and the paired comparison with the fault-free condition
(exact McNemar); per condition the oracle's reachable share (`controllers.oracle`: the best static spindle angles
of the episode's drawn hardware by the frictionless statics, so with eyelet friction an estimate).

Policies run on the condition's env with their observation keys (`paired.with_policy_observation`): every
controller meets the same robot, whatever randomisation a policy was trained with.

`FaultMap.run` writes faults.json and faults.md as each condition's controllers complete, and faults.png at the
end (or at an interrupt); a map on a folder that holds one resumes it: a controller's results in a condition are
kept where the settings (env id, seed, episodes, env version), the condition's resolved env config and the
controller's source are the same. Locally the episodes are split over worker processes; on a Ray cluster
(`address`) each condition is one Ray task of one CPU.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import textwrap
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ultra_spine_env
from ultra_spine_env.config import did_you_mean, load_spine_config, load_yaml, resolve_config
from ultra_spine_env.env_config import EnvConfig, deep_merge, load_env_config
from ultra_spine_env.errors import ConfigError

from .episodes import EpisodeResult, json_safe, run_episode, summarize
from .paired import ControllerSpec, make_env
from .significance import paired_successes, wilson_interval

#: Held-out seeds of the fault map (apart from training's small seeds and evaluate's 1 000 000).
FAULT_SEED = 3_000_000

#: The fault preset the map runs as one more condition (ultra_spine_env/configs/faults/lab.yaml).
PRESET = "lab"

#: What the oracle's reachable share is, as the outputs say it.
ORACLE_NOTE = (
    "oracle: the share of episodes whose target the best static spindle angles of the episode's drawn hardware "
    "reach within the success thresholds, by the frictionless statics; with eyelet friction an estimate"
)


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


def controller_source(spec: ControllerSpec) -> dict[str, Any]:
    """What identifies a controller's results on resuming: its kind, its reported source, and a policy's file
    digest (a policy retrained in place is run again)."""
    out: dict[str, Any] = {"kind": spec.kind, "source": spec.reported_source}
    if spec.kind == "policy" and Path(spec.source).is_file():
        out["sha256"] = hashlib.sha256(Path(spec.source).read_bytes()).hexdigest()[:16]
    return out


def controller_entry(results: Sequence[EpisodeResult], source: Mapping[str, Any]) -> dict[str, Any]:
    """A controller's figures in one condition: every episode's success (in seed order), the success rate and its
    Wilson 95 % interval [shares], the means of the final tip errors [rad, m], the episodes that diverged."""
    s = summarize(list(results))
    k, n = sum(bool(r.success) for r in results), len(results)
    return json_safe(
        {
            **source,
            "successes": [bool(r.success) for r in results],
            "success_rate": k / n,
            "success_ci95": list(wilson_interval(k, n)),
            "orientation_error_mean_rad": s["orientation_error_rad"]["mean"],
            "position_error_mean_m": s["position_error_m"]["mean"],
            "diverged": s["diverged"],
        }
    )


def oracle_entry(results: Sequence[EpisodeResult], eyelet_friction: float) -> dict[str, Any] | None:
    """The oracle of a condition's episodes: whether each is reachable, their share and its Wilson 95 % interval,
    and whether it is an estimate (eyelet friction, which the oracle's statics leave out); None for a tracking
    task (no oracle)."""
    reach = [bool(r.oracle.reachable) for r in results if r.oracle is not None]
    if not reach or len(reach) != len(results):
        return None
    k = sum(reach)
    return {
        "reachable": reach,
        "reachable_share": k / len(reach),
        "reachable_ci95": list(wilson_interval(k, len(reach))),
        "estimate": eyelet_friction > 0,
    }


class _Runner:
    """Runs episodes of the map's controllers, keeping the envs of the last two conditions it met (a worker meets
    them in the map's order) and their controllers."""

    def __init__(self, env_id: str, specs: Sequence[ControllerSpec]):
        self.env_id, self.specs = env_id, tuple(specs)
        self.envs: dict[str, Any] = {}
        self.controllers: dict[tuple[str, int], Any] = {}

    def episode(self, digest: str, env_kwargs: Mapping[str, Any], index: int, seed: int) -> EpisodeResult:
        env = self.envs.get(digest)
        if env is None:
            while len(self.envs) >= 2:
                old = next(iter(self.envs))
                self.envs.pop(old).close()
                self.controllers = {k: v for k, v in self.controllers.items() if k[0] != old}
            env = self.envs[digest] = make_env(self.env_id, dict(env_kwargs))
        key = (digest, index)
        if key not in self.controllers:
            self.controllers[key] = self.specs[index].build(env)
        return run_episode(env, self.controllers[key], seed)

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
        self.envs.clear()
        self.controllers.clear()


_WORKER: dict[str, _Runner] = {}


def _worker_init(env_id: str, specs: tuple[ControllerSpec, ...]) -> None:
    """A worker process: one core (torch's threads), Ctrl-C left to the main process (which stops the pool)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if any(s.kind == "policy" for s in specs):
        import torch

        torch.set_num_threads(1)
    _WORKER["runner"] = _Runner(env_id, specs)


def _worker_episode(digest: str, env_kwargs: dict, index: int, seed: int) -> EpisodeResult:
    return _WORKER["runner"].episode(digest, env_kwargs, index, seed)


def condition_task(
    env_id: str, env_kwargs: Mapping[str, Any], specs: Sequence[ControllerSpec], episodes: int, seed: int
) -> dict[str, list[EpisodeResult]]:
    """One condition's episodes of every controller of `specs`, in this process (a Ray task's body).

    Returns:
        {label: results in seed order}.
    """
    if any(s.kind == "policy" for s in specs):
        import torch

        torch.set_num_threads(1)
    runner = _Runner(env_id, specs)
    try:
        return {
            s.label: [runner.episode("", env_kwargs, i, seed + k) for k in range(episodes)] for i, s in enumerate(specs)
        }
    finally:
        runner.close()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _dumps(document: Mapping[str, Any]) -> str:
    """JSON, indented, with lists of plain values (an episode's successes) on one line each."""
    text = json.dumps(document, indent=2, ensure_ascii=False)
    scalar = r"(?:true|false|null|-?[0-9.eE+-]+)"
    return re.sub(rf"\[\s+({scalar}(?:,\s+{scalar})*)\s+\]", lambda m: "[" + re.sub(r",\s+", ", ", m[1]) + "]", text)


class FaultMap:
    """A fault map in its folder `out`: its conditions, its controllers, what is done (read from `out`/faults.json,
    `resumed` counts it) and what is left.

    Args:
        out: the folder of faults.json, faults.md, faults.png (made if missing).
        env_id: the env id every condition is made on.
        specs: the controllers (unique labels).
        conditions: `plan_conditions`'s.
        episodes: paired episodes per condition and controller.
        seed: episode i is reset with seed + i.
        observation_kwargs: the policies' observation keys every condition carries (for the record).

    Raises:
        ValueError: `episodes` below 1, repeated labels, or a faults.json in `out` that is no fault map's.
    """

    JSON, MARKDOWN, FIGURE = "faults.json", "faults.md", "faults.png"

    def __init__(
        self,
        out: str | Path,
        env_id: str,
        specs: Sequence[ControllerSpec],
        conditions: Sequence[Condition],
        *,
        episodes: int,
        seed: int = FAULT_SEED,
        observation_kwargs: Mapping[str, Any] | None = None,
    ):
        if episodes < 1:
            raise ValueError(f"episodes must be at least 1, got {episodes}")
        labels = [s.label for s in specs]
        if not specs or len(set(labels)) != len(labels):
            raise ValueError(f"a fault map needs controllers of unique labels, got {labels}")
        if not conditions:
            raise ValueError("a fault map needs at least one condition")
        self.out, self.env_id, self.specs = Path(out), env_id, list(specs)
        self.conditions, self.episodes, self.seed = list(conditions), int(episodes), int(seed)
        self.observation_kwargs = dict(observation_kwargs or {})
        self.settings = {
            "env_id": env_id,
            "seed": self.seed,
            "episodes": self.episodes,
            "env_version": ultra_spine_env.ENV_VERSION,
        }
        self.sources = {s.label: controller_source(s) for s in self.specs}
        config, self.fault_free, _ = resolve(env_id, self.observation_kwargs)
        self.thresholds = {"orientation_rad": config.success_orientation, "position_m": config.success_position}
        self.entries: dict[str, dict[str, Any]] = {}  # digest -> {"oracle": ..., "controllers": {label: entry}}
        self.replaced: str | None = None  # why an earlier map in `out` is not resumed
        self._read()
        self.resumed = sum(len(e["controllers"]) for e in self.entries.values())

    # -- what is done, what is left

    def _read(self) -> None:
        path = self.out / self.JSON
        if not path.is_file():
            return
        try:
            doc = json.loads(path.read_text())
            assert doc.get("kind") == "ultra-spine fault map"
        except (OSError, ValueError, AssertionError):
            raise ValueError(f"{path} is not a fault map's JSON: move it away or choose another folder") from None
        old = {k: doc.get(k) for k in self.settings}
        if old != self.settings:
            self.replaced = f"its settings {old} are not this map's {self.settings}"
            return
        digests = {c.digest for c in self.conditions}
        for entry in self._level_entries(doc):
            digest = entry.get("condition")
            if digest not in digests or digest in self.entries:
                continue
            kept = {
                label: c
                for label, c in (entry.get("controllers") or {}).items()
                if label in self.sources
                and {k: c.get(k) for k in self.sources[label]} == self.sources[label]
                and len(c.get("successes") or []) == self.episodes
            }
            if kept:
                self.entries[digest] = {"oracle": entry.get("oracle"), "controllers": kept}

    @staticmethod
    def _level_entries(doc: Mapping[str, Any]) -> list[dict[str, Any]]:
        out = [level for axis in (doc.get("axes") or {}).values() for level in axis.get("levels", [])]
        return out + list((doc.get("presets") or {}).values())

    def pending(self) -> list[tuple[Condition, list[ControllerSpec]]]:
        """Each condition still to run (one per digest, in the map's order) with its controllers not yet done."""
        out, seen = [], set()
        for c in self.conditions:
            if c.digest in seen:
                continue
            seen.add(c.digest)
            done = self.entries.get(c.digest, {}).get("controllers", {})
            specs = [s for s in self.specs if s.label not in done]
            if specs:
                out.append((c, specs))
        return out

    @property
    def total_episodes(self) -> int:
        """Episodes of the whole map (every distinct condition, every controller)."""
        return len({c.digest for c in self.conditions}) * len(self.specs) * self.episodes

    @property
    def pending_episodes(self) -> int:
        """Episodes still to run."""
        return sum(len(specs) for _, specs in self.pending()) * self.episodes

    # -- running

    def _finish(self, condition: Condition, spec: ControllerSpec, results: list[EpisodeResult]) -> None:
        entry = self.entries.setdefault(condition.digest, {"oracle": None, "controllers": {}})
        if entry["oracle"] is None:
            entry["oracle"] = oracle_entry(results, condition.eyelet_friction)
        entry["controllers"][spec.label] = controller_entry(results, self.sources[spec.label])
        self.write()

    def run(
        self, progress: Callable[[int], None] | None = None, *, workers: int = 1, address: str | None = None
    ) -> dict[str, Any]:
        """Run what is left, writing faults.json and faults.md as each condition's controller completes and
        faults.png at the end (also at an interrupt, which is raised on).

        Args:
            progress: called with the number of episodes done (e.g. a tqdm bar's `update`).
            workers: processes to split the episodes over (here; results are the same for any number).
            address: a Ray cluster (auto, ray://HOST:PORT): one Ray task of one CPU per condition instead (a Ray
                this process has initialised already is used as it is).

        Returns:
            The map's document (what faults.json holds).
        """
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.out.mkdir(parents=True, exist_ok=True)
        try:
            if address is not None:
                self._run_ray(address, progress)
            else:
                self._run_local(workers, progress)
        finally:
            self.write(figure=True)
        return self.document()

    def _tasks(self) -> list[tuple[Condition, int, int]]:
        index = {s.label: i for i, s in enumerate(self.specs)}
        seeds = range(self.seed, self.seed + self.episodes)
        return [(c, index[s.label], seed) for c, specs in self.pending() for s in specs for seed in seeds]

    def _run_local(self, workers: int, progress: Callable[[int], None] | None) -> None:
        tasks = self._tasks()
        if not tasks:
            return
        left = {}
        for c, i, _ in tasks:
            left[c.digest, i] = left.get((c.digest, i), 0) + 1
        done: dict[tuple[str, int], dict[int, EpisodeResult]] = {}

        def record(c: Condition, i: int, seed: int, result: EpisodeResult) -> None:
            got = done.setdefault((c.digest, i), {})
            got[seed] = result
            if progress is not None:
                progress(1)
            if len(got) == left[c.digest, i]:
                self._finish(c, self.specs[i], [got[self.seed + k] for k in range(self.episodes)])
                del done[c.digest, i]

        if workers == 1:
            runner = _Runner(self.env_id, self.specs)
            try:
                for c, i, seed in tasks:
                    record(c, i, seed, runner.episode(c.digest, c.env_kwargs, i, seed))
            finally:
                runner.close()
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn: a fresh interpreter per worker (fork would copy torch's and MuJoCo's thread state).
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(tasks)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
            initargs=(self.env_id, tuple(self.specs)),
        )
        try:
            futures = {pool.submit(_worker_episode, c.digest, c.env_kwargs, *task): (c, *task) for c, *task in tasks}
            for future in as_completed(futures):
                record(*futures[future], future.result())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def _run_ray(self, address: str, progress: Callable[[int], None] | None) -> None:
        import ray

        pending = self.pending()
        if not pending:
            return
        started = not ray.is_initialized()
        if started:
            ray.init(address=address, include_dashboard=False)
        refs: dict[Any, tuple[Condition, list[ControllerSpec]]] = {}
        try:
            task = ray.remote(num_cpus=1)(condition_task)
            for c, specs in pending:
                refs[task.remote(self.env_id, c.env_kwargs, specs, self.episodes, self.seed)] = (c, specs)
            while refs:
                ready, _ = ray.wait(list(refs), num_returns=1)
                for ref in ready:
                    c, specs = refs.pop(ref)
                    out = ray.get(ref)
                    for s in specs:
                        self._finish(c, s, out[s.label])
                    if progress is not None:
                        progress(len(specs) * self.episodes)
        finally:
            for ref in refs:
                ray.cancel(ref)
            if started:
                ray.shutdown()

    # -- the outputs

    def document(self) -> dict[str, Any]:
        """The map as faults.json holds it: the settings, the controllers, per axis and level (and per preset)
        the fault's env kwargs, the oracle and every controller's figures (pending ones absent)."""
        free = self.entries.get(self.fault_free, {}).get("controllers", {})
        axes: dict[str, Any] = {}
        presets: dict[str, Any] = {}
        for c in self.conditions:
            entry = self.entries.get(c.digest, {"oracle": None, "controllers": {}})
            controllers = {}
            for s in self.specs:
                got = entry["controllers"].get(s.label)
                if got is None:
                    continue
                got = dict(got)
                base = free.get(s.label)
                if base is not None and c.digest != self.fault_free:
                    pair = paired_successes(base["successes"], got["successes"])
                    got["vs_fault_free"] = {
                        "fault_free_success_rate": pair["success_first"],
                        "only_fault_free": pair["only_first"],
                        "only_here": pair["only_second"],
                        "mcnemar_p": pair["mcnemar_p"],
                    }
                controllers[s.label] = got
            level = {
                "level": PRESET if c.level is None else c.level,
                "env_kwargs": c.fault_kwargs,
                "condition": c.digest,
                "fault_free": c.digest == self.fault_free,
                "eyelet_friction": c.eyelet_friction,
                "done": len(controllers) == len(self.specs),
                "oracle": entry["oracle"],
                "controllers": controllers,
            }
            if c.level is None:
                presets[c.axis] = level
            else:
                axis = AXES[c.axis]
                slot = axes.setdefault(c.axis, {"what": axis.what, "unit": axis.unit, "levels": []})
                slot["levels"].append(level)
        return json_safe(
            {
                "kind": "ultra-spine fault map",
                **self.settings,
                "package_version": ultra_spine_env.__version__,
                "controllers": {s.label: self.sources[s.label] for s in self.specs},
                "observation_kwargs": self.observation_kwargs,
                "success_thresholds": self.thresholds,
                "oracle_note": ORACLE_NOTE,
                "complete": all(lv["done"] for lv in self._level_entries({"axes": axes, "presets": presets})),
                "axes": axes,
                "presets": presets,
            }
        )

    def write(self, figure: bool = False) -> None:
        """Write faults.json and faults.md (each whole or not at all), and faults.png with `figure` (where
        anything is done)."""
        self.out.mkdir(parents=True, exist_ok=True)
        doc = self.document()
        _write_atomic(self.out / self.JSON, _dumps(doc) + "\n")
        _write_atomic(self.out / self.MARKDOWN, fault_map_markdown(doc) + "\n")
        if figure and self.entries:
            plot_fault_map(doc, self.out / self.FIGURE)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def _levels(doc: Mapping[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """(fault, level as shown, level entry) of every condition of a map's document, axes then presets."""
    rows = []
    for name, axis in doc["axes"].items():
        for lv in axis["levels"]:
            rows.append((name, AXES[name].label(lv["level"]) if name in AXES else str(lv["level"]), lv))
    for name, lv in doc["presets"].items():
        rows.append((f"{name} preset", "all its faults", lv))
    return rows


def fault_map_markdown(doc: Mapping[str, Any]) -> str:
    """The map's tables (Markdown): per condition the oracle's reachable share and each controller's success rate
    with its Wilson 95 % interval; then the means of the final tip errors."""
    labels = list(doc["controllers"])
    head = (
        f"Fault map on {doc['env_id']}: {doc['episodes']} paired episodes per condition and controller from seed "
        f"{doc['seed']} (episode i reset with seed + i in every condition); each fault alone, the others at the env "
        f"id's defaults. Success rate (Wilson 95 % interval); * differs from the fault-free condition at p < 0.05 "
        f"(exact McNemar on the paired episodes); {ORACLE_NOTE} (marked ≈)."
    )
    if not any(lv.get("fault_free") for _, _, lv in _levels(doc)):
        head += " The map has no fault-free condition (a level 0): no comparison."
    if not doc.get("complete"):
        head += " Not run yet: -."
    lines = [head, "", "| fault | level | oracle: reachable | " + " | ".join(labels) + " |"]
    lines.append("|---|---|---|" + "---|" * len(labels))
    errors = ["| fault | level | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
    for fault, level, lv in _levels(doc):
        oracle = lv.get("oracle")
        reach = "-" if oracle is None else ("≈ " if oracle.get("estimate") else "") + _pct(oracle["reachable_share"])
        cells, errs = [], []
        for label in labels:
            c = lv["controllers"].get(label)
            if c is None:
                cells.append("-")
                errs.append("-")
                continue
            lo, hi = c["success_ci95"]
            star = "*" if (c.get("vs_fault_free") or {}).get("mcnemar_p", 1.0) < 0.05 else ""
            cells.append(f"{_pct(c['success_rate'])}{star} ({100 * lo:.0f}-{100 * hi:.0f})")
            rot, pos = c["orientation_error_mean_rad"], c["position_error_mean_m"]
            errs.append("-" if rot is None else f"{1e3 * rot:.1f} / {1e3 * pos:.2f}")
        lines.append(f"| {fault} | {level} | {reach} | " + " | ".join(cells) + " |")
        errors.append(f"| {fault} | {level} | " + " | ".join(errs) + " |")
    lines += ["", "Final tip errors, mean over the episodes: orientation [mrad] / position [mm].", "", *errors]
    return "\n".join(lines)


def plot_fault_map(doc: Mapping[str, Any], path: str | Path) -> None:
    """The map's figure: one panel per axis, success rate against the fault's level, a line per controller with its
    Wilson 95 % band and the oracle's reachable share dashed; the presets as a last panel of bars (with their
    intervals). Drawn with matplotlib's Agg canvas: no display needed."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    labels = list(doc["controllers"])
    panels = list(doc["axes"]) + (["presets"] if doc["presets"] else [])
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    inches = max(4.6 * cols, 6.4)  # a single panel wide enough for the title and the legend
    fig = Figure(figsize=(inches, 3.6 * rows + 1.1), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    grid = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    colours = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    for ax in grid[len(panels) :]:
        ax.set_visible(False)
    for ax, name in zip(grid, panels):
        ax.set_ylim(-0.02, 1.02)
        ax.yaxis.set_major_formatter(lambda y, _: f"{100 * y:.0f} %")
        ax.grid(alpha=0.3)
        if name == "presets":
            presets = doc["presets"]
            width = 0.8 / max(1, len(labels))
            for j, lv in enumerate(presets.values()):
                for k, label in enumerate(labels):
                    c = lv["controllers"].get(label)
                    if c is None:
                        continue
                    lo, hi = c["success_ci95"]
                    x = j - 0.4 + width * (k + 0.5)
                    y = c["success_rate"]
                    ax.bar(x, y, width * 0.9, color=colours[label], yerr=[[y - lo], [hi - y]], capsize=3)
                oracle = lv.get("oracle")
                if oracle is not None:
                    ax.hlines(oracle["reachable_share"], j - 0.45, j + 0.45, colors="black", linestyles="--")
            ax.set_xticks(range(len(presets)))
            ax.set_xticklabels([f"{p} preset" for p in presets])
            ax.set_title("the preset: every fault at once", fontsize=10)
            continue
        axis = AXES[name]
        levels = doc["axes"][name]["levels"]
        for label in labels:
            pts = [(lv["level"] * axis.scale, lv["controllers"][label]) for lv in levels if label in lv["controllers"]]
            if not pts:
                continue
            x = np.array([p for p, _ in pts])
            y = np.array([c["success_rate"] for _, c in pts])
            band = np.array([c["success_ci95"] for _, c in pts])
            ax.plot(x, y, "o-", color=colours[label], lw=1.5, ms=3.5)
            ax.fill_between(x, band[:, 0], band[:, 1], color=colours[label], alpha=0.15, lw=0)
        pts = [(lv["level"] * axis.scale, lv["oracle"]) for lv in levels if lv.get("oracle")]
        if pts:
            x = [p for p, _ in pts]
            ax.plot(x, [o["reachable_share"] for _, o in pts], "--", color="black", lw=1.2)
        ax.set_xlabel(axis.title)
        ax.set_title(name, fontsize=10)
    for ax in grid[::cols]:
        ax.set_ylabel("success")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colours[label], marker="o", ms=3.5, label=label) for label in labels]
    handles.append(Line2D([], [], color="black", ls="--", label="oracle: reachable share"))
    entry = 0.6 + 0.065 * max(len(h.get_label()) for h in handles)  # an entry's width at 8 pt [in], roughly
    ncols = max(1, min(len(handles), int(inches // entry)))
    fig.legend(handles=handles, loc="outside lower center", ncols=ncols, fontsize=8, frameon=False)
    title = (
        f"{doc['env_id']}: success as one fault grows (the others off), {doc['episodes']} paired episodes per point "
        f"from seed {doc['seed']}; bands: Wilson 95 %"
    )
    fig.suptitle(textwrap.fill(title, int(inches * 12)), fontsize=10)
    fig.savefig(path)
