"""`ultra-spine design`: which springs, pretension, drums and vertebra mass make a spine that holds its workspace
within its parts' ratings (docs/design-study.md).

    ultra-spine design                                   # the default study: 500 candidates, under 10 minutes
    ultra-spine design --out studies/big --candidates 3000 --minutes 0 --address auto   # on a Ray cluster
    ultra-spine design --resume studies/big              # continue after Ctrl-C or a crash
    ultra-spine design --reference                       # the paper's own design and the drum ratios, ~10 s
    ultra-spine design --evaluate my_design.yaml         # one design of your own, checked strictly

A study searches the design variables (vertebra mass, spacing, pretension q_min and the verticals' own, the
springs of the vertical and the saddle cables as music wire extension springs that fit the tube, the drum radius as
the share of the spindles' travel the workspace takes, the drum ratios of each spindle, the layout) with Optuna's
multi-objective sampler, and evaluates each candidate by the statics over a grid of Bend's workspace
(`ultra_spine_agents.design.candidate.evaluate`): the share of the grid held within the springs' ratings, the peak
tension over rating, the torque margin, the vertebra mass and the drum ratios' mismatch. It writes, as it goes,
STUDY_DIR/candidates.jsonl; at the end (and on Ctrl-C, from what is done) results.json, front.md, front.png, the
chosen design's chosen.json, rated_spine.yaml and rated_layout.yaml.

A design file (--evaluate) is YAML with the keys of `candidate.design_from_mapping`: layout, mass, q_min,
q_min_vertical, spacing, drum_radius (or travel_share), ratios (layout | table2 | fitted | a list per spindle) and
springs ({vertical, saddle}: table3, {stiffness, rated_load, initial_tension} or {wire_diameter_in, index,
active_coils, initial}). Bad input is named: a negative stiffness or mass, a rating below the pretension, drum
ratios that do not reach the workspace, an unknown spring or layout (exit 2).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .exits import fail


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `design` subcommand on the `ultra-spine` subparsers."""
    p = sub.add_parser(
        "design",
        help="a design study: springs, pretension, drums and mass that hold the workspace within their ratings",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default=None, metavar="STUDY_DIR", help="study folder (default: studies/design-<time>)")
    p.add_argument("--resume", default=None, metavar="STUDY_DIR", help="continue the study in STUDY_DIR")
    p.add_argument("--candidates", type=int, default=500, help="designs to evaluate in all (default 500)")
    p.add_argument("--minutes", type=float, default=9.0, help="time box [min]; 0: none (default 9)")
    p.add_argument("--grid", type=int, default=7, help="poses per axis of the workspace grid (default 7)")
    p.add_argument("--theta-max", type=float, default=0.15, help="workspace |theta| [rad per gap] (default 0.15)")
    p.add_argument("--layouts", default="columns,prototype", help="layouts searched (default columns,prototype)")
    p.add_argument("--tube-id-in", type=float, default=0.375, help="the spring tube's bore [in] (Table 3: 0.375)")
    p.add_argument("--tube-length-in", type=float, default=5.5, help="the spring tube's length [in] (Table 3: 5.5)")
    p.add_argument("--springs-per-tube", type=int, default=2, help="springs along one tube (the paper: 2)")
    p.add_argument("--clearance-in", type=float, default=0.02, help="diametral clearance in the bore [in] (0.02)")
    p.add_argument(
        "--max-stiffness", type=float, default=5000.0, help="largest spring constant [N/m]; 0: none (default 5000)"
    )
    p.add_argument(
        "--slack-margin",
        type=float,
        default=2.0,
        help="tension [N] a cable keeps above its spring's initial tension to count as taut (default 2)",
    )
    p.add_argument("--sampler", default="tpe", help="tpe (default), nsga2 or random")
    p.add_argument("--population", type=int, default=24, help="NSGA-II's population (default 24)")
    p.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    p.add_argument("--workers", type=int, default=1, help="processes evaluating candidates (default 1)")
    p.add_argument(
        "--address", default=None, help="run the candidates on a Ray cluster: auto, ray://HOST:PORT, or local"
    )
    p.add_argument("--reference", action="store_true", help="only the paper's design and the drum ratios, then exit")
    p.add_argument("--evaluate", default=None, metavar="DESIGN.yaml", help="evaluate one design file and exit")
    p.add_argument("--json", default=None, metavar="FILE", help="with --reference or --evaluate: write the JSON")
    p.add_argument(
        "--write-config",
        default=None,
        metavar="DIR",
        help="with --evaluate: write the design as DIR/rated_spine.yaml and DIR/rated_layout.yaml (the envs load "
        "them: gym.make(id, spine='DIR/rated_spine.yaml'))",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _tube(args: argparse.Namespace):
    from ..design.springs import INCH, Tube

    try:
        return Tube(args.tube_id_in * INCH, args.tube_length_in * INCH, args.springs_per_tube, args.clearance_in * INCH)
    except ValueError as err:
        raise fail("design", f"the tube: {err}") from None


def _spec(args: argparse.Namespace):
    from ..design.study import StudySpec

    return StudySpec(
        candidates=args.candidates,
        minutes=args.minutes,
        grid=args.grid,
        theta_max=args.theta_max,
        layouts=tuple(x.strip() for x in args.layouts.split(",") if x.strip()),
        tube=_tube(args),
        seed=args.seed,
        sampler=args.sampler,
        population=args.population,
        max_stiffness=args.max_stiffness,
        slack_margin=args.slack_margin,
    )


def _write_json(path: str | None, data: dict) -> None:
    if path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {p}")


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine design`."""
    if args.workers < 1:
        raise fail("design", f"--workers = {args.workers} must be >= 1")
    spec = _spec(args)  # a bad value is a ConfigError (exit 2) before any work
    if args.evaluate:
        return _evaluate_file(args, spec)
    if args.reference:
        return _reference(args, spec)
    try:
        import optuna  # noqa: F401  (the sweep extra)
    except ImportError:
        print('ultra-spine design needs Optuna: pip install "ultra-spine-env[sweep]"', file=sys.stderr)
        return 2
    from ..design.study import run_study

    study_dir = Path(args.resume or args.out or f"studies/design-{time.strftime('%Y%m%d-%H%M%S')}")
    start = time.perf_counter()
    results = run_study(
        spec, study_dir, resume=bool(args.resume), workers=args.workers, address=args.address,
        progress=not args.no_progress,
    )  # fmt: skip
    print((study_dir / "front.md").read_text())
    print(
        f"study {study_dir}: {results['candidates']} candidates, {len(results['front'])} on the front, "
        f"{time.perf_counter() - start:.0f} s; results.json, front.md, front.png, rated_spine.yaml there"
    )
    return 0


def _reference(args: argparse.Namespace, spec) -> int:
    from ..design.candidate import PAPER_DESIGN, evaluate
    from ..design.ratios import compare_ratios, markdown_ratios, paper_tables
    from ..design.report import markdown_design

    start = time.perf_counter()
    paper = evaluate(PAPER_DESIGN, spec.grid, spec.theta_max, spec.tube, taut_lp=True, slack_margin=spec.slack_margin)
    ratios = compare_ratios(PAPER_DESIGN, spec.layouts, spec.theta_max)
    tables = paper_tables(PAPER_DESIGN.base_spine)
    print("The paper's design (Table 3's springs, 1.6 kg, q_min 200 N/m, X = 11.16 mm, columns 1:2:3:4):\n")
    print(markdown_design(paper))
    print("\nDrum ratios, the paper's spine (routed cables, exact IK, Bend's workspace):\n")
    print(markdown_ratios(ratios))
    print("\nTables 1-2 on our model (segmented bending sweep to 0.2 rad per gap, `ultra-spine paper`):\n")
    for mode, t in tables.items():
        print(
            f"- {mode} load model: Table 1 (elongating) "
            + ":".join(f"{x:.2f}" for x in t["table1_elongating"])
            + ", Table 2 (contracting) "
            + ":".join(f"{x:.2f}" for x in t["table2_contracting"])
        )
    out = {"paper_design": paper, "ratios": ratios, "paper_tables": tables, "runtime_s": time.perf_counter() - start}
    _write_json(args.json, out)
    print(f"runtime {out['runtime_s']:.1f} s")
    return 0


def _evaluate_file(args: argparse.Namespace, spec) -> int:
    from ultra_spine_env.config import load_yaml

    from ..design.candidate import design_from_mapping, evaluate
    from ..design.report import markdown_design

    design = design_from_mapping(load_yaml(args.evaluate), source=args.evaluate)
    result = evaluate(
        design,
        spec.grid,
        spec.theta_max,
        spec.tube,
        taut_lp=True,
        strict=True,
        max_stiffness=spec.max_stiffness or None,
        slack_margin=spec.slack_margin,
    )
    print(markdown_design(result))
    broken = {k: v for k, v in result["constraints"].items() if v > 0}
    if broken:
        print("constraints not met (by how much): " + ", ".join(f"{k} {v:.3g}" for k, v in broken.items()))
    _write_json(args.json, result)
    if args.write_config:
        from ..design.report import write_rated_configs

        folder = Path(args.write_config)
        folder.mkdir(parents=True, exist_ok=True)
        for path in write_rated_configs(result, folder):
            print(f"wrote {path}")
    return 0
