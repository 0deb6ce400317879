"""`ultra-spine ik`: inverse statics at a pose of the paper's pose family, as a table or JSON (and, with
--check-physics, the drift of the rest lengths held in MuJoCo)."""

from __future__ import annotations

import argparse
import json

from .exits import fail


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The `ik` subcommand."""
    p = sub.add_parser("ik", help="inverse statics at a pose of the paper's pose family")
    p.add_argument("--bend-x", type=float, default=0.0, help="theta_x per gap [rad] (tips toward +x)")
    p.add_argument("--bend-y", type=float, default=0.0, help="theta_y per gap [rad] (tips toward +y)")
    p.add_argument("--twist", type=float, default=0.0, help="psi per gap [rad] about the spine axis")
    p.add_argument("--mode", choices=("exact", "paper"), default="exact", help="load model (docs/design.md §5)")
    p.add_argument(
        "--cable-model",
        choices=("segmented", "routed"),
        default=None,
        help="cable model (default: the config's)",
    )
    p.add_argument("--config", default="paper", help="spine config name or path (default: paper)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--check-physics",
        action="store_true",
        help="hold the IK rest lengths in MuJoCo for 2 s and report the drift",
    )
    p.set_defaults(func=run)


def _check_angle(name: str, value: float, limit: float = 1.0) -> None:
    """Exit with status 2 (bad input) for an angle that is not finite or beyond `limit` [rad per gap]."""
    import math

    if not math.isfinite(value) or abs(value) > limit:
        raise fail("ik", f"{name} = {value!r} rad per gap is outside [-{limit}, {limit}]")


def run(args: argparse.Namespace) -> int:
    """Run `ultra-spine ik`."""
    from ultra_spine_env.config import load_spine_config
    from ultra_spine_env.statics import InverseStatics

    for name in ("bend_x", "bend_y", "twist"):
        _check_angle("--" + name.replace("_", "-"), getattr(args, name))
    cfg = load_spine_config(args.config)
    ik = InverseStatics(cfg, args.cable_model, args.mode)
    sol = ik.solve(args.bend_x, args.bend_y, args.twist)
    out = sol.to_dict()
    if args.check_physics:
        from ultra_spine_env.checks import hold_drift
        from ultra_spine_env.physics import SpinePhysics

        physics = SpinePhysics.from_config(cfg, ik.cable_model)
        physics.set_cable_stiffness(ik.stiffness)  # the spine config's springs per kind or cable, as the statics'
        out.update(hold_drift(physics, sol))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"inverse statics: mode={sol.mode} cable_model={sol.cable_model} "
        f"theta_x={args.bend_x} theta_y={args.bend_y} psi={args.twist} [rad per gap]"
    )
    print(f"{'cable':<18}{'length [m]':>12}{'q [N/m]':>11}{'tension [N]':>13}{'rest length [m]':>17}")
    for name, c in out["cables"].items():
        print(
            f"{name:<18}{c['length_m']:>12.5f}{c['force_density_N_per_m']:>11.2f}{c['tension_N']:>13.3f}"
            f"{c['rest_length_m']:>17.5f}"
        )
    print(f"equilibrium residual |A q - p|: {sol.residual:.3e}")
    if args.check_physics:
        print(
            f"MuJoCo check: tension error {out['tension_error_N']:.3e} N, "
            f"drift over {out['seconds']:g} s {out['hold_drift_m']:.3e} m, diverged={out['diverged']}"
        )
    return 0
