"""`ultra-spine render`: a picture of the spine (a PNG of `render_mode="rgb_array"`) while a controller drives it
toward a target, the target's pose drawn as a pale blue ghost.

    ultra-spine render --controller ik_feedback --target 0.12,0.08 --step 30 --out docs/images/spine.png

The README's picture is made by that command. The env, its kwargs and the episode's seed are as in
`ultra-spine evaluate` (a policy runs on the env of its run's config.yml); headless, it needs MUJOCO_GL=egl.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..evaluation.paired import EVAL_SEED
from .evaluate import build_controllers, choose_env, make_env, only_one, parse_controllers
from .exits import fail


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """The `render` subcommand."""
    p = subparsers.add_parser(
        "render",
        help="a PNG of the spine driven toward a target, with the target's ghost",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policy", action="append", default=[], metavar="PATH", help="a policy (as evaluate's)")
    p.add_argument(
        "--controller", action="append", default=[], metavar="NAME", help="a baseline (default: ik_feedback)"
    )
    p.add_argument("--env", default=None, help="env id (default: the policy's, else UltraSpine/Bend-v3)")
    p.add_argument("--env-kwargs", default=None, metavar="JSON", help="keyword arguments for gym.make (JSON)")
    p.add_argument("--force-env", action="store_true", help="as evaluate's: a policy on another env on purpose")
    p.add_argument(
        "--target",
        default=None,
        metavar="TX,TY[,PSI]",
        help="the target (theta_x, theta_y[, psi]) [rad per gap] (default: the episode's sampled one)",
    )
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"the episode's reset seed (default: {EVAL_SEED})")
    p.add_argument("--step", type=int, default=30, help="control steps (20 ms each) before the picture (default: 30)")
    p.add_argument("--out", default="spine.png", metavar="FILE.png", help="the picture (default: spine.png)")
    p.set_defaults(func=run)


def parse_target(text: str | None) -> tuple[float, ...] | None:
    """The --target list of 2 or 3 finite angles [rad per gap], None when not given; status 2 otherwise."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise fail("render", f"--target {text!r}: expected 2 or 3 numbers, e.g. 0.12,0.08") from None
    if len(values) not in (2, 3) or not all(map(math.isfinite, values)):
        raise fail("render", f"--target {text!r}: expected 2 or 3 finite numbers [rad per gap], e.g. 0.12,0.08")
    return values


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine render`."""
    import matplotlib.pyplot as plt

    cmd = "render"
    if args.step < 0:
        raise fail(cmd, f"--step {args.step} must be at least 0")
    if Path(args.out).suffix.lower() != ".png":
        raise fail(cmd, f"--out {args.out!r} must end in .png")
    if not Path(args.out).resolve().parent.is_dir():
        raise fail(cmd, f"--out {args.out!r}: folder {str(Path(args.out).parent)!r} does not exist")
    target = parse_target(args.target)
    specs = parse_controllers(cmd, args.controller or ([] if args.policy else ["ik_feedback"]), args.policy)
    spec = only_one(cmd, specs)
    env_id, env_kwargs = choose_env(cmd, args, specs)
    env = make_env(cmd, env_id, {**env_kwargs, "render_mode": "rgb_array"})
    (controller,) = build_controllers(cmd, specs, env)
    try:
        try:
            obs, _ = env.reset(seed=args.seed, options=None if target is None else {"target": target})
        except ValueError as err:
            raise fail(cmd, f"--target {args.target!r}: {err}") from None
        if hasattr(controller, "reset"):
            controller.reset()
        for _ in range(args.step):
            action, _ = controller.predict(obs, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        plt.imsave(args.out, env.render())
    finally:
        env.close()
    print(f"wrote {args.out}: {spec.label} on {env_id}, seed {args.seed}, after {args.step} steps")
    return 0
