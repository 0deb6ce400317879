"""Vectorised-env benchmark: the native vector env for N spines and 1..cores threads, one run.

Measured against each other, interleaved block by block on the wall clock (threads and worker
processes run beside this one, so only elapsed time means anything):
- single: `gym.make(id)` stepped in this process, env steps per second;
- raw: `mujoco.mj_step(model, data, n_substeps)` on the single env's model, one thread (MuJoCo alone,
  without the cable law);
- native N x T: `UltraSpineVectorEnv(N, threads=T)` for N in `SIZES` and T = 1..cores;
- subproc: SB3's `SubprocVecEnv` with 2 workers (the previous parallel path), and its baseline
  `parallel_capacity`: 2 processes stepping their own env with no message per step, over 1;
- threads vs rollout: the vector env's models stepped by MuJoCo calls on a thread pool against
  `mujoco.rollout` (a persistent pool of the same threads) for the same timesteps, both without the
  cable law, which rollout cannot run between timesteps (so the env uses the thread pool).

Figures: native_vec_speedup (N = 32, all cores, over single), native_over_capacity (that over
parallel_capacity), native_over_raw (env steps x substeps over the raw rate), vec_speedup (subproc).

Run: `ultra-spine bench --only vec [--seconds S] [--json FILE] [--plot FILE.png]`
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import gymnasium as gym
import mujoco
import numpy as np

import ultra_spine_env
from ultra_spine_env.vector import usable_cpus

from ._common import interleave, script_main

SIZES = (1, 2, 4, 8, 16, 32, 64)
BLOCK_ENV_STEPS = 256  # env steps per timed block, whatever N
HEADLINE_N = 32


def _make(env_id: str):
    def thunk():
        import ultra_spine_env  # noqa: F401  (registers the ids in a fresh worker)

        return gym.make(env_id)

    return thunk


def _stepper(conn, env_id: str) -> None:
    """A capacity probe: steps its own env `k` steps per request, replies when done."""
    env = _make(env_id)()
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (256, 4)).astype(np.float32)
    i = 0
    while True:
        k = conn.recv()
        if k is None:
            break
        for _ in range(k):
            i += 1
            _, _, terminated, truncated, _ = env.step(actions[i % 256])
            if terminated or truncated:
                env.reset()
        conn.send(k)
    conn.close()


def _vector_block(venv, n: int):
    actions = np.random.default_rng(n).uniform(-1, 1, (64, n, venv.n_spindles)).astype(np.float32)
    reps = max(1, BLOCK_ENV_STEPS // n)
    state = {"i": 0}

    def block() -> int:
        for _ in range(reps):
            state["i"] = (state["i"] + 1) % len(actions)
            venv.step(actions[state["i"]])
        return reps * n

    return block


def run(
    seconds: float = 2.0,
    env_id: str = "UltraSpine/Bend-v3",
    sizes: tuple[int, ...] = SIZES,
    threads: tuple[int, ...] | None = None,
    n_workers: int = 2,
) -> dict:
    """Every figure of the module docstring for `env_id`, its blocks interleaved for `seconds` [s]: the native
    vector env of each N in `sizes` on each thread count in `threads` (default 1..cores; none over N), and
    SB3's `SubprocVecEnv` and the capacity probes with `n_workers` processes."""
    cores = usable_cpus()
    threads = tuple(threads or range(1, cores + 1))
    config = ultra_spine_env.ENV_IDS[env_id]
    single = gym.make(env_id)
    single.reset(seed=0)
    n_sub = single.unwrapped.plant.n_substeps
    blocks = _single_blocks(single)
    vectors = _native_envs(config, sizes, threads)
    blocks.update({f"native_{n}x{t}": _vector_block(venv, n) for (n, t), venv in vectors.items()})
    # Threads against mujoco.rollout on the headline batch's models (no cable law in either).
    head = vectors.get((HEADLINE_N, max(threads))) or vectors[max(vectors)]
    pool, roll, no_law = _no_law_blocks(head, n_sub)
    blocks.update(no_law)
    # SubprocVecEnv and the machine's capacity for two processes.
    probes, subproc, parallel = _parallel_blocks(env_id, n_workers)
    blocks.update(parallel)
    try:
        for block in blocks.values():
            block()  # warm-up
        r = interleave(blocks, seconds)
    finally:
        for conn, proc in probes:
            conn.send(None)
            proc.join(timeout=10)
        subproc.close()
        pool.shutdown()
        roll.close()
        for venv in vectors.values():
            venv.close()
        single.close()
    return _figures({k: v["wall_rate"] for k, v in r.items()}, vectors, threads, env_id, cores, n_sub, n_workers)


