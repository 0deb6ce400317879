"""`ultra-spine faults`: the fault map, how each controller fares as one fault at a time grows.

    ultra-spine faults                                     # every axis and the lab preset, every baseline but zero
    ultra-spine faults --axes gear_ratio_error,pose_noise --levels pose_noise=0,1,2 --episodes 20
    ultra-spine faults --policy bend --out faults_bend     # a policy beside the baselines
    ultra-spine faults --address auto --out /shared/faults # one Ray task per condition on a cluster

Each fault axis alone (the other faults at the env id's defaults) at its levels, and the lab preset
(faults="lab") as one more condition:

    gear_ratio_error   0 0.05 0.1 0.15 0.2 0.3   randomization.gear_ratio_error (each drum within ±level)
    actuation_delay    0 0.025 0.05 0.1 0.15 s   actuation_delay (fixed)
    pose_noise         0 0.5 1 2 4               the lab's motion capture (0.5 mm, 2 mrad, 10 ms, 100 Hz,
                                                 velocities from the poses) with its noise stds times level;
                                                 0: exact sensors
    eyelet_friction    0 0.1 0.2 0.3 0.4         eyelet_friction (0: frictionless)
    spreads            0 0.05 0.1 0.2            randomization.stiffness_spread and mass_spread together
    lab                                          the preset: every fault at once

Every controller meets the same paired episodes (episode i is reset with seed + i in every condition). A
policy runs on the condition's env with its observation keys. Per condition and controller: the success of
every episode, the success rate and its Wilson 95 % interval, the mean final tip errors, the paired comparison
with the fault-free condition (exact McNemar); per condition the oracle's reachable share (frictionless
statics on the drawn hardware: with eyelet friction an estimate).

OUT/faults.json and OUT/faults.md are written as conditions complete, OUT/faults.png at the end (or at Ctrl-C);
the same command on the same --out resumes, skipping what is done with the same settings.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ultra_spine_env import ENV_IDS
from ultra_spine_env.config import did_you_mean

from ..evaluation.fault_plan import AXES, DEFAULT_AXES, FAULT_SEED, PRESET, default_controllers, plan_conditions
from ..evaluation.faults import FaultMap
from ..evaluation.paired import env_for_policies, with_policy_observation
from .evaluate import build_controllers, make_env, parse_controllers
from .exits import fail

#: Episodes per condition and controller by default: the default map (22 distinct conditions, 4 baselines: 3520
#: episodes) in about 10 minutes on 2 idle cores with --workers 2 (docs/faults.md, "The fault map").
DEFAULT_EPISODES = 40


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `faults` subcommand."""
    p = subparsers.add_parser(
        "faults",
        help="the fault map: every controller as each fault alone grows, and on the lab preset (paired episodes)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--axes",
        action="append",
        default=[],
        metavar="A,B",
        help=f"the fault axes to map, a comma list: {', '.join(DEFAULT_AXES)} ({PRESET}: the preset; default: all)",
    )
    p.add_argument(
        "--levels",
        action="append",
        default=[],
        metavar="AXIS=V1,V2",
        help="an axis's levels in its unit (gear_ratio_error and spreads as shares, actuation_delay in s, pose_noise "
        "as multiples of the lab's motion capture, eyelet_friction as a coefficient); repeatable",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help="a baseline (or a privileged controller); repeatable or a comma list (default: every baseline but zero: "
        f"{', '.join(default_controllers())})",
    )
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="PATH",
        help="an SB3 model zip, its run folder, or a shipped policy's name, run beside the baselines on every "
        "condition with its observation keys; repeatable (policies of one env)",
    )
    p.add_argument(
        "--env", default=None, help=f"env id (one of {', '.join(ENV_IDS)}; default: the policies', else Bend-v3)"
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=DEFAULT_EPISODES,
        help=f"paired episodes per condition and controller (default: {DEFAULT_EPISODES})",
    )
    p.add_argument(
        "--seed", type=int, default=FAULT_SEED, help=f"episode i is reset with seed + i (default: {FAULT_SEED})"
    )
    p.add_argument("--workers", type=int, default=2, help="processes to split the episodes over (default: 2)")
    p.add_argument(
        "--address",
        default=None,
        help="a Ray cluster (auto, or ray://HOST:PORT; the sweep extra): one Ray task of one CPU per condition, "
        "--workers unused",
    )
    p.add_argument(
        "--out", default="faults", metavar="DIR", help="folder of faults.json, faults.md, faults.png (default: faults)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _axes(given: list[str]) -> list[str] | None:
    names = [n.strip() for item in given for n in item.split(",") if n.strip()]
    return names or None


def _levels(cmd: str, given: list[str]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for item in given:
        axis, sep, values = item.partition("=")
        axis = axis.strip()
        if not sep or not axis:
            raise fail(cmd, f"--levels {item!r} must be AXIS=V1,V2,... (e.g. gear_ratio_error=0,0.1,0.2)")
        if axis == PRESET:
            raise fail(cmd, f"--levels {item!r}: {PRESET!r} is a fault preset, one condition: it has no levels")
        if axis not in AXES:
            hint, known = did_you_mean(axis, AXES), ", ".join(AXES)
            raise fail(cmd, f"--levels {item!r}: unknown fault axis {axis!r}{hint}; expected one of {known}")
        if axis in out:
            raise fail(cmd, f"--levels names {axis!r} twice")
        try:
            out[axis] = [float(v) for v in values.split(",") if v.strip()]
        except ValueError:
            raise fail(cmd, f"--levels {item!r}: the levels must be numbers") from None
        if not out[axis]:
            raise fail(cmd, f"--levels {item!r}: give at least one level")
    return out


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine faults`."""
    cmd = "faults"
    if args.episodes < 1:
        raise fail(cmd, f"--episodes {args.episodes} must be at least 1")
    if args.workers < 1:
        raise fail(cmd, f"--workers {args.workers} must be at least 1")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise fail(cmd, f"--out {args.out!r} is a file, not a folder")
    if args.address is not None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise fail(cmd, '--address needs Ray: pip install -e ".[sweep]"') from None
    specs = parse_controllers(cmd, args.controller or [",".join(default_controllers())], args.policy)
    try:
        env_id, _ = env_for_policies(specs, args.env, {})  # the policies' env id; their kwargs give way to the faults
        observation = with_policy_observation({}, specs)
    except ValueError as err:
        raise fail(cmd, str(err)) from None
    axes, levels = _axes(args.axes), _levels(cmd, args.levels)
    if env_id not in ENV_IDS:
        make_env(cmd, env_id, {})  # exits naming the id
    try:
        conditions = plan_conditions(env_id, axes, levels, observation)
    except ValueError as err:
        raise fail(cmd, str(err)) from None
    env = make_env(cmd, env_id, conditions[0].env_kwargs)
    build_controllers(cmd, specs, env)  # a bad policy fails before any episode runs
    env.close()
    try:
        fault_map = FaultMap(
            out, env_id, specs, conditions, episodes=args.episodes, seed=args.seed, observation_kwargs=observation
        )
    except ValueError as err:
        raise fail(cmd, f"--out {args.out!r}: {err}") from None
    if fault_map.replaced:
        print(f"{out / FaultMap.JSON}: not resumed, {fault_map.replaced}: it is rewritten", file=sys.stderr)
    elif fault_map.resumed:
        print(f"{out}: resuming, {fault_map.resumed} controller-conditions done", file=sys.stderr)

    from tqdm import tqdm

    total, left = fault_map.total_episodes, fault_map.pending_episodes
    with tqdm(
        total=total, initial=total - left, desc="faults", unit="episode", disable=args.no_progress, file=sys.stderr
    ) as bar:
        fault_map.run(bar.update, workers=args.workers, address=args.address)
    print(fault_map_table(out))
    for name in (FaultMap.JSON, FaultMap.MARKDOWN, FaultMap.FIGURE):
        print(f"wrote {out / name}", file=sys.stderr)
    return 0


def fault_map_table(out: Path) -> str:
    """The tables faults.md holds."""
    return (out / FaultMap.MARKDOWN).read_text().rstrip("\n")
