"""Vectorised-env benchmark: SB3's SubprocVecEnv with 2 workers against one env.

vec_speedup = env steps per second of `SubprocVecEnv` with 2 workers (each stepping one env) over
those of one env in `DummyVecEnv` (the same SB3 stepping and auto-reset, in this process), both with
uniformly random actions drawn beforehand and interleaved block by block on the wall clock (the
workers run in other processes, so only elapsed time means anything here). The ideal is 2; the
machine needs two free cores for it.

Run: python benchmarks/bench_vec.py [--seconds S] [--json FILE] [--env-id ID]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import interleave  # noqa: E402

BLOCK = 25  # vec steps per timed block


def _make(env_id: str):
    def thunk():
        import ultra_spine_env  # noqa: F401  (registers the ids in a fresh worker)

        return gym.make(env_id)

    return thunk


def run(seconds: float = 2.0, env_id: str = "UltraSpine/Bend-v0", n_workers: int = 2) -> dict:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    single = DummyVecEnv([_make(env_id)])
    vec = SubprocVecEnv([_make(env_id) for _ in range(n_workers)], start_method="fork")  # as agents/train.py
    try:
        for i, venv in enumerate((single, vec)):
            venv.seed(i)
            venv.reset()
        rng = np.random.default_rng(0)
        a1 = rng.uniform(-1, 1, (BLOCK, 1, 4)).astype(np.float32)
        an = rng.uniform(-1, 1, (BLOCK, n_workers, 4)).astype(np.float32)

        def single_block() -> int:
            for a in a1:
                single.step(a)
            return BLOCK

        def vec_block() -> int:
            for a in an:
                vec.step(a)
            return BLOCK * n_workers

        single_block()
        vec_block()
        r = interleave({"single": single_block, "vec": vec_block}, seconds)
    finally:
        vec.close()
        single.close()
    one, many = r["single"]["wall_rate"], r["vec"]["wall_rate"]
    return {
        "env_id": env_id,
        "n_workers": n_workers,
        "single_env_steps_per_s": one,
        "vec_env_steps_per_s": many,
        "vec_speedup": many / one,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=2.0, help="time budget [s]")
    parser.add_argument("--env-id", default="UltraSpine/Bend-v0")
    parser.add_argument("--json", default=None, help="write the figures to this file")
    args = parser.parse_args()
    out = run(args.seconds, args.env_id)
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
