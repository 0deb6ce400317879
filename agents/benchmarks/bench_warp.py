"""MuJoCo Warp benchmark: the vector env's warp backend against N, with the C engine's figure beside it in the
same run, the resets' host cost, and SB3's PPO training on the warp backend.

- warp N: `UltraSpineVectorEnv(N, backend="warp", device=D)` stepped with random actions, episodes without a
  time limit (a reset is timed by itself, below); after a warm-up (the first period compiles or loads the
  kernels and captures the graph), env steps per second on the wall clock (`steps_per_s`: N per step).
- C engine N: today's native vector env (`UltraSpineVectorEnv(N)` on every CPU's thread), the same loop, for
  N up to `c_max` (one MuJoCo model holds a thread's spines: its compile grows with N).
- reset_ms_per_world: `reset` of all N worlds over N [ms]: the host's statics (a target's reachable pose, the
  drawn hardware's equilibrium) and the writes into the device's worlds; every episode pays it once.
- train: SB3's PPO (`configs/train/ppo_bend_warp.yaml` with the given n_envs and a short rollout) on the warp
  backend, and the same config on the C engine (vec_env native), env steps per second while training (a rollout
  and its update, after one untimed).

On a GPU: ultra-spine bench --only warp --device cuda (sizes 1 .. 65,536 where memory allows).
Run: `ultra-spine bench --only warp [--device cpu|cuda] [--sizes 1,4,16] [--seconds S] [--json FILE]`
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from ..training.config import TRAIN_CONFIG_DIR

#: Default sizes per device kind.
SIZES = {"cpu": (1, 4, 16, 64, 256), "cuda": (1, 64, 1024, 4096, 16384, 65536)}
#: The largest N the C engine's vector env is built for (its models' compile grows with N).
C_MAX = 1024
ENV_ID = "UltraSpine/Bend-v3"
TRAIN_CONFIG = TRAIN_CONFIG_DIR / "ppo_bend_warp.yaml"


def _rate(venv, n: int, seconds: float, min_steps: int, warmup: int) -> dict:
    """Env steps per second of `venv` (N = n) stepped with random actions for `seconds` (at least `min_steps`)."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (16, n, venv.n_spindles)).astype(np.float32)
    venv.reset(seed=0)
    t0 = time.perf_counter()
    for k in range(warmup):
        venv.step(actions[k % 16])
    warm_s = time.perf_counter() - t0
    steps, t0 = 0, time.perf_counter()
    while steps < min_steps or time.perf_counter() - t0 < seconds:
        venv.step(actions[steps % 16])
        steps += 1
    wall = time.perf_counter() - t0
    return {"steps_per_s": steps * n / wall, "batch_steps_per_s": steps / wall, "timed_steps": steps,
            "warmup_s": warm_s}  # fmt: skip


def _reset_ms(venv, n: int, rounds: int = 2) -> float:
    """`reset` of all n worlds, per world [ms] (the best of `rounds`)."""
    best = float("inf")
    for r in range(rounds):
        t0 = time.perf_counter()
        venv.reset(seed=100 + r)
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e3


def bench_env(device: str, sizes: Sequence[int], seconds: float, c_max: int = C_MAX, log=print) -> dict:
    """steps_per_s of the warp backend and of the C engine for each N, and the reset cost per world."""
    from ultra_spine_env.vector import UltraSpineVectorEnv

    warp, c_engine = {}, {}
    for n in sizes:
        venv = None
        try:
            venv = UltraSpineVectorEnv(n, "bend", max_episode_steps=None, backend="warp", device=device)
            r = _rate(venv, n, seconds, min_steps=5, warmup=3)
            r["reset_ms_per_world"] = _reset_ms(venv, n)
        except (MemoryError, RuntimeError) as err:  # the device's memory: the larger sizes fail too
            warp[str(n)] = {"error": f"{type(err).__name__}: {err}"[:300]}
            log(f"bench warp: N={n} failed ({type(err).__name__}: {err}); stopping the sizes here")
            break
        finally:
            if venv is not None:
                venv.close()
        warp[str(n)] = r
        log(f"bench warp: N={n}: {r['steps_per_s']:,.0f} env steps/s, reset {r['reset_ms_per_world']:.2f} ms/world")
        if n <= c_max:
            c = UltraSpineVectorEnv(n, "bend", max_episode_steps=None)
            try:
                rc = _rate(c, n, seconds, min_steps=5, warmup=2)
                rc["reset_ms_per_world"] = _reset_ms(c, n)
            finally:
                c.close()
            c_engine[str(n)] = rc
            log(f"bench warp: C engine N={n}: {rc['steps_per_s']:,.0f} env steps/s")
    return {"warp": warp, "c_engine": c_engine}


