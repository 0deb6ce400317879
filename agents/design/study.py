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
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ultra_spine_env.errors import ConfigError

from .candidate import (
    GRID,
    LAYOUTS,
    OBJECTIVES,
    PAPER_DESIGN,
    THETA_MAX,
    Design,
    evaluate,
)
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


#: Random candidates TPE draws before it models the objectives (Optuna's default, 10, is few for 17 variables).
STARTUP_TRIALS = 40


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


def run_candidate(number: int, params: dict[str, Any], spec: dict) -> dict:
    """Evaluate one candidate (in any process: its arguments and result are plain data) into its record: number,
    params, objectives, feasible, constraints, the compact metrics and the seconds it took."""
    start = time.perf_counter()
    s = StudySpec.from_dict(spec)
    try:
        design = design_of(params, s.tube)
        result = evaluate(
            design,
            s.grid,
            s.theta_max,
            s.tube,
            max_stiffness=s.max_stiffness or None,
            thorough=False,
            slack_margin=s.slack_margin,
        )
    except Exception as err:  # noqa: BLE001 - a candidate that cannot be built or solved counts against itself
        from .candidate import worst_objectives

        return {
            "number": number,
            "params": params,
            "objectives": worst_objectives(),
            "feasible": False,
            "constraints": {"design": 1.0},
            "error": f"{type(err).__name__}: {err}",
            "metrics": None,
            "seconds": time.perf_counter() - start,
        }
    return {
        "number": number,
        "params": params,
        "design": result["design"],
        "ratios": result.get("ratios"),
        "objectives": result["objectives"],
        "feasible": result["feasible"],
        "constraints": result["constraints"],
        "error": result["error"],
        "metrics": compact(result["metrics"]),
        "seconds": time.perf_counter() - start,
    }


def compact(metrics: dict | None) -> dict | None:
    """`evaluate`'s metrics without the per-pose list (candidates.jsonl keeps a line per candidate short)."""
    if metrics is None:
        return None
    out = {k: v for k, v in metrics.items() if k not in ("poses", "needed_ratios")}
    out["needed_mismatch"] = [r["largest_mismatch"] for r in metrics.get("needed_ratios", [])]
    return out


# --- the front and the choice ---
def _signed(record: dict) -> list[float]:
    """The objectives as values to minimise."""
    o = record["objectives"]
    return [-o[n] if d == "maximize" else o[n] for n, d, _ in OBJECTIVES]


def pareto_front(records: Iterable[dict]) -> list[dict]:
    """The feasible records that no other feasible record dominates (at least as good in every objective, better in
    one), in the order given."""
    feasible = [r for r in records if r["feasible"] and r["metrics"] is not None]
    values = [_signed(r) for r in feasible]
    front = []
    for i, vi in enumerate(values):
        dominated = any(
            all(a <= b for a, b in zip(vj, vi)) and any(a < b for a, b in zip(vj, vi))
            for j, vj in enumerate(values)
            if j != i
        )
        if not dominated:
            front.append(feasible[i])
    return front


#: The chosen design's margins: its largest tension at most this share of its rating, its drum ratios within this
#: mismatch of the statics' needs (`choose`).
RATING_MARGIN = 0.9
MISMATCH_LIMIT = 0.10
#: The rule that picks the design on the front (docs/design-study.md says why).
CHOICE_RULE = (
    "on the Pareto front, the designs that hold the most of the workspace grid (all of it if any does); of those, "
    f"the ones whose largest tension is at most {RATING_MARGIN:.0%} of its rating and whose drum ratios are within "
    f"{MISMATCH_LIMIT:.0%} of the statics' needs (where none is, the margin on the ratios is dropped, then the one on "
    "the rating); of those, the largest vertebra mass (the most margin over the projected 0.8 kg); then the lowest "
    "peak tension over rating; then the largest torque margin"
)


def held_share(record: dict) -> float:
    """The share of the workspace grid a record's design holds (its `held` objective without the tie-break)."""
    return (record.get("metrics") or {}).get("held_share", 0.0)


def choose(front: list[dict]) -> dict | None:
    """The design `CHOICE_RULE` picks on `front` (None for an empty front)."""
    if not front:
        return None
    best = max(held_share(r) for r in front)
    top = [r for r in front if held_share(r) >= best - 1e-12]
    for rating, ratios in ((RATING_MARGIN, MISMATCH_LIMIT), (RATING_MARGIN, math.inf), (math.inf, math.inf)):
        margins = [
            r for r in top if r["objectives"]["peak_over_rating"] <= rating and r["objectives"]["mismatch"] <= ratios
        ]
        if margins:
            top = margins
            break
    return min(
        top,
        key=lambda r: (
            -r["objectives"]["mass"],
            r["objectives"]["peak_over_rating"],
            -r["objectives"]["torque_margin"],
            r["number"],
        ),
    )


# --- running ---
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
