"""`ultra-spine dataset`: rollouts of a controller or policy as a Minari dataset (offline RL, imitation).

    ultra-spine dataset --controller ik_feedback --episodes 100 \\
        --env-kwargs '{"randomization": {"gear_ratio_error": 0.15}}'
    python -c "import minari; print(minari.load_dataset('ultra-spine/bend-v3-ik_feedback-v0'))"

--controller also takes a privileged controller (oracle_feedback, which reads the drawn hardware). Episode i
is reset with seed + i (default seed 0: the evaluation's held-out episodes start at 990000 and
1000000). The dataset goes under MINARI_DATASETS_PATH (default ~/.minari/datasets), its id by default
ultra-spine/<env>-<controller>-v0 (docs/datasets.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from ultra_spine_env.errors import UltraSpineError

from ..evaluation.datasets import DATA_FORMATS, dataset_id, write_dataset
from .evaluate import add_common_arguments, build_controllers, choose_env, fail, make_env, only_one, parse_controllers


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `dataset` subcommand."""
    p = subparsers.add_parser(
        "dataset",
        help="write rollouts of a controller or policy as a Minari dataset",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_common_arguments(p, episodes=100)
    p.set_defaults(seed=0)
    p.add_argument(
        "--id", dest="dataset_id", metavar="ID", help="the dataset id (default: ultra-spine/<env>-<ctrl>-v0)"
    )
    p.add_argument("--path", metavar="DIR", help="where Minari keeps datasets (sets MINARI_DATASETS_PATH)")
    p.add_argument("--format", default="arrow", choices=DATA_FORMATS, help="Minari's storage (default: arrow)")
    p.add_argument("--overwrite", action="store_true", help="replace a local dataset of the same id")
    p.add_argument("--author", default=None, help="the dataset's author (Minari metadata)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine dataset`."""
    cmd = "dataset"
    if args.episodes < 1:
        raise fail(cmd, f"--episodes {args.episodes} must be at least 1")
    specs = parse_controllers(cmd, args.controller, args.policy, args.model)
    controller = only_one(cmd, specs)
    if args.path:
        os.environ["MINARI_DATASETS_PATH"] = os.path.abspath(args.path)
    env_id, env_kwargs = choose_env(cmd, args, specs)  # a policy's own env unless told otherwise
    env = make_env(cmd, env_id, env_kwargs)
    build_controllers(cmd, specs, env)  # a bad policy fails before any episode
    env.close()
    name = args.dataset_id or dataset_id(env_id, controller.label)

    from tqdm import tqdm

    start = time.perf_counter()
    try:
        with tqdm(
            total=args.episodes, desc="dataset", unit="episode", disable=args.no_progress, file=sys.stderr
        ) as bar:
            summary = write_dataset(
                controller,
                env_id,
                args.episodes,
                args.seed,
                env_kwargs,
                name=name,
                data_format=args.format,
                overwrite=args.overwrite,
                author=args.author,
                progress=bar.update,
            )
    except ValueError as err:
        raise fail(cmd, str(err)) from None
    except UltraSpineError as err:
        raise fail(cmd, f"{type(err).__name__}: {err}") from None
    print(
        f"wrote {summary.dataset_id}: {summary.episodes} episodes, {summary.steps} steps, success "
        f"{summary.success_rate:.2f}, mean return {summary.mean_return:.1f} ({time.perf_counter() - start:.0f} s); "
        f"load it with minari.load_dataset({summary.dataset_id!r})"
    )
    return 0
