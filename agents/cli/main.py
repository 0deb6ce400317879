"""The `ultra-spine` command line: one entry point, one subcommand per module of this package (each has
`add_parser(subparsers)`, which sets the parser's `func`). The work is done in the packages below; a
subcommand's module parses its arguments and prints. Every subcommand exits with the statuses of
`ultra_spine_agents.cli.exits` (0 done, 2 bad input, 130 Ctrl-C, ...)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ultra_spine_env.errors import UltraSpineError

from . import (
    bench,
    curves,
    dataset,
    design,
    evaluate,
    excite,
    exits,
    faults,
    hardware,
    identify,
    ik,
    paper,
    record,
    render,
    sweep,
    train,
)

#: The subcommands, in the order `ultra-spine --help` lists them.
SUBCOMMANDS = (
    train, evaluate, faults, record, render, dataset, hardware, excite, identify, ik, paper, design, bench, curves,
    sweep,
)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `ultra-spine` and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="ultra-spine",
        description="The `ultra-spine` command line: one entry point, one subcommand per tool.",
        epilog="Exit statuses (every subcommand): 0 done, 1 part of the work failed, 2 bad input, 130 Ctrl-C, "
        "143 SIGTERM.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def _version() -> str:
    """The installed package's version and the env ids' version."""
    import ultra_spine_env

    return f"{ultra_spine_env.__version__} (env ids -v{ultra_spine_env.ENV_VERSION})"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ultra-spine`; returns the exit status (`exits`)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv  # what a subcommand records as its command (train's command.txt)
    try:
        return int(args.func(args) or 0)
    except UltraSpineError as err:
        print(f"ultra-spine {args.command}: {type(err).__name__}: {err}", file=sys.stderr)
        return exits.BAD_INPUT
    except KeyboardInterrupt:
        print(f"ultra-spine {args.command}: interrupted", file=sys.stderr)
        return exits.INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
