"""`ultra-spine bench`: how close the environment runs to MuJoCo's own speed (`ultra_spine_agents.benchmarks.run_all`).

Every figure is measured against its baseline in the same process, interleaved: the env's step
against a bare `mj_step` loop on its own model, resets, inverse and forward statics, vectorised
envs against one env, and training throughput of the default SAC and PPO configs. docs/benchmarks.md
has the figures, the command and the machine they were measured on.
"""

from __future__ import annotations

import argparse
import shlex

from ..benchmarks import run_all


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `bench` subcommand (its options are `benchmarks.run_all`'s)."""
    p = subparsers.add_parser(
        "bench",
        help="benchmarks: env step vs raw MuJoCo, resets, statics, vectorised envs, training, MuJoCo Warp (--json)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run_all.add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine bench`."""
    argv = ["ultra-spine", "bench"]
    for flag in ("seconds", "json", "only", "cpu", "plot", "before", "now", "now_env_kwargs", "device", "sizes"):
        value = getattr(args, flag)
        if value is not None:
            argv += [f"--{flag.replace('_', '-')}", str(value)]
    if args.smoke:
        argv.append("--smoke")
    return run_all.main_args(args, shlex.join(argv))
