"""`ultra-spine bench`: how close the environment runs to MuJoCo's own speed (benchmarks/run_all.py).

Every figure is measured against its baseline in the same process, interleaved: the env's step
against a bare `mj_step` loop on its own model, resets, inverse and forward statics, SB3's
SubprocVecEnv against one env, and training throughput of the default SAC and PPO configs. The
README's Benchmarks section has the figures, the command and the machine they were measured on.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from pathlib import Path

#: The benchmark scripts live beside the packages, in the repository's benchmarks/ folder.
BENCH_DIR = Path(__file__).resolve().parent.parent / "benchmarks"


def _runner():
    if not (BENCH_DIR / "run_all.py").is_file():
        return None
    if str(BENCH_DIR) not in sys.path:
        sys.path.insert(0, str(BENCH_DIR))
    return importlib.import_module("run_all")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `bench` subcommand (its options are benchmarks/run_all.py's)."""
    p = subparsers.add_parser(
        "bench",
        help="benchmarks: env step vs raw MuJoCo, resets, statics, SubprocVecEnv, training (--json)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    runner = _runner()
    if runner is not None:
        runner.add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine bench`."""
    runner = _runner()
    if runner is None:
        raise SystemExit(f"ultra-spine bench: no benchmarks at {BENCH_DIR} (run from a checkout of the repository)")
    argv = ["ultra-spine", "bench"]
    for flag in ("seconds", "json", "only", "cpu"):
        value = getattr(args, flag)
        if value is not None:
            argv += [f"--{flag}", str(value)]
    if args.smoke:
        argv.append("--smoke")
    return runner.main_args(args, shlex.join(argv))