def _single_blocks(single) -> dict:
    """The blocks of the single env `single` (`BLOCK_ENV_STEPS` env steps) and of MuJoCo alone on its model
    (a quarter as many env steps' substeps, one thread, no cable law)."""
    u = single.unwrapped
    m = u.physics.model
    n_sub = u.plant.n_substeps
    raw = mujoco.MjData(m)
    mujoco.mj_copyData(raw, m, u.physics.data)
    a1 = np.random.default_rng(0).uniform(-1, 1, (BLOCK_ENV_STEPS, u.plant.n_spindles)).astype(np.float32)

    def single_block() -> int:
        for a in a1:
            _, _, terminated, truncated, _ = single.step(a)
            if terminated or truncated:
                single.reset()
        return len(a1)

    def raw_block() -> int:
        for _ in range(BLOCK_ENV_STEPS // 4):
            mujoco.mj_step(m, raw, n_sub)
        return (BLOCK_ENV_STEPS // 4) * n_sub

    return {"single": single_block, "raw": raw_block}


def _native_envs(config, sizes: tuple[int, ...], threads: tuple[int, ...]) -> dict:
    """The native vector envs of `config`, reset, keyed by (N, threads) for N in `sizes` and each thread count
    in `threads` up to N."""
    from ultra_spine_env.vector import UltraSpineVectorEnv

    vectors = {}
    for n in sizes:
        for t in threads:
            if t > n:
                continue
            venv = UltraSpineVectorEnv(n, config, threads=t)
            venv.reset(seed=0)
            vectors[n, t] = venv
    return vectors


def _no_law_blocks(head, n_sub: int) -> tuple[ThreadPoolExecutor, object, dict]:
    """One timestep (`n_sub` substeps) of every model of the vector env `head` from its current state, by MuJoCo
    calls on a thread pool and by `mujoco.rollout`, neither with the cable law. Returns (the pool, the
    rollout, the blocks), the first two to close after the timing."""
    from mujoco import rollout

    models = [b.model for b in head.batches]
    datas = [b.data for b in head.batches]
    pool = ThreadPoolExecutor(len(models))
    state0 = [np.empty(mujoco.mj_stateSize(mm, mujoco.mjtState.mjSTATE_FULLPHYSICS)) for mm in models]
    for mm, dd, s in zip(models, datas, state0):
        mujoco.mj_getState(mm, dd, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    roll = rollout.Rollout(nthread=len(models)) if len(models) > 1 else rollout.Rollout(nthread=0)
    roll_datas = [mujoco.MjData(mm) for mm in models]
    spines = sum(len(b) for b in head.batches)

    def threads_block() -> int:
        def one(k: int) -> None:
            mujoco.mj_setState(models[k], roll_datas[k], state0[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_step(models[k], roll_datas[k], n_sub)

        list(pool.map(one, range(len(models))))
        return spines

    def rollout_block() -> int:
        roll.rollout(models, roll_datas, np.stack(state0), nstep=n_sub)
        return spines

    return pool, roll, {"threads_no_law": threads_block, "rollout_no_law": rollout_block}


def _parallel_blocks(env_id: str, n_workers: int) -> tuple[list, object, dict]:
    """SB3's `SubprocVecEnv` with `n_workers` forked workers, and `n_workers` capacity probes (`_stepper`)
    stepped one alone and all together. Returns (the probes' (pipe, process), the SubprocVecEnv, the blocks),
    the first two to stop after the timing."""
    import multiprocessing as mp

    from stable_baselines3.common.vec_env import SubprocVecEnv

    ctx = mp.get_context("fork")
    probes = []
    for _ in range(n_workers):
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_stepper, args=(child, env_id), daemon=True)
        proc.start()
        probes.append((parent, proc))
    subproc = SubprocVecEnv([_make(env_id) for _ in range(n_workers)], start_method="fork")
    subproc.seed(0)
    subproc.reset()
    an = np.random.default_rng(1).uniform(-1, 1, (BLOCK_ENV_STEPS // n_workers, n_workers, 4)).astype(np.float32)

    def subproc_block() -> int:
        for a in an:
            subproc.step(a)
        return len(an) * n_workers

    def probe(k: int):
        def block() -> int:
            for conn, _ in probes[:k]:
                conn.send(BLOCK_ENV_STEPS)
            return sum(conn.recv() for conn, _ in probes[:k])

        return block

    return probes, subproc, {"subproc": subproc_block, "one_process": probe(1), "processes": probe(n_workers)}


def _figures(
    rate: dict[str, float],
    vectors: dict,
    threads: tuple[int, ...],
    env_id: str,
    cores: int,
    n_sub: int,
    n_workers: int,
) -> dict:
    """The figures of the blocks' wall-clock `rate` (units per second, by block name) against each other."""
    one = rate["single"]
    capacity = rate["processes"] / rate["one_process"]
    native = {f"{n}x{t}": rate[f"native_{n}x{t}"] for n, t in vectors}
    head_key = f"{HEADLINE_N}x{max(threads)}" if (HEADLINE_N, max(threads)) in vectors else max(native)
    speedup = native[head_key] / one
    return {
        "env_id": env_id,
        "cores": cores,
        "n_substeps": n_sub,
        "single_env_steps_per_s": one,
        "raw_mj_steps_per_s": rate["raw"],
        "native_env_steps_per_s": native,
        "native_speedup": {k: v / one for k, v in native.items()},
        "headline": head_key,
        "native_vec_speedup": speedup,
        "native_over_raw": native[head_key] * n_sub / rate["raw"],
        "parallel_capacity": capacity,
        "native_over_capacity": speedup / capacity,
        "threads_no_law_steps_per_s": rate["threads_no_law"],
        "rollout_no_law_steps_per_s": rate["rollout_no_law"],
        "rollout_over_threads": rate["rollout_no_law"] / rate["threads_no_law"],
        "subproc_workers": n_workers,
        "subproc_env_steps_per_s": rate["subproc"],
        "vec_speedup": rate["subproc"] / one,
    }


def plot(results: dict, path: str) -> None:
    """Env steps per second against N, one line per thread count, with the single env and SubprocVecEnv."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.2), dpi=130, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    by_threads: dict[int, list[tuple[int, float]]] = {}
    for key, v in results["native_env_steps_per_s"].items():
        n, t = map(int, key.split("x"))
        by_threads.setdefault(t, []).append((n, v))
    for t, pts in sorted(by_threads.items()):
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"native, {t} thread{'s' * (t > 1)}")
    ax.axhline(results["single_env_steps_per_s"], color="k", ls="--", lw=1, label="one single env")
    ax.axhline(
        results["subproc_env_steps_per_s"],
        color="tab:red",
        ls=":",
        lw=1,
        label=f"SubprocVecEnv, {results['subproc_workers']} workers",
    )
    ax.set_xscale("log", base=2)
    ax.set_xlabel("spines in the vector env (N)")
    ax.set_ylabel("env steps per second")
    ax.set_title(f"{results['env_id']}, {results['cores']} cores", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path)


def main() -> None:
    script_main(run, __doc__, "time budget [s]", env_id=True)


if __name__ == "__main__":
    main()
