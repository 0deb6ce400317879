"""`ultra-spine record`: write rollouts of a policy or a baseline to a rerun recording.

    ultra-spine record --controller ik_feedback --episodes 1 --out rollout.rrd
    rerun rollout.rrd

Episode i is the one `ultra-spine evaluate` runs with the same --env, --env-kwargs and --seed (reset
with seed + i), so a recording shows an evaluated episode; a policy runs on the env of its run's
config.yml. The recording holds the spine (rods, nodes, cables coloured by tension), the target pose as
a ghost, and time series of the tip errors, spindle angles, motor torques, cable tensions and reward
terms on a `step` timeline (and `sim_time`); see `ultra_spine_env.recording` for the entity paths. It is flushed every
--flush-every steps, so an interrupted run leaves a file readable up to the last flush.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..evaluation.episodes import run_episode
from .evaluate import add_common_arguments, build_controllers, choose_env, make_env, only_one, parse_controllers
from .exits import fail


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `record` subcommand."""
    p = subparsers.add_parser(
        "record",
        help="write rollouts to a rerun .rrd recording (open it with `rerun FILE.rrd`)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_common_arguments(p, episodes=1, many=False)
    p.add_argument(
        "--out",
        default="rollout.rrd",
        metavar="FILE.rrd",
        help="the recording (default: rollout.rrd); with {episode} in the name, one file per episode",
    )
    p.add_argument("--flush-every", type=int, default=10, help="write to disk every this many steps (default: 10)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine record`."""
    from tqdm import tqdm

    from ultra_spine_env.recording import RecordRerun

    cmd = "record"
    if args.episodes < 1:
        raise fail(cmd, f"--episodes {args.episodes} must be at least 1")
    if args.flush_every < 1:
        raise fail(cmd, f"--flush-every {args.flush_every} must be at least 1")
    if Path(args.out).suffix != ".rrd":
        raise fail(cmd, f"--out {args.out!r} must end in .rrd")
    specs = parse_controllers(cmd, args.controller, args.policy, args.model)
    spec = only_one(cmd, specs)
    env_id, env_kwargs = choose_env(cmd, args, specs)
    env = make_env(cmd, env_id, env_kwargs)
    (controller,) = build_controllers(cmd, specs, env)
    properties = {
        "env_id": env_id,
        "env_kwargs": json.dumps(env_kwargs, sort_keys=True),
        "controller": spec.label,
        "source": spec.reported_source,
        "seed": args.seed,
        "episodes": args.episodes,
    }
    env = RecordRerun(
        env, args.out, flush_every=args.flush_every, name=f"{spec.label} on {env_id}", properties=properties
    )
    print(f"{'episode':>7} {'seed':>9} {'steps':>5} {'success':>7} {'orientation [mrad]':>18} {'position [mm]':>13}")
    try:
        for i in tqdm(range(args.episodes), desc="record", unit="episode", disable=args.no_progress, file=sys.stderr):
            r = run_episode(env, controller, args.seed + i)
            print(
                f"{i:>7} {r.seed:>9} {r.steps:>5} {str(r.success):>7} {r.orientation_error * 1e3:>18.2f} "
                f"{r.position_error * 1e3:>13.2f}" + ("  diverged" if r.diverged else "")
            )
    finally:
        env.close()
    for path in env.paths:
        print(f"wrote {path}; open it with: rerun {path}")
    return 0