def bench_train(device: str, n_envs: int, n_steps: int = 32, batch_size: int | None = None) -> dict:
    """PPO's env steps per second on the warp backend and on the C engine (the same config otherwise)."""
    from ..training.config import load_train_config
    from ..training.trainer import build_model

    out = {"n_envs": n_envs, "n_steps": n_steps}
    batch = batch_size or max(64, n_envs * n_steps // 8)
    base = [("n_envs", n_envs), ("hyperparams.n_steps", n_steps), ("hyperparams.batch_size", batch)]
    n_c = min(n_envs, 256)  # the native vector env's bound
    c_batch = max(64, n_c * n_steps // 8)
    c_base = [("n_envs", n_c), ("hyperparams.n_steps", n_steps), ("hyperparams.batch_size", c_batch)]
    kinds = {
        "warp": [*base, ("vec_env", "warp"), ("device", device)],
        "c_engine": [*c_base, ("vec_env", "native"), ("device", "cpu")],
    }
    out["c_engine_n_envs"] = n_c
    for kind, overrides in kinds.items():
        n = n_envs if kind == "warp" else n_c
        cfg = load_train_config(TRAIN_CONFIG, overrides)
        model, venv = build_model(cfg, seed=0)
        try:
            chunk = n * n_steps
            model.learn(chunk, reset_num_timesteps=False)  # untimed: compiles, captures, fills the normaliser
            t0 = time.perf_counter()
            model.learn(2 * chunk, reset_num_timesteps=False)
            out[kind] = {"train_steps_per_s": 2 * chunk / (time.perf_counter() - t0)}
        finally:
            venv.close()
    return out


def compare_streams(n_envs: int = 8, steps: int = 520, seed: int = 7, device: str = "cpu", config=TRAIN_CONFIG) -> dict:
    """The two backends through the whole training wrapper stack, on the same actions: the training config's vector
    env (`training.vec.make_vec_env`: SB3VectorEnv, VecMonitor, its action mode) under SB3's VecNormalize, once
    on the C engine (vec_env native) and once on MuJoCo Warp (vec_env warp on `device`), seeded alike, stepped
    `steps` times with the same random actions (episodes end at their 250 steps: the stream crosses autoresets).

    Returns the largest differences of the raw observations, the raw rewards, the normalised observations and
    rewards, the number of episode ends that differ, and of VecNormalize's running statistics at the end."""
    import dataclasses

    from stable_baselines3.common.vec_env import VecNormalize

    from ..training.config import load_train_config
    from ..training.vec import make_vec_env

    cfg = dataclasses.replace(load_train_config(config), device=device)
    gamma = cfg.hyperparams.get("gamma", 0.99)
    norm = {k: VecNormalize(make_vec_env(cfg, n_envs, seed=seed, kind=k), gamma=gamma) for k in ("native", "warp")}
    for v in norm.values():
        v.reset()
    worst = dict.fromkeys(("raw_obs", "raw_reward", "obs", "reward"), 0.0)
    worst["raw_obs"] = float(np.abs(norm["native"].get_original_obs() - norm["warp"].get_original_obs()).max())
    ends_differ = ends = 0
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        a = rng.uniform(-1, 1, (n_envs, 4)).astype(np.float32)
        (o_c, r_c, d_c, _), (o_w, r_w, d_w, _) = (norm[k].step(a) for k in ("native", "warp"))
        c, w = norm["native"], norm["warp"]
        pairs = {
            "raw_obs": (c.get_original_obs(), w.get_original_obs()),
            "raw_reward": (c.get_original_reward(), w.get_original_reward()),
            "obs": (o_c, o_w),
            "reward": (r_c, r_w),
        }
        for k, (x, y) in pairs.items():
            worst[k] = max(worst[k], float(np.abs(x - y).max()))
        ends_differ += int((d_c != d_w).sum())
        ends += int(d_c.sum())
    c, w = norm["native"], norm["warp"]
    out = {"n_envs": n_envs, "steps": steps, "episode_ends": ends, "episode_ends_that_differ": ends_differ}
    out.update({f"max_diff_{k}": v for k, v in worst.items()})
    out["max_diff_obs_rms_mean"] = float(np.abs(c.obs_rms.mean - w.obs_rms.mean).max())
    out["max_diff_obs_rms_var"] = float(np.abs(c.obs_rms.var - w.obs_rms.var).max())
    out["ret_rms_var"] = [float(c.ret_rms.var), float(w.ret_rms.var)]
    for v in norm.values():
        v.close()
    return out


def run(
    seconds: float = 2.0,
    device: str = "cpu",
    sizes: Sequence[int] | None = None,
    train_envs: int | None = None,
    c_max: int = C_MAX,
    log=print,
) -> dict:
    """All figures of the section (module docstring)."""
    import torch

    kind = "cuda" if device.startswith("cuda") else "cpu"
    if kind == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {device}: torch sees no CUDA device here; use --device cpu")
    sizes = tuple(sizes or SIZES[kind])
    out: dict = {"device": device, "sizes": list(sizes), "env_id": ENV_ID}
    if kind == "cuda":
        out["gpu"] = torch.cuda.get_device_name(torch.device(device))
    out.update(bench_env(device, sizes, seconds, c_max, log))
    built = [int(n) for n, r in out["warp"].items() if "error" not in r]
    n_train = train_envs or (max(n for n in built if n <= 4096) if built else 1)
    log(f"bench warp: PPO on N={n_train} ...")
    out["train"] = bench_train(device, n_train)
    return out


def summary_rows(results: dict) -> list[tuple[str, float | None]]:
    """(figure, value) rows for `run_all`'s table."""
    rows = []
    dev = results["device"]
    for n, r in results["warp"].items():
        if "error" in r:
            rows.append((f"warp env_steps_per_s [{dev}, N {n}]: {r['error'][:40]}", None))
            continue
        rows.append((f"warp env_steps_per_s [{dev}, N {n}]", r["steps_per_s"]))
        c = results["c_engine"].get(n)
        if c:
            rows.append((f"C engine env_steps_per_s [N {n}]", c["steps_per_s"]))
        rows.append((f"warp reset_ms_per_world [{dev}, N {n}]", r["reset_ms_per_world"]))
    t = results["train"]
    for kind in ("warp", "c_engine"):
        n = t["n_envs"] if kind == "warp" else t["c_engine_n_envs"]
        rows.append((f"PPO train_steps_per_s [{kind}, n_envs {n}]", t[kind]["train_steps_per_s"]))
    return rows
