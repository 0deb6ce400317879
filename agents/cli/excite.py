"""`ultra-spine excite`: the excitation that identifies a robot's hardware in half a minute (docs/lab.md), run on a
simulated robot and recorded, or written out as a command file for a real one.

    ultra-spine excite --commands excite.csv                      # for a lab: time, spindle angles, speeds
    ultra-spine excite --env-kwargs '{"randomization": {"gear_ratio_error": 0.15, "stiffness_spread": 0.1, \\
        "mass_spread": 0.1}}' --seed 7 --out log.csv --truth robot.json          # a hidden robot, recorded
    ultra-spine excite --hardware robot.json --out log.csv --dataset ultra-spine/bend-v3-excite-v0

The trajectory: holds of --hold s at spread spindle-angle sets around the bend workspace, each also winding
antagonists together so that the tensions change, joined by smooth (cycloidal) moves;
`ultra_spine_agents.identify.excite`
says which motion determines which parameter. The simulated robot is the env's hardware drawn from --seed (the
randomisation of --env-kwargs), or the hardware file --hardware pinned; the motion capture adds --noise.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ultra_spine_env.errors import UltraSpineError
from ultra_spine_env.hardware_file import load, pinned_kwargs, save

from ..identify.excite import excitation, record_dataset, run_excitation, write_commands
from ..identify.mocap import LAB_MOCAP, NO_NOISE, MocapNoise, write_table
from .evaluate import make_env, parse_env_kwargs
from .exits import fail
from .hardware import describe, hardware_of


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `excite` subcommand."""
    p = subparsers.add_parser(
        "excite",
        help="run the identification's excitation on a simulated robot, or write it for a real one",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--env", default="UltraSpine/Bend-v3", help="env id (default: UltraSpine/Bend-v3)")
    p.add_argument("--env-kwargs", default=None, metavar="JSON", help="gym.make keyword arguments, as JSON")
    p.add_argument("--seed", type=int, default=0, help="the reset seed (draws the hidden robot; default 0)")
    p.add_argument("--hardware", metavar="FILE.json", help="run on this robot (a hardware file) instead of the draw")
    p.add_argument("--seconds", type=float, default=30.0, help="the excitation's length [s] (default: 30)")
    p.add_argument("--hold", type=float, default=1.0, help="each hold [s] (default: 1)")
    p.add_argument(
        "--noise",
        default="lab",
        help="motion-capture noise: lab (0.5 mm, 2 mrad per vertebra pose), none, or POSITION_M,ROTATION_RAD",
    )
    p.add_argument("--out", metavar="LOG.csv", help="write the recorded log as a table (docs/lab.md's columns)")
    p.add_argument("--dataset", metavar="ID", help="write the run as a Minari dataset of this id")
    p.add_argument("--path", metavar="DIR", help="where Minari keeps datasets (sets MINARI_DATASETS_PATH)")
    p.add_argument("--overwrite", action="store_true", help="replace a Minari dataset of the same id")
    p.add_argument("--truth", metavar="FILE.json", help="write the simulated robot's hardware (its true values)")
    p.add_argument("--commands", metavar="FILE.csv", help="write the command file for a robot (time, angles, speeds)")
    p.add_argument("--rate", type=float, default=100.0, help="the command file's rate [Hz] (default: 100)")
    p.set_defaults(func=run)


def parse_noise(command: str, text: str) -> MocapNoise:
    """--noise: lab, none, or two numbers (position [m], rotation [rad])."""
    if text == "lab":
        return LAB_MOCAP
    if text == "none":
        return NO_NOISE
    try:
        pos, rot = (float(x) for x in text.split(","))
    except ValueError:
        raise fail(
            command, f"--noise {text!r}: expected lab, none, or POSITION_M,ROTATION_RAD (e.g. 0.0005,0.002)"
        ) from None
    if not (0 <= pos < 0.05 and 0 <= rot < 0.5):
        raise fail(command, f"--noise {text!r}: position in [0, 0.05) m and rotation in [0, 0.5) rad expected")
    return MocapNoise(pos, rot, LAB_MOCAP.rate)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine excite`."""
    cmd = "excite"
    if not (args.out or args.dataset or args.truth or args.commands):
        raise fail(cmd, "nothing to write: give --out LOG.csv, --dataset ID, --truth FILE.json or --commands FILE.csv")
    for flag in ("out", "truth", "commands"):
        value = getattr(args, flag)
        if value and not Path(value).resolve().parent.is_dir():
            raise fail(cmd, f"--{flag} {value!r}: folder {str(Path(value).parent)!r} does not exist")
    if args.rate <= 0:
        raise fail(cmd, f"--rate {args.rate} must be > 0 Hz")
    noise = parse_noise(cmd, args.noise)
    kwargs = {"episode_duration": 600.0, **parse_env_kwargs(cmd, args.env_kwargs)}  # the excitation ends it
    env = make_env(cmd, args.env, kwargs)
    design = env.unwrapped.design
    spec = None
    if args.hardware:
        try:
            spec = load(args.hardware, design)
        except UltraSpineError as err:
            raise fail(cmd, f"--hardware: {err}") from None
        env.close()
        env = make_env(cmd, args.env, {**kwargs, **pinned_kwargs(spec, design)})
    try:
        plan = excitation(design, args.seconds, hold=args.hold)
    except ValueError as err:
        raise fail(cmd, str(err)) from None
    print(f"excitation: {len(plan.holds)} holds of {plan.hold} s in {plan.duration:.1f} s")
    if args.commands:
        write_commands(plan, args.commands, args.rate)
        print(f"wrote {args.commands}: the command file ({args.rate:g} Hz)")
    if not (args.out or args.dataset or args.truth):
        return 0
    if args.path:
        import os

        os.environ["MINARI_DATASETS_PATH"] = os.path.abspath(args.path)
    if args.dataset:
        from ..evaluation.datasets import import_minari

        minari = import_minari()
        if args.dataset in minari.list_local_datasets() and not args.overwrite:
            raise fail(cmd, f"dataset {args.dataset!r} exists under {minari.storage.get_dataset_path()} (--overwrite)")
    source = f"excitation on {args.env}" + (f" with {args.hardware}" if args.hardware else f", reset seed {args.seed}")
    try:
        log, _ = run_excitation(env, plan, noise, seed=args.seed, source=source)
    except RuntimeError as err:
        raise fail(cmd, str(err)) from None
    truth = (
        spec if spec is not None else hardware_of(env, f"{args.env} with env kwargs {kwargs}, reset seed {args.seed}")
    )
    if args.out:
        write_table(log, args.out)
        print(f"wrote {args.out}: {len(log.time)} samples at {log.rate:.0f} Hz, vertebrae 1-{len(log.vertebrae)}")
    if args.truth:
        save(truth, args.truth, design)
        print(f"wrote {args.truth}: the simulated robot ({describe(truth, design)})")
    if args.dataset:
        hw = spec
        try:
            name = record_dataset(args.env, plan, args.dataset, kwargs, hw, noise, args.seed, overwrite=args.overwrite)
        except (ValueError, RuntimeError) as err:
            raise fail(cmd, str(err)) from None
        print(f"wrote Minari dataset {name}: identify it with `ultra-spine identify {name}`")
    env.close()
    return 0
