"""Statics benchmark: exact inverse-statics solves per second and forward statics vs simulating to rest.

Run: python benchmarks/bench_statics.py [--seconds S] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ultra_spine_env.config import load_spine_config
from ultra_spine_env.physics import SpinePhysics
from ultra_spine_env.statics import ForwardStatics, InverseStatics


def _rate(fn, seconds: float) -> tuple[float, int]:
    """Calls per second of fn(i) over about `seconds` [s]."""
    n, t0 = 0, time.perf_counter()
    while True:
        fn(n)
        n += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return n / elapsed, n


def run(seconds: float = 2.0, cable_model: str = "segmented") -> dict:
    """Measure the statics on the paper spine; returns figures and their baselines."""
    cfg = load_spine_config("paper")
    ik = InverseStatics(cfg, cable_model, "exact")
    fs = ForwardStatics(cfg, cable_model)
    rng = np.random.default_rng(0)
    poses = rng.uniform([-0.2, -0.2, -0.2], [0.2, 0.2, 0.2], size=(4096, 3))
    ik_rate, _ = _rate(lambda i: ik.solve(*poses[i % len(poses)]), seconds)

    # Forward statics from upright to the equilibrium of an IK rest-length set, against MuJoCo
    # simulating the same spine from upright until every vertebra is within 1e-6 m of that pose.
    targets = [ik.solve(*pose) for pose in poses[:16]]
    fs_rate, _ = _rate(lambda i: fs.solve(targets[i % len(targets)].rest_lengths), seconds / 2)
    physics = SpinePhysics.from_config(cfg, cable_model)

    def settle(i: int) -> int:
        sol = targets[i % len(targets)]
        physics.reset()
        physics.set_rest_lengths(sol.rest_lengths)
        R, p = fs.neutral()
        physics.set_vertebra_poses(R, p)
        for k in range(1, 20001):
            physics.step(10)
            if np.max(np.abs(physics.vertebra_poses()[1] - sol.p)) < 1e-6:
                return 10 * k
        return 200000

    steps: list[int] = []
    sim_rate, _ = _rate(lambda i: steps.append(settle(i)), seconds / 2)
    return {
        "ik_solves_per_s": ik_rate,
        "forward_statics_ms": 1e3 / fs_rate,
        "simulate_to_rest_ms": 1e3 / sim_rate,
        "simulate_to_rest_steps": float(np.mean(steps)),
        "forward_over_simulate": sim_rate and (1e3 / fs_rate) / (1e3 / sim_rate),
        "cable_model": cable_model,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    out = run(args.seconds)
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
