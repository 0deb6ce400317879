"""The design study: a multi-objective search over the spine's design variables (`candidate.Design`) with Optuna,
each candidate evaluated by `candidate.evaluate`, here, in worker processes or on a Ray cluster; the finished
candidates written as they come (candidates.jsonl), the Pareto front, the design chosen on it by a stated rule
(`choose`) and the reference designs (the paper's own, its ratios fitted) in results.json, front.md and front.png.

The study folder:

    DIR/study.json          the study: its settings and search space (what --resume reads)
    DIR/candidates.jsonl    one line per finished candidate: its variables, objectives, constraints, metrics
    DIR/results.json        everything: the settings, the references, every candidate, the front, the choice
    DIR/front.md            the front as a markdown table (and the references, the fitted ratios)
    DIR/front.png           the objectives of every candidate, the front and the choice
    DIR/chosen.json         the chosen design's full evaluation (every pose of the grid)
    DIR/rated_spine.yaml, DIR/rated_layout.yaml   the chosen design as a spine config and its layout file

The job is split by module: the search space and a study's settings (`StudySpec`, `suggest`, `design_of`) in
`ultra_spine_agents.design.search_space`, a candidate's record, the front and the choice (`run_candidate`,
`pareto_front`, `choose`) in `ultra_spine_agents.design.records`; this module runs a study (`run_study`: the Optuna
study, the candidates here, in processes or on Ray, the study folder) and writes its results (`write_results`), and
re-exports the public names of the other two.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ultra_spine_env.errors import ConfigError

from .candidate import OBJECTIVES, PAPER_DESIGN, evaluate
from .records import (
    CHOICE_RULE,
    MISMATCH_LIMIT,
    RATING_MARGIN,
    choose,
    compact,
    held_share,
    pareto_front,
    run_candidate,
)
from .search_space import (
    LAYOUT_RATIOS,
    SAMPLERS,
    SEED_PARAMS,
    VARIABLES,
    StudySpec,
    design_of,
    distributions,
    seed_params,
    seed_trials,
    suggest,
)

__all__ = [
    "CHOICE_RULE",
    "LAYOUT_RATIOS",
    "MISMATCH_LIMIT",
    "RATING_MARGIN",
    "SAMPLERS",
    "SEED_PARAMS",
    "STARTUP_TRIALS",
    "VARIABLES",
    "StudySpec",
    "choose",
    "compact",
    "constraints_of",
    "design_of",
    "distributions",
    "held_share",
    "pareto_front",
    "read_records",
    "references",
    "run_candidate",
    "run_study",
    "seed_params",
    "seed_trials",
    "suggest",
    "write_results",
]

#: Random candidates TPE draws before it models the objectives (Optuna's default, 10, is few for 17 variables).
STARTUP_TRIALS = 40


# --- running ---
# The runners call `run_candidate` by this module's name for it (a test stops a study by patching it here).
class _Inline:
    """Candidates evaluated in this process, one at a time."""

    capacity = 1

    def __init__(self) -> None:
        self._done: list[dict] = []

    def submit(self, number: int, params: dict, spec: dict) -> None:
        self._done.append(run_candidate(number, params, spec))

    def wait(self) -> list[dict]:
        done, self._done = self._done, []
        return done

    def close(self) -> None:
        pass


class _Processes:
    """Candidates evaluated in `workers` processes of this machine."""

    def __init__(self, workers: int) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.capacity = workers
        self._pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        self._pending: set = set()

    def submit(self, number: int, params: dict, spec: dict) -> None:
        self._pending.add(self._pool.submit(run_candidate, number, params, spec))

    def wait(self) -> list[dict]:
        from concurrent.futures import FIRST_COMPLETED
        from concurrent.futures import wait as wait_futures

        done, self._pending = wait_futures(self._pending, return_when=FIRST_COMPLETED)
        return [f.result() for f in done]

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


class _Ray:
    """Candidates evaluated as Ray tasks on the cluster at `address` (or a local Ray for "local"), `capacity` at
    once (default: the cluster's CPUs)."""

    def __init__(self, address: str, capacity: int | None) -> None:
        import ray

        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            # "local": a new Ray of this machine's, never another one running here (Ray's own "local").
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        self.capacity = capacity or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._task = ray.remote(num_cpus=1)(run_candidate)
        self._pending: list = []

    def submit(self, number: int, params: dict, spec: dict) -> None:
        self._pending.append(self._task.remote(number, params, spec))

    def wait(self) -> list[dict]:
        done, self._pending = self._ray.wait(self._pending, num_returns=1)
        return self._ray.get(done)

    def close(self) -> None:
        for ref in self._pending:
            self._ray.cancel(ref, force=True)
        if self._started:
            self._ray.shutdown()


def read_records(study_dir: Path) -> list[dict]:
    """The finished candidates of a study folder (a last line cut short by a kill is skipped)."""
    path = Path(study_dir) / "candidates.jsonl"
    records = []
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return records


def _create_study(spec: StudySpec, records: list[dict]):
    """The Optuna study, with the finished `records` told to it."""
    import optuna
    from optuna.trial import create_trial

    # The candidates' constraints reach the samplers through each trial's (Trial.set_constraint, Optuna 5).
    if spec.sampler == "nsga2":
        sampler = optuna.samplers.NSGAIISampler(population_size=spec.population, seed=spec.seed)
    elif spec.sampler == "tpe":
        sampler = optuna.samplers.TPESampler(seed=spec.seed, multivariate=True, n_startup_trials=STARTUP_TRIALS)
    else:
        sampler = optuna.samplers.RandomSampler(seed=spec.seed)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(directions=[d for _, d, _ in OBJECTIVES], sampler=sampler)
    dists = distributions(spec)
    for r in records:
        params = {k: v for k, v in r["params"].items() if k in dists}
        study.add_trial(
            create_trial(
                params=params,
                distributions={k: dists[k] for k in params},
                values=[r["objectives"][n] for n, _, _ in OBJECTIVES],
                user_attrs={"number": r["number"]},
                constraints=constraints_of(r),
            )
        )
    return study


def constraints_of(record: dict) -> dict[str, float]:
    """The record's constraints as Optuna takes them (each <= 0 when met; a design that could not be built: 1)."""
    out = {k: (float(v) if math.isfinite(v) else 1e3) for k, v in (record.get("constraints") or {}).items()}
    if record.get("error"):
        out["built"] = 1.0
    return out


def references(spec: StudySpec) -> dict:
    """The designs the front is read against, evaluated on the study's grid (cables just taut too): the paper's own
    (Table 3's springs, 1:2:3:4), and its spine with Table 2's and fitted ratios, on each layout."""
    out = {}
    for layout in spec.layouts:
        for ratios in LAYOUT_RATIOS[layout]:
            name = "paper" if (layout, ratios) == ("columns", "layout") else f"paper spine, {layout}, {ratios} ratios"
            design = PAPER_DESIGN.replace(layout=layout, ratios=ratios)
            margin = spec.slack_margin
            result = evaluate(design, spec.grid, spec.theta_max, spec.tube, taut_lp=True, slack_margin=margin)
            out[name] = {
                "design": result["design"],
                "ratios": result.get("ratios"),
                "objectives": result["objectives"],
                "feasible": result["feasible"],
                "constraints": result["constraints"],
                "metrics": compact(result["metrics"]),
            }
    return out


def run_study(
    spec: StudySpec,
    study_dir: str | Path,
    resume: bool = False,
    workers: int = 1,
    address: str | None = None,
    progress: bool = True,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> dict:
    """Run (or continue, `resume`) the study in `study_dir`: references first, then `spec.candidates` candidates
    (fewer after `spec.minutes`), each written to candidates.jsonl as it finishes; then `write_results`. A Ctrl-C
    keeps what is done: the results are written from the finished candidates and the KeyboardInterrupt re-raised.

    Args:
        workers: processes of this machine evaluating candidates (1: this process).
        address: a Ray cluster ("auto", "ray://HOST:PORT", or "local" for a Ray on this machine) to run the
            candidates on instead (`workers` tasks at once; 0 or 1: as many as the cluster's CPUs).

    Returns:
        the results (`write_results`).
    """
    from tqdm import tqdm

    study_dir = Path(study_dir)
    study_dir.mkdir(parents=True, exist_ok=True)
    spec_path = study_dir / "study.json"
    if resume:
        if not spec_path.is_file():
            raise ConfigError(f"{study_dir} holds no study (study.json) to resume", key="--resume")
        saved = StudySpec.from_dict(json.loads(spec_path.read_text())["spec"])
        spec = dataclasses.replace(saved, candidates=spec.candidates, minutes=spec.minutes)
    elif (study_dir / "candidates.jsonl").exists():
        raise ConfigError(f"{study_dir} holds a study already; continue it with --resume {study_dir}", key="--out")
    spec_dict = spec.to_dict()
    spec_path.write_text(json.dumps({"spec": spec_dict, "objectives": [list(o) for o in OBJECTIVES]}, indent=2))
    records = read_records(study_dir) if resume else []
    ref_path = study_dir / "references.json"
    if ref_path.is_file():
        refs = json.loads(ref_path.read_text())
    else:
        log("references: the paper's design and its ratios on each layout ...")
        refs = references(spec)
        ref_path.write_text(json.dumps(refs, indent=2))
    study = _create_study(spec, records)
    if not records:
        for params in seed_trials(spec):
            study.enqueue_trial(params)
    if address:
        runner: Any = _Ray(address, workers if workers > 1 else None)
    elif workers > 1:
        runner = _Processes(workers)
    else:
        runner = _Inline()
    start = time.perf_counter()
    deadline = start + spec.minutes * 60.0 if spec.minutes else math.inf
    todo = spec.candidates - len(records)
    trials: dict[int, Any] = {}
    number = max((r["number"] for r in records), default=-1) + 1
    interrupted = False
    best = max((held_share(r) for r in records if r["feasible"]), default=0.0)
    bar = tqdm(total=spec.candidates, initial=len(records), desc="design", unit="candidate", disable=not progress,
               file=sys.stderr)  # fmt: skip
    try:
        with (study_dir / "candidates.jsonl").open("a") as out:
            submitted = 0
            while True:
                while submitted < todo and len(trials) < runner.capacity and time.perf_counter() < deadline:
                    trial = study.ask()
                    params = suggest(trial, spec)
                    trials[number] = trial
                    runner.submit(number, params, spec_dict)
                    number += 1
                    submitted += 1
                if not trials:
                    break
                for rec in runner.wait():
                    trial = trials.pop(rec["number"])
                    for key, value in constraints_of(rec).items():
                        trial.set_constraint(key, value)
                    study.tell(trial, [rec["objectives"][n] for n, _, _ in OBJECTIVES])
                    records.append(rec)
                    out.write(json.dumps(rec) + "\n")
                    out.flush()
                    if rec["feasible"]:
                        best = max(best, held_share(rec))
                    bar.update(1)
                    bar.set_postfix(best_held=f"{best:.0%}")
                    if len(records) % 25 == 0:
                        write_results(study_dir, spec, records, refs, status="running", figure=False)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        runner.close()
    status = "interrupted" if interrupted else ("finished" if len(records) >= spec.candidates else "time box")
    results = write_results(study_dir, spec, records, refs, status=status)
    log(f"{len(records)} candidates in {study_dir} ({status}; {time.perf_counter() - start:.0f} s this run)")
    if interrupted:
        raise KeyboardInterrupt
    return results


def write_results(
    study_dir: str | Path,
    spec: StudySpec,
    records: list[dict],
    refs: dict,
    status: str = "finished",
    figure: bool = True,
) -> dict:
    """Write results.json, front.md (and front.png with `figure`) from the finished `records`; with a chosen
    design, its full evaluation (chosen.json) and its spine config and layout (rated_spine.yaml,
    rated_layout.yaml). Returns the results."""
    from .report import markdown_front, plot_front, write_rated_configs

    study_dir = Path(study_dir)
    front = sorted(pareto_front(records), key=lambda r: (-held_share(r), -r["objectives"]["mass"], r["number"]))
    chosen = choose(front)
    results = {
        "status": status,
        "written": time.strftime("%Y-%m-%d %H:%M:%S"),
        "spec": spec.to_dict(),
        "objectives": [list(o) for o in OBJECTIVES],
        "choice_rule": CHOICE_RULE,
        "references": refs,
        "candidates": len(records),
        "feasible": sum(bool(r["feasible"]) for r in records),
        "seconds": sum(r.get("seconds", 0.0) for r in records),
        "front": [r["number"] for r in front],
        "chosen": None if chosen is None else chosen["number"],
        "records": records,
    }
    if chosen is not None and status != "running":
        full = evaluate(
            design_of(chosen["params"], spec.tube),
            spec.grid,
            spec.theta_max,
            spec.tube,
            taut_lp=True,
            max_stiffness=spec.max_stiffness or None,
            slack_margin=spec.slack_margin,
        )
        (study_dir / "chosen.json").write_text(json.dumps(full, indent=2) + "\n")
        write_rated_configs(full, study_dir)
    tmp = study_dir / "results.json.tmp"
    tmp.write_text(json.dumps(results, indent=2) + "\n")
    tmp.replace(study_dir / "results.json")
    (study_dir / "front.md").write_text(markdown_front(results) + "\n")
    if figure and records:
        plot_front(results, study_dir / "front.png")
    return results
