"""`ultra-spine hardware`: an episode's drawn hardware as a hardware file (the robot's gear ratios, springs, masses,
rest-length offsets, friction and delay; docs/lab.md).

    ultra-spine hardware --env UltraSpine/Bend-v3 \\
        --env-kwargs '{"randomization": {"gear_ratio_error": 0.15}}' --seed 7 --out robot.json

The env is reset with --seed, which draws its hardware from the randomisation of --env-kwargs (none: the nominal
robot); the file can pin that robot for other tools (`ultra-spine excite --hardware`, `evaluate --hardware`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ultra_spine_env.hardware_file import HardwareSpec, save

from .evaluate import make_env, parse_env_kwargs
from .exits import fail


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `hardware` subcommand."""
    p = subparsers.add_parser(
        "hardware",
        help="write an episode's drawn hardware as a hardware file",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--env", default="UltraSpine/Bend-v3", help="env id (default: UltraSpine/Bend-v3)")
    p.add_argument("--env-kwargs", default=None, metavar="JSON", help="gym.make keyword arguments, as JSON")
    p.add_argument("--seed", type=int, default=0, help="the reset seed that draws the hardware (default: 0)")
    p.add_argument("--out", required=True, metavar="FILE.json", help="the hardware file to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine hardware`."""
    cmd = "hardware"
    out = Path(args.out)
    if not out.resolve().parent.is_dir():
        raise fail(cmd, f"--out {args.out!r}: folder {str(out.parent)!r} does not exist")
    kwargs = parse_env_kwargs(cmd, args.env_kwargs)
    env = make_env(cmd, args.env, kwargs)
    env.reset(seed=args.seed)
    u = env.unwrapped
    spec = hardware_of(env, f"{args.env} with env kwargs {kwargs}, reset seed {args.seed}")
    save(spec, out, u.design)
    err = spec.gear_ratio_error(u.design)
    print(
        f"wrote {out}: {describe(spec, u.design)}; drum ratio errors "
        f"{100 * np.min(err):+.1f} .. {100 * np.max(err):+.1f} %"
    )
    env.close()
    return 0


def hardware_of(env, source: str) -> HardwareSpec:
    """The hardware of the episode `env` was just reset to (its drawn arrays and actuation delay)."""
    u = env.unwrapped
    hw = u.hardware
    return HardwareSpec.from_hardware(hw, u.design, hw.rest_offset, float(hw.delay), source=source)


def describe(spec: HardwareSpec, design) -> str:
    """A hardware in one line: stiffness and mass ranges, delay."""
    return (
        f"K {spec.stiffness.min():.0f}..{spec.stiffness.max():.0f} N/m, masses "
        f"{', '.join(f'{m:.3f}' for m in spec.masses(design))} kg, actuation delay {spec.delay * 1e3:.0f} ms"
    )
