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

The job is split by module: the plan (axes, conditions) in `fault_plan`, the episodes (runner, workers, the Ray
task) in `fault_runner`, the outputs (faults.json's text, faults.md's tables, faults.png) in `fault_report`; this
module holds the map itself (`FaultMap`: its record of results, resume, scheduling) and re-exports their public
names, so `from ultra_spine_agents.evaluation.faults import AXES, plot_fault_map` keeps working.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import ultra_spine_env

from .episodes import EpisodeResult, json_safe, summarize
from .fault_plan import (
    AXES,
    DEFAULT_AXES,
    FAULT_SEED,
    PRESET,
    Condition,
    FaultAxis,
    check_levels,
    default_controllers,
    lab_sensors,
    plan_conditions,
    resolve,
)
from .fault_report import ORACLE_NOTE, dumps, fault_map_markdown, plot_fault_map, write_atomic
from .fault_runner import _Runner, _worker_episode, _worker_init, condition_task
from .paired import ControllerSpec
from .significance import paired_successes, wilson_interval

__all__ = [
    "AXES",
    "DEFAULT_AXES",
    "FAULT_SEED",
    "ORACLE_NOTE",
    "PRESET",
    "Condition",
    "FaultAxis",
    "FaultMap",
    "check_levels",
    "condition_task",
    "controller_entry",
    "controller_source",
    "default_controllers",
    "fault_map_markdown",
    "lab_sensors",
    "oracle_entry",
    "plan_conditions",
    "plot_fault_map",
    "resolve",
]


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
        write_atomic(self.out / self.JSON, dumps(doc) + "\n")
        write_atomic(self.out / self.MARKDOWN, fault_map_markdown(doc) + "\n")
        if figure and self.entries:
            plot_fault_map(doc, self.out / self.FIGURE)
