"""The env against an earlier commit of itself, side by side in one process (`ultra-spine bench --only before`).

    git worktree add /tmp/before <commit>
    ultra-spine bench --only before --before /tmp/before [--now /tmp/after]

The earlier commit's `ultra_spine_env` is imported from that checkout under another name
(`ultra_spine_env_before`: its modules import each other relatively), so both versions run in this
process, interleaved block by block on both clocks (`_common.interleave`): one env (Bend, gear-ratio
error 0.15, one core) and the native vector env of 32 spines (on the CPUs this process may use). The
figures are the current version's rates over the earlier one's; above 1 is faster. `--now` takes the
"current" side from another checkout too (`ultra_spine_env_now`), to measure one change between two
commits, neither of them the installed one. `--now-env-kwargs` lays env kwargs over the current side's (e.g.
the lab preset's sensors, `{"faults": "lab", ...}`): the cost of a feature against the earlier envs without it.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from ._common import interleave, limit_threads, one_core

ALIAS = "ultra_spine_env_before"
NOW_ALIAS = "ultra_spine_env_now"
KWARGS = {"randomization": {"gear_ratio_error": 0.15}}
BLOCK_STEPS = 100  # env steps per timed block (an episode is reset outside the timing)
VECTOR_N = 32


def load_checkout(checkout: str | Path, alias: str = ALIAS):
    """The `ultra_spine_env` package of another checkout, imported as `alias`."""
    root = Path(checkout).resolve() / "ultra_spine_env"
    if not (root / "__init__.py").is_file():
        raise FileNotFoundError(f"{checkout} has no ultra_spine_env package (a checkout of this repository?)")
    if alias in sys.modules:
        loaded = Path(sys.modules[alias].__file__).resolve().parent
        if loaded != root:
            raise RuntimeError(f"{alias} is already loaded from {loaded}; one checkout per name and process")
        return sys.modules[alias]
    spec = importlib.util.spec_from_file_location(alias, root / "__init__.py", submodule_search_locations=[str(root)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[alias] = module
    spec.loader.exec_module(module)
    return module


def _env_block(env, actions: np.ndarray):
    """A block of one env's steps; its resets (an episode's end) are not counted."""
    state = {"k": 0}

    def block():
        excluded = {"cpu": 0.0, "wall": 0.0}
        for _ in range(BLOCK_STEPS):
            out = env.step(actions[state["k"] % len(actions)])
            state["k"] += 1
            if out[2] or out[3]:
                c0, w0 = time.thread_time(), time.perf_counter()
                env.reset()
                excluded["cpu"] += time.thread_time() - c0
                excluded["wall"] += time.perf_counter() - w0
        return BLOCK_STEPS, excluded

    return block


def _vector_block(venv, actions: np.ndarray):
    """A block of a vector env's steps (its autoresets included, as training sees them)."""
    state = {"k": 0}

    def block():
        for _ in range(BLOCK_STEPS):
            venv.step(actions[state["k"] % len(actions)])
            state["k"] += 1
        return BLOCK_STEPS * venv.num_envs

    return block


def _figures(r: dict, clocks: tuple[str, ...]) -> dict:
    """Both sides' rates per clock (all blocks, and the best block) and the ratios now / before: `ratio` of the best
    blocks (the figure the docs quote), `ratio_all` of all blocks."""
    out = {k: {f: v[f] for c in clocks for f in (f"{c}_rate", f"best_{c}_rate")} for k, v in r.items()}
    out["ratio"] = {c: r["now"][f"best_{c}_rate"] / r["before"][f"best_{c}_rate"] for c in clocks}
    out["ratio_all"] = {c: r["now"][f"{c}_rate"] / r["before"][f"{c}_rate"] for c in clocks}
    return out


def run(
    before: str | Path,
    seconds: float = 5.0,
    cpu: int | None = None,
    now: str | Path | None = None,
    now_kwargs: dict | None = None,
) -> dict:
    """Steps per second of one env and of the vector env (N = 32), this checkout (or `now`) and `before`, side by
    side; `now_kwargs`: env kwargs laid over the current side's (`KWARGS`)."""
    from ultra_spine_env.env_config import deep_merge
    from ultra_spine_env.vector import usable_cpus

    if now is None:
        from ultra_spine_env.env import UltraSpineEnv
        from ultra_spine_env.vector import UltraSpineVectorEnv
    else:
        load_checkout(now, NOW_ALIAS)
        UltraSpineEnv = importlib.import_module(f"{NOW_ALIAS}.env").UltraSpineEnv  # noqa: N806
        UltraSpineVectorEnv = importlib.import_module(f"{NOW_ALIAS}.vector").UltraSpineVectorEnv  # noqa: N806
    load_checkout(before)
    old_env = importlib.import_module(f"{ALIAS}.env")
    old_vector = importlib.import_module(f"{ALIAS}.vector")
    limit_threads()
    rng = np.random.default_rng(0)
    single = rng.uniform(-1, 1, (1000, 4)).astype(np.float32)
    batch = rng.uniform(-1, 1, (200, VECTOR_N, 4)).astype(np.float32)
    out: dict = {"before": str(before), "now": str(now) if now else "this checkout", "block_steps": BLOCK_STEPS}
    now_kw = deep_merge(KWARGS, dict(now_kwargs or {}))
    out["env_kwargs"] = {"now": now_kw, "before": KWARGS}
    with one_core(cpu):
        envs = {"now": UltraSpineEnv("bend", **now_kw), "before": old_env.UltraSpineEnv("bend", **KWARGS)}
        for e in envs.values():
            e.reset(seed=0)
        r = interleave({k: _env_block(e, single) for k, e in envs.items()}, seconds)
    out["env"] = _figures(r, ("cpu", "wall"))
    threads = min(usable_cpus(), VECTOR_N)
    venvs = {
        "now": UltraSpineVectorEnv(VECTOR_N, "bend", threads=threads, **now_kw),
        "before": old_vector.UltraSpineVectorEnv(VECTOR_N, "bend", threads=threads, **KWARGS),
    }
    for v in venvs.values():
        v.reset(seed=0)
    r = interleave({k: _vector_block(v, batch) for k, v in venvs.items()}, seconds)
    out["vector"] = _figures(r, ("wall",))
    out["vector"]["num_envs"], out["vector"]["threads"] = VECTOR_N, threads
    for v in venvs.values():
        v.close()
    return out
