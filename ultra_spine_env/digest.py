"""A registered id's behaviour as a digest: what a short seeded rollout gives, in a few numbers per quantity.

An id's version names one behaviour (Gymnasium bumps the version for any change that moves results). The
digest pins it: a seeded rollout (randomised hardware, seeded actions, autoresets) is reduced, per
observation entry, for the reward and per info key, to its sum of magnitudes and three fixed random
projections. A change that moves results (a physics constant, an observation entry, a reward weight) moves
them far beyond the last-bit differences of another machine's floating point, which stay below `RTOL` of the
magnitudes. tests/data/env_digests.json holds the digest of every registered id; regenerate it, once the
version is bumped and docs/versions.md's table says why, with

    python -m ultra_spine_env.digest --write tests/data/env_digests.json
"""

from __future__ import annotations

import argparse
import json
import sys
import zlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: The rollout: seeded hardware draws and actions, episodes of `EPISODE` steps (so that it crosses resets).
SEED, STEPS, EPISODE = 2026, 120, 50
RANDOMIZATION = {
    "gear_ratio_error": 0.15,
    "stiffness_spread": 0.1,
    "mass_spread": 0.1,
    "damping_spread": 0.2,
}
#: The sensors of the rollout: every part of the model at work (noise, latency, a rate, the velocity estimator).
SENSORS = {
    "pose": {"position_std": 0.001, "orientation_std": 0.002, "latency": 0.01, "rate": 100.0},
    "velocity": {"estimator": "poses", "cutoff": 10.0},
    "spindles": {"std": 0.001, "latency": 0.02, "rate": 25.0},
}
#: Two digests agree when every number is within RTOL of its quantity's sum of magnitudes (float32
#: observations: their rounding is 6e-8 of a value).
RTOL = 1e-6
PROJECTIONS = 3


def rollout(env_id: str, seed: int = SEED, steps: int = STEPS, **env_kwargs: Any) -> dict[str, np.ndarray]:
    """The rollout's quantities, each (steps, size) float64: `obs/<entry>`, `reward`, `info/<key>`, and
    `layout` (the observation's entry names and sizes, the info keys, the action space) as text."""
    import gymnasium as gym

    import ultra_spine_env  # noqa: F401  (registers the ids)

    kwargs = {"randomization": RANDOMIZATION, "sensors": SENSORS, **env_kwargs}
    env = gym.make(env_id, max_episode_steps=EPISODE, **kwargs)
    structure = env.unwrapped.observation_structure
    rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    rows: dict[str, list] = {"reward": [0.0]}
    frames = [(obs, info)]
    for _ in range(steps):
        action = rng.uniform(-1.1, 1.1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        rows["reward"].append(reward)
        frames.append((obs, info))
        if terminated or truncated:
            obs, info = env.reset()
            rows["reward"].append(0.0)
            frames.append((obs, info))
    out = {"reward": np.asarray(rows["reward"], float)[:, None]}
    for name in structure.sizes():
        out[f"obs/{name}"] = np.stack([o[structure[name]] for o, _ in frames]).astype(float)
    for key in frames[0][1]:
        out[f"info/{key}"] = np.stack([np.atleast_1d(np.asarray(i[key], float)) for _, i in frames])
    layout = {
        "observation": structure.sizes(),
        "info": sorted(frames[0][1]),
        "action": [list(env.action_space.shape), str(env.action_space.dtype)],
    }
    env.close()
    return out | {"layout": json.dumps(layout, sort_keys=True)}


def digest(quantities: Mapping[str, Any]) -> dict[str, Any]:
    """Per quantity: [sum of |values|, projection 1, 2, 3] (the weights seeded by the quantity's name, stable
    across processes and machines); the layout as it is."""
    out: dict[str, Any] = {}
    for name, values in quantities.items():
        if name == "layout":
            out[name] = json.loads(values)
            continue
        x = np.nan_to_num(np.asarray(values, float), nan=-1.0).ravel()  # NaN (a diverged step's) counts as -1
        w = np.random.default_rng(zlib.crc32(name.encode())).uniform(-1.0, 1.0, (PROJECTIONS, x.size))
        out[name] = [float(np.abs(x).sum()), *(float(v) for v in w @ x)]
    return out


def env_digest(env_id: str, **env_kwargs: Any) -> dict[str, Any]:
    """The digest of `env_id`'s rollout (`rollout`, `digest`), with the id's version."""
    return {"env_id": env_id, "version": int(env_id.rpartition("-v")[2]), **digest(rollout(env_id, **env_kwargs))}


def differences(expected: Mapping[str, Any], got: Mapping[str, Any], rtol: float = RTOL) -> list[str]:
    """What differs between two digests, one line per quantity (empty: the same behaviour)."""
    lines = []
    for name in sorted(set(expected) | set(got)):
        a, b = expected.get(name), got.get(name)
        if name in ("env_id", "version", "layout"):
            if a != b:
                lines.append(f"{name}: {a!r} -> {b!r}")
            continue
        if a is None or b is None:
            lines.append(f"{name}: {'new' if a is None else 'gone'}")
            continue
        scale = max(abs(a[0]), abs(b[0]), 1e-12)
        worst = max(abs(x - y) for x, y in zip(a, b)) / scale
        if worst > rtol:
            lines.append(f"{name}: moved by {worst:.3g} of its magnitude (sum |x| {a[0]:.6g} -> {b[0]:.6g})")
    return lines


def dumps(digests: Mapping[str, Mapping[str, Any]]) -> str:
    """The digests as JSON, one line per quantity."""
    ids = []
    for env_id in sorted(digests):
        d = digests[env_id]
        lines = ",\n".join(f"  {json.dumps(k)}: {json.dumps(d[k], sort_keys=True)}" for k in sorted(d))
        ids.append(f" {json.dumps(env_id)}: {{\n{lines}\n }}")
    return "{\n" + ",\n".join(ids) + "\n}\n"


def write_or_check(
    argv: Sequence[str] | None,
    prog: str,
    description: str,
    what: str,
    compute: Callable[[], dict[str, Any]],
    differences: Callable[[Mapping[str, Any], Mapping[str, Any]], list[str]],
    dumps: Callable[[Mapping[str, Any]], str],
) -> int:
    """The command line of a pin file (the digests here, the shipped policies' pins in
    `ultra_spine_agents.evaluation.pins`): `--write FILE` writes `dumps(compute())`, `--check FILE` prints each
    of `differences(stored, computed)` and returns 1 if there are any, neither prints the JSON."""
    p = argparse.ArgumentParser(prog=prog, description=description)
    p.add_argument("--write", metavar="FILE", help=f"write the {what} to FILE (JSON)")
    p.add_argument("--check", metavar="FILE", help=f"compare the {what} with FILE; exit 1 on a difference")
    args = p.parse_args(argv)
    got = compute()
    if args.check:
        stored = json.loads(Path(args.check).read_text())
        bad = {name: differences(stored.get(name, {}), value) for name, value in got.items()}
        for name, lines in bad.items():
            for line in lines:
                print(f"{name}: {line}")
        return 1 if any(bad.values()) else 0
    text = dumps(got)
    if args.write:
        Path(args.write).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m ultra_spine_env.digest [--write FILE] [--check FILE]`: every registered id's digest."""
    import ultra_spine_env

    return write_or_check(
        argv,
        "python -m ultra_spine_env.digest",
        __doc__.split("\n\n")[0],
        "digests of every registered id",
        lambda: {env_id: env_digest(env_id) for env_id in ultra_spine_env.ENV_IDS},
        differences,
        dumps,
    )


if __name__ == "__main__":
    sys.exit(main())
