"""Environment benchmark: the env's step against a bare MuJoCo loop on its own model, and resets.

For each registered id, on one core:
- raw_mj_steps_per_s: `mujoco.mj_step(model, data, n_substeps)` in a loop on the env's compiled
  model (a second MjData), MuJoCo's own speed here (without the cable law, whose forces MuJoCo
  cannot compute: an upper bound);
- physics_steps_per_s: the plant's `SpinePhysics.advance(n_substeps)` (MuJoCo plus the cable law at
  every timestep), and env_over_physics, the share of an env step spent in it;
- env_steps_per_s: `env.step` of `gym.make(id)` with uniformly random actions (drawn beforehand;
  resets at episode ends are left out of the time), and env_over_raw = env steps x substeps per
  step / raw steps, the share of the step's time spent in the physics;
- reset_ms: mean and 95th percentile of `env.reset` with `start="neutral"` and `start="ik"`
  (random targets; ik: random start poses), and each as a multiple of one raw env step's physics;
- speedup_over_old_default: env steps per second over those of the same env with the old default
  simulation (implicitfast at 1 ms, 20 timesteps per control period), measured side by side.
Raw blocks, env blocks and resets are interleaved (see _common.py); both clocks are reported.

Run: `python -m ultra_spine_agents.benchmarks.bench_env [--seconds S] [--json FILE]`
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import yaml

import ultra_spine_env
from ultra_spine_env.config import CONFIG_DIR
from ultra_spine_env.physics import SpinePhysics

from ._common import CLOCKS, interleave, limit_threads, one_core, script_main, summary_ms

BLOCK = 25  # env steps per timed block (about 20 ms)


#: The simulation of the first releases: implicitfast at 1 ms (20 timesteps per 20 ms control period).
OLD_DEFAULT = {"integrator": "implicitfast", "timestep": 0.001}
#: [ms] the mean reset a set-point id must stay under (a tracking id's reset also solves its reference's knots).
RESET_TARGET_MS = 5.0


def reset_target_ms(env_id: str) -> float | None:
    """The reset target [ms] of a registered id: `RESET_TARGET_MS` for the set-point tasks, None for tracking."""
    return None if ultra_spine_env.is_tracking_id(env_id) else RESET_TARGET_MS


def _env_and_raw(env_id: str, seed: int = 0, spine: str | None = None):
    env = gym.make(env_id) if spine is None else gym.make(env_id, spine=spine)
    env.reset(seed=seed)
    u = env.unwrapped
    m = u.physics.model
    raw = mujoco.MjData(m)  # the same compiled model, its own data, at the env's upright equilibrium
    mujoco.mj_copyData(raw, m, u.physics.data)
    return env, u, m, raw


def _env_block(env, actions: np.ndarray):
    """A block of `BLOCK` env steps with the given actions; resets at episode ends are off the clock."""
    state = {"i": 0, "done": False}

    def block():
        excluded = {"cpu": 0.0, "wall": 0.0}
        for _ in range(BLOCK):
            if state["done"]:  # episode over: reset, off the clock
                c0, w0 = time.thread_time(), time.perf_counter()
                env.reset()
                excluded["cpu"] += time.thread_time() - c0
                excluded["wall"] += time.perf_counter() - w0
            i = state["i"] = (state["i"] + 1) % len(actions)
            _, _, terminated, truncated, _ = env.step(actions[i])
            state["done"] = terminated or truncated
        return BLOCK, excluded

    return block


def bench_steps(env_id: str, seconds: float, old_spine: str | None = None) -> dict:
    """raw_mj_steps_per_s, env_steps_per_s and env_over_raw for one id (and, with `old_spine`, the env on the
    old default simulation beside it)."""
    env, u, m, raw = _env_and_raw(env_id)
    n_sub = u.plant.n_substeps
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (4096, u.plant.n_spindles)).astype(np.float32)

    def raw_block() -> int:
        for _ in range(BLOCK):
            mujoco.mj_step(m, raw, n_sub)
        return BLOCK * n_sub

    physics = SpinePhysics(u.physics.spine)  # the same model, its own data and cable law
    physics.set_rest_lengths(u.physics.rest_lengths())
    mujoco.mj_copyData(physics.data, m, u.physics.data)

    def physics_block() -> int:
        for _ in range(BLOCK):
            physics.advance(n_sub)
        return BLOCK

    blocks = {"raw": raw_block, "physics": physics_block, "env": _env_block(env, actions)}
    if old_spine is not None:
        old, *_ = _env_and_raw(env_id, spine=old_spine)
        blocks["old_default"] = _env_block(old, actions)
    for block in blocks.values():  # warm-up
        block()
    r = interleave(blocks, seconds)
    out = {
        "n_substeps": n_sub,
        "timestep_s": float(m.opt.timestep),
        "integrator": u.design.spine_cfg.simulation(u.design.cable_model)[0],
        "raw_mj_steps_per_s": {},
        "physics_steps_per_s": {},
        "env_steps_per_s": {},
        "env_over_raw": {},
        "env_over_physics": {},
    }
    for clock in CLOCKS:
        raw_rate, env_rate = r["raw"][f"{clock}_rate"], r["env"][f"{clock}_rate"]
        out["raw_mj_steps_per_s"][clock] = raw_rate
        out["physics_steps_per_s"][clock] = r["physics"][f"{clock}_rate"]
        out["env_steps_per_s"][clock] = env_rate
        out["env_over_raw"][clock] = env_rate * n_sub / raw_rate
        out["env_over_physics"][clock] = env_rate / r["physics"][f"{clock}_rate"]
    if old_spine is not None:
        out["old_default"] = {**OLD_DEFAULT, "env_steps_per_s": {c: r["old_default"][f"{c}_rate"] for c in CLOCKS}}
        out["speedup_over_old_default"] = {c: r["env"][f"{c}_rate"] / r["old_default"][f"{c}_rate"] for c in CLOCKS}
    out["env_steps_timed"] = r["env"]["units"]
    env.close()
    return out


def bench_resets(env_id: str, seconds: float) -> dict:
    """reset_ms (mean, p95) for neutral and ik starts, timed one by one, interleaved with raw physics."""
    env, u, m, raw = _env_and_raw(env_id, seed=1)
    n_sub = u.plant.n_substeps
    kinds = ("neutral", "ik")
    samples = {k: {c: [] for c in CLOCKS} for k in kinds}
    raw_time = {c: 0.0 for c in CLOCKS}
    raw_steps = 0
    rng = np.random.default_rng(0)
    for kind in kinds:  # warm-up (imports, caches)
        env.reset(options={"start": kind})
    start, rounds = time.perf_counter(), 0
    while rounds < 5 or time.perf_counter() - start < seconds:
        for kind in rng.permutation(kinds):
            c0, w0 = time.thread_time(), time.perf_counter()
            env.reset(options={"start": str(kind)})
            w1, c1 = time.perf_counter(), time.thread_time()
            samples[kind]["cpu"].append(c1 - c0)
            samples[kind]["wall"].append(w1 - w0)
        c0, w0 = time.thread_time(), time.perf_counter()
        mujoco.mj_step(m, raw, n_sub)
        raw_time["wall"] += time.perf_counter() - w0
        raw_time["cpu"] += time.thread_time() - c0
        raw_steps += 1
        rounds += 1
    out = {}
    for kind in kinds:
        out[kind] = {c: summary_ms(samples[kind][c]) for c in CLOCKS}
        # The reset's cost in units of one env step's physics (n_substeps raw MuJoCo steps), same clock.
        out[kind]["over_raw_env_step"] = {
            c: float(np.mean(samples[kind][c])) / (raw_time[c] / raw_steps) for c in CLOCKS if raw_time[c] > 0
        }
    env.close()
    return out


def run(seconds: float = 2.0, env_ids: tuple[str, ...] | None = None, cpu: int | None = None) -> dict:
    """Figures for every id (default: all registered ones), measured on one core."""
    limit_threads()
    env_ids = tuple(env_ids or ultra_spine_env.ENV_IDS)
    out = {}
    with one_core(cpu) as used, tempfile.TemporaryDirectory() as tmp:
        old_spine = Path(tmp) / "old_default.yaml"
        spine = yaml.safe_load((CONFIG_DIR / "spine" / "paper.yaml").read_text())
        old_spine.write_text(yaml.safe_dump({**spine, **OLD_DEFAULT}))
        for env_id in env_ids:
            figures = bench_steps(env_id, seconds, str(old_spine))
            figures["reset_ms"] = bench_resets(env_id, seconds)
            figures["reset_target_ms"] = reset_target_ms(env_id)
            figures["cpu_pinned"] = used
            out[env_id] = figures
    return out


def main() -> None:
    script_main(run, __doc__)


if __name__ == "__main__":
    main()
