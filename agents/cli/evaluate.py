"""`ultra-spine evaluate`: paired, seeded, headless evaluation of policies and baselines.

    ultra-spine evaluate --policy bend --controller ik_open_loop,ik_feedback \\
        --episodes 100 --json eval.json --csv eval.csv --plot eval.png --workers 2

A policy runs on the env it was trained on: its run's config.yml gives the env id and env kwargs (the reward
weights aside), and --env or --env-kwargs that contradict them are refused (--force-env runs it there anyway).
Every controller meets the same targets, start states and hardware draws (episode i is reset with
seed + i), so the results are paired. Per controller it reports the success rate; mean, median and
95th percentile of the final tip orientation and position errors; settling time; peak motor torque;
peak cable tension; and the episodes that diverged. Nothing is rendered (no display or GL needed).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from ultra_spine_env import ENV_IDS, env_id_error
from ultra_spine_env.config import did_you_mean
from ultra_spine_env.errors import CheckpointError, UltraSpineError

from ..controllers.privileged import PRIVILEGED
from ..controllers.registry import BASELINES
from ..evaluation.paired import (
    DEFAULT_ENV_ID,
    EVAL_SEED,
    ControllerSpec,
    PrivilegedSpec,
    env_for_policies,
    paired_report,
)
from ..evaluation.reports import format_table, plot_report, write_csv
from ..runs import resolve_policy
from .exits import fail

DEFAULT_ENV = DEFAULT_ENV_ID
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def add_common_arguments(p: argparse.ArgumentParser, episodes: int, many: bool = True) -> None:
    """The controller, env and seed flags shared by `evaluate` and `record` (`many`: --policy and --controller
    repeatable, as in evaluate; record takes one controller)."""
    again = "; repeatable" if many else ""
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="PATH",
        help="an SB3 model zip, its run folder, or a shipped policy's name (bend, bend_twist, track), with "
        "vecnormalize.pkl beside it if it was trained with normalised observations; its env id and env kwargs "
        f"come from its run's config.yml{again}",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help=f"a baseline: {', '.join(sorted(BASELINES))}, or a privileged controller that reads the drawn "
        f"hardware: {', '.join(sorted(PRIVILEGED))}" + ("; repeatable or a comma list (a,b)" if many else ""),
    )
    p.add_argument(
        "--env",
        default=None,
        help=f"env id (one of {', '.join(ENV_IDS)}; default: the policy's, else {DEFAULT_ENV_ID}); an id that "
        "contradicts the policy's is refused",
    )
    p.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="keyword arguments for gym.make as a JSON object, laid over the policy's, e.g. "
        '\'{"randomization": {"gear_ratio_error": 0.15}}\' (default: the policy\'s, else none); values that '
        "contradict the policy's are refused",
    )
    p.add_argument(
        "--force-env",
        action="store_true",
        help="run a policy on --env/--env-kwargs even where they contradict its run config (e.g. a robustness "
        "test on harder hardware)",
    )
    p.add_argument(
        "--model",
        default=None,
        metavar="FILE.json",
        help="a hardware file (docs/lab.md: `ultra-spine identify --out`) as the baselines' internal model instead "
        "of the nominal design: their inverse statics, angle fit and Jacobians on it (labels get @<file stem>)",
    )
    p.add_argument("--episodes", type=int, default=episodes, help=f"episodes per controller (default: {episodes})")
    p.add_argument(
        "--seed", type=int, default=EVAL_SEED, help=f"episode i is reset with seed + i (default: {EVAL_SEED})"
    )


def parse_env_kwargs(command: str, text: str | None) -> dict[str, Any]:
    """The --env-kwargs JSON object ({} when not given)."""
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise fail(command, f"--env-kwargs {text!r} is not valid JSON: {err}") from None
    if not isinstance(value, dict):
        raise fail(command, f"--env-kwargs {text!r} must be a JSON object ({{...}}), got {type(value).__name__}")
    return value


def choose_env(command: str, args: argparse.Namespace, specs: Sequence[ControllerSpec]) -> tuple[str, dict[str, Any]]:
    """(env id, env kwargs) of --env and --env-kwargs with the policies' run configs (`env_for_policies`);
    a contradiction exits with status 2, naming both."""
    given = parse_env_kwargs(command, args.env_kwargs)
    try:
        return env_for_policies(specs, args.env, given, force=args.force_env)
    except ValueError as err:
        raise fail(command, str(err)) from None


def make_env(command: str, env_id: str, env_kwargs: dict[str, Any]) -> gym.Env:
    """`gym.make(env_id, **env_kwargs)`, with errors that name the flag at fault."""
    problem = env_id_error(env_id)
    if problem and "deprecated" in problem:
        raise fail(command, f"--env: {problem}")
    if problem:
        raise fail(
            command,
            f"--env {env_id!r} is not an env id{did_you_mean(env_id, ENV_IDS)}; expected one of {', '.join(ENV_IDS)}",
        )
    try:
        return gym.make(env_id, **env_kwargs)
    except (UltraSpineError, TypeError, ValueError) as err:
        raise fail(command, f"--env-kwargs {json.dumps(env_kwargs)}: {type(err).__name__}: {err}") from None


def only_one(command: str, specs: Sequence[ControllerSpec]) -> ControllerSpec:
    """The one controller of a subcommand that runs one at a time (record, render, dataset); exits with status 2
    naming them otherwise."""
    if len(specs) != 1:
        got = ", ".join(s.label for s in specs) or "none"
        raise fail(
            command,
            f"{command} one controller at a time: give exactly one --policy PATH or --controller NAME; got {got}",
        )
    return specs[0]


def parse_controllers(
    command: str, controllers: Sequence[str], policies: Sequence[str], hardware_model: str | None = None
) -> list[ControllerSpec]:
    """Specs for every --policy then every --controller (comma lists split), checked, with unique labels; the
    baselines on the hardware file `hardware_model` where given (--model)."""
    specs = []
    for path in policies:
        try:
            model = resolve_policy(path)
        except CheckpointError as err:
            raise fail(command, f"--policy {path!r}: {err}") from None
        specs.append(ControllerSpec("policy", str(model)))
    for item in controllers:
        for name in (n.strip() for n in item.split(",")):
            if name in PRIVILEGED:  # reads the drawn hardware: a reference, not a controller for the hardware
                specs.append(PrivilegedSpec("privileged", name))
                continue
            if name not in BASELINES:
                raise fail(
                    command, f"--controller {name!r} is not a controller; expected one of {', '.join(BASELINES)}"
                )
            specs.append(ControllerSpec("baseline", name, model=hardware_model))
    if not specs:
        raise fail(command, "give at least one --policy PATH or --controller NAME")
    labels: dict[str, int] = {}
    unique = []
    for s in specs:  # two policies in folders of the same name: policy, policy_2
        n = labels[s.label] = labels.get(s.label, 0) + 1
        unique.append(s if n == 1 else ControllerSpec(s.kind, s.source, f"{s.label}_{n}", s.model))
    return unique


def build_controllers(command: str, specs: Sequence[ControllerSpec], env: gym.Env) -> list:
    """Build each spec for `env` once here, so a bad policy fails before any episode runs."""
    out = []
    for s in specs:
        try:
            out.append(s.build(env))
        except UltraSpineError as err:
            flag = f"--model {s.model!r}" if s.model else f"--policy {s.source!r}"
            raise fail(command, f"{flag}: {err}") from None
    return out


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `evaluate` subcommand."""
    p = subparsers.add_parser(
        "evaluate",
        help="paired seeded evaluation of policies and baselines (headless)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_common_arguments(p, episodes=20)
    p.add_argument(
        "--json", metavar="FILE", help="write the report (setup, summaries, every episode) as JSON; - = stdout"
    )
    p.add_argument("--csv", metavar="FILE", help="write one row per controller and episode")
    p.add_argument("--plot", metavar="FILE.png", help="plot the error distributions side by side (.png, .pdf, .svg)")
    p.add_argument("--workers", type=int, default=1, help="processes to split the episodes over (default: 1)")
    p.add_argument(
        "--hardware",
        default=None,
        metavar="FILE.json",
        help="run every episode on this robot (a hardware file: the env's hardware=) instead of the seed's draw",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine evaluate`."""
    cmd = "evaluate"
    if args.episodes < 1:
        raise fail(cmd, f"--episodes {args.episodes} must be at least 1")
    if args.workers < 1:
        raise fail(cmd, f"--workers {args.workers} must be at least 1")
    if args.plot and Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
        raise fail(cmd, f"--plot {args.plot!r} must end in one of {', '.join(PLOT_SUFFIXES)}")
    for flag in ("json", "csv", "plot"):
        value = getattr(args, flag)
        if value and value != "-" and not Path(value).resolve().parent.is_dir():
            raise fail(cmd, f"--{flag} {value!r}: folder {str(Path(value).parent)!r} does not exist")
    specs = parse_controllers(cmd, args.controller, args.policy, args.model)
    env_id, env_kwargs = choose_env(cmd, args, specs)
    env = make_env(cmd, env_id, env_kwargs)
    if args.hardware:
        from ultra_spine_env.hardware_file import load

        try:
            load(args.hardware, env.unwrapped.design)
        except UltraSpineError as err:
            raise fail(cmd, f"--hardware: {err}") from None
    build_controllers(cmd, specs, env)
    env.close()

    from tqdm import tqdm

    total = args.episodes * len(specs)
    with tqdm(total=total, desc="evaluate", unit="episode", disable=args.no_progress, file=sys.stderr) as bar:
        report, evaluations = paired_report(
            specs,
            env_id,
            args.episodes,
            args.seed,
            env_kwargs,
            bar.update,
            workers=args.workers,
            hardware=args.hardware,
        )
    if args.json == "-":
        print(json.dumps(report, indent=2))
    else:
        print(format_table(report))
    if args.json and args.json != "-":
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    if args.csv:
        write_csv(evaluations, args.csv)
        print(f"wrote {args.csv}", file=sys.stderr)
    if args.plot:
        plot_report(evaluations, report, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
