"""`ultra-spine identify DATA`: fit a robot's hardware to a recorded log (docs/lab.md), or measure the
identification on N hidden robots (--study).

    ultra-spine identify log.csv --out identified.json --plot fit.png          # a table (docs/lab.md's columns)
    ultra-spine identify ultra-spine/bend-v3-excite-v0 --out identified.json   # a Minari dataset of this project
    ultra-spine identify --study --robots 10 --seed 0 --json study.json        # the acceptance figures

The fit is least squares over the project's statics at the log's holds (forward statics of each hold's
spindle angles), with priors on every parameter (--priors); it prints each drum ratio with its 95 % interval,
which parameters the data determine and which directions they leave to the priors, writes the hardware file
(--out; the controllers take it as --model), the fit against the data (--plot) and the whole report (--json).
A table is read for --env (default Bend-v3) with --env-kwargs; a dataset names its env. Nothing is written
unless the whole identification succeeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ultra_spine_env.errors import UltraSpineError
from ultra_spine_env.hardware_file import HardwareSpec, load, save

from ..identify.fit import Priors, identify
from ..identify.mocap import LAB_MOCAP, LogError
from ..identify.report import format_identification, plot_fit
from ..identify.sources import drop_nan_rows, read_log
from .evaluate import parse_env_kwargs
from .exits import fail


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `identify` subcommand."""
    p = subparsers.add_parser(
        "identify",
        help="fit a robot's hardware to a recorded log (a table or a Minari dataset), or --study N hidden robots",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("data", nargs="?", help="a log table (.csv) or a Minari dataset id (or folder)")
    p.add_argument("--env", default=None, help="env id of a table's robot (default: UltraSpine/Bend-v3)")
    p.add_argument("--env-kwargs", default=None, metavar="JSON", help="gym.make keyword arguments of the robot's env")
    p.add_argument("--path", metavar="DIR", help="where Minari keeps datasets (sets MINARI_DATASETS_PATH)")
    p.add_argument("--episode", type=int, default=0, help="a dataset's episode (default: 0)")
    p.add_argument("--out", metavar="FILE.json", help="write the identified hardware file")
    p.add_argument("--plot", metavar="FILE.png", help="plot the fit against the data")
    p.add_argument("--json", metavar="FILE", help="write the report (every parameter, its interval) as JSON")
    p.add_argument(
        "--priors",
        default=None,
        metavar="K=V,...",
        help="prior sd of the parameters about nominal: gear, stiffness, mass (relative) and rest_offset [m] "
        "(default: gear=0.1,stiffness=0.1,rest_offset=0.003,mass=0.1)",
    )
    p.add_argument(
        "--masses",
        default=None,
        metavar="KG,...",
        help="the moving vertebrae's weighed masses [kg], vertebra 1 first: the priors centre on them with sd 0.5 %% "
        "(the springs' scale then follows from them)",
    )
    p.add_argument("--truth", metavar="FILE.json", help="the robot's true hardware (a simulation): shown beside")
    p.add_argument("--drop-nan", action="store_true", help="drop a table's rows with missing or NaN values")
    p.add_argument("--all", action="store_true", help="print every parameter, not only the drum ratios")
    g = p.add_argument_group("study")
    g.add_argument("--study", action="store_true", help="measure the identification on --robots hidden robots")
    g.add_argument("--robots", type=int, default=10, help="robots of the study (default: 10)")
    g.add_argument("--seed", type=int, default=0, help="robot r is drawn by reset seed --seed + r (default: 0)")
    g.add_argument("--episodes", type=int, default=10, help="held-out ik_open_loop episodes per robot (default: 10)")
    g.add_argument("--logs", metavar="DIR", help="write each robot's recorded log into this folder")
    p.set_defaults(func=run)


def parse_priors(command: str, text: str | None, masses: bool) -> Priors:
    """--priors K=V,... over the defaults (and the mass prior of weighed --masses)."""
    values = {"mass": 0.005} if masses else {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, _, value = item.partition("=")
        key = key.strip()
        if key not in ("gear", "stiffness", "rest_offset", "mass"):
            raise fail(command, f"--priors: {key!r} is not a prior; expected gear, stiffness, rest_offset, mass")
        try:
            values[key] = float(value)
        except ValueError:
            raise fail(command, f"--priors: {key}={value!r} is not a number") from None
    try:
        return Priors(**values)
    except ValueError as err:
        raise fail(command, f"--priors: {err}") from None


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine identify`."""
    cmd = "identify"
    for flag in ("out", "plot", "json"):
        value = getattr(args, flag)
        if value and value != "-" and not Path(value).resolve().parent.is_dir():
            raise fail(cmd, f"--{flag} {value!r}: folder {str(Path(value).parent)!r} does not exist")
    if args.plot and Path(args.plot).suffix.lower() not in (".png", ".pdf", ".svg"):
        raise fail(cmd, f"--plot {args.plot!r} must end in .png, .pdf or .svg")
    if args.study:
        return run_study_command(args)
    if not args.data:
        raise fail(cmd, "give the recorded log (a table or a Minari dataset id), or --study")
    if args.path:
        import os

        os.environ["MINARI_DATASETS_PATH"] = os.path.abspath(args.path)
    kwargs = parse_env_kwargs(cmd, args.env_kwargs)
    data = args.data
    if args.drop_nan:
        if not Path(data).is_file():
            raise fail(cmd, "--drop-nan applies to a table (a file)")
        clean, dropped = drop_nan_rows(data)
        print(f"dropped {dropped} row(s) with missing or NaN values ({clean})")
        data = str(clean)
    try:
        log, design, env_id, env_kwargs = read_log(data, args.env, kwargs, args.episode)
    except LogError as err:
        raise fail(cmd, str(err)) from None
    base = HardwareSpec.nominal(design)
    if args.masses:
        try:
            masses = np.array([float(x) for x in args.masses.split(",")])
        except ValueError:
            raise fail(cmd, f"--masses {args.masses!r}: expected comma-separated masses in kg") from None
        n = design.spine_cfg.n_vertebrae - 1
        if len(masses) != n or not np.all((masses > 0) & np.isfinite(masses)):
            raise fail(cmd, f"--masses {args.masses!r}: expected {n} positive masses [kg], vertebra 1 first")
        base = base.with_changes(mass_scale=masses / design.spine_cfg.vertebra_masses())
    priors = parse_priors(cmd, args.priors, bool(args.masses))
    truth = None
    if args.truth:
        try:
            truth = load(args.truth, design)
        except UltraSpineError as err:
            raise fail(cmd, f"--truth: {err}") from None
    try:
        ident = identify(log, design, priors, base=base, truth=truth)
    except LogError as err:
        raise fail(cmd, str(err)) from None
    print(f"identified {log.source} ({log.duration:.1f} s at {log.rate:.0f} Hz) on {env_id}")
    print(format_identification(ident, every=args.all))
    if args.out:
        save(ident.spec, args.out, design)
        print(
            f"wrote {args.out}: the identified hardware (evaluate it: ultra-spine evaluate --controller "
            f"ik_open_loop --model {args.out})"
        )
    if args.plot:
        plot_fit(ident, args.plot)
        print(f"wrote {args.plot}")
    if args.json:
        doc = {"data": str(args.data), "env_id": env_id, "env_kwargs": env_kwargs, **ident.summary()}
        text = json.dumps(doc, indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            Path(args.json).write_text(text)
            print(f"wrote {args.json}")
    return 0


def run_study_command(args: argparse.Namespace) -> int:
    """`ultra-spine identify --study`: the acceptance figures on --robots hidden robots."""
    cmd = "identify"
    from ..identify.study import format_study, run_study

    if args.robots < 1 or args.episodes < 0:
        raise fail(cmd, f"--robots {args.robots} must be >= 1 and --episodes {args.episodes} >= 0")
    if args.logs and not Path(args.logs).is_dir():
        raise fail(cmd, f"--logs {args.logs!r} is not a folder")
    env_id = args.env or "UltraSpine/Bend-v3"
    kwargs = parse_env_kwargs(cmd, args.env_kwargs)
    randomization = kwargs.get("randomization")

    def progress(r) -> None:
        print(
            f"robot {r.robot_seed}: fit {r.seconds:.1f} s, drum ratio error median "
            f"{100 * np.median(r.drum_errors):.2f} %, "
            f"ik_open_loop {sum(r.success_identified)} (nominal {sum(r.success_nominal)}, oracle "
            f"{sum(r.oracle_reachable)}) of {len(r.oracle_reachable)}",
            file=sys.stderr,
            flush=True,
        )

    report = run_study(
        args.robots,
        args.seed,
        env_id,
        randomization,
        LAB_MOCAP,
        30.0,
        args.episodes,
        progress=progress,
        log_dir=args.logs,
    )
    print(format_study(report))
    if args.json:
        text = json.dumps(report, indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            Path(args.json).write_text(text)
            print(f"wrote {args.json}", file=sys.stderr)
    return 0
