"""Shared pieces of the benchmarks: clocks, one-core pinning, interleaved timing, machine facts.

Every figure is timed against its baseline in the same process, interleaved block by block, so a
change of the machine's load during the run shifts both sides alike. Two clocks run side by side:
`cpu` (this thread's CPU time: what the code costs, whatever else the machine runs) and `wall`
(elapsed time, which also counts the time other processes get the core). On an idle machine they
agree; on a shared one the ratios of either agree much better than their absolute values.
"""

from __future__ import annotations

import contextlib
import os
import platform
import sys
import time
from collections.abc import Callable, Iterator

import numpy as np

from ultra_spine_env.vector import usable_cpus

CLOCKS = {"cpu": time.thread_time, "wall": time.perf_counter}


@contextlib.contextmanager
def one_core(cpu: int | None = None) -> Iterator[int | None]:
    """Pin this process to one CPU (default: the lowest it may run on) for the block; restores after.

    Does nothing where affinity is not supported. Yields the CPU used (or None).
    """
    if not hasattr(os, "sched_setaffinity"):
        yield None
        return
    before = os.sched_getaffinity(0)
    chosen = min(before) if cpu is None else cpu
    os.sched_setaffinity(0, {chosen})
    try:
        yield chosen
    finally:
        os.sched_setaffinity(0, before)


def interleave(fns: dict[str, Callable[[], object]], seconds: float, min_rounds: int = 3) -> dict[str, dict]:
    """Run each of `fns` (a block of work) in turn, in a shuffled order each round, until `seconds`
    [s] have passed (at least `min_rounds` rounds).

    A block returns how many units of work it did, or (units, {"cpu": s, "wall": s}) with time spent
    inside it that is not to be counted (an env reset between episodes, say).
    Returns, per name: units and time on both clocks, the rate per clock (units / s) and the best block's rate
    per clock (`best_<clock>_rate`: the block least disturbed by whatever else ran; two copies of one commit
    compare at 0.99-1.00 so, where a median of single runs swung 0.93-1.05 here).
    """
    rng = np.random.default_rng(0)
    names = list(fns)
    out = {k: {"units": 0, "cpu": 0.0, "wall": 0.0, "best_cpu_rate": 0.0, "best_wall_rate": 0.0} for k in names}
    start, rounds = time.perf_counter(), 0
    while rounds < min_rounds or time.perf_counter() - start < seconds:
        for k in rng.permutation(names):
            c0, w0 = time.thread_time(), time.perf_counter()
            units = fns[k]()
            w1, c1 = time.perf_counter(), time.thread_time()
            excluded = {"cpu": 0.0, "wall": 0.0}
            if isinstance(units, tuple):
                units, excluded = units
            r = out[k]
            r["units"] += units
            cpu, wall = c1 - c0 - excluded["cpu"], w1 - w0 - excluded["wall"]
            r["cpu"] += cpu
            r["wall"] += wall
            for clock, t in (("cpu", cpu), ("wall", wall)):
                if t > 0:
                    r[f"best_{clock}_rate"] = max(r[f"best_{clock}_rate"], units / t)
        rounds += 1
    for r in out.values():
        for clock in CLOCKS:
            r[f"{clock}_rate"] = r["units"] / r[clock] if r[clock] > 0 else float("nan")
    return out


def summary_ms(samples_s: list[float] | np.ndarray) -> dict:
    """Mean and 95th percentile [ms] of durations in seconds."""
    x = np.asarray(samples_s, dtype=float) * 1e3
    return {"mean": float(x.mean()), "p95": float(np.percentile(x, 95)), "n": int(x.size)}


def limit_threads() -> None:
    """One thread for torch and the BLAS libraries (the single-core figures)."""
    with contextlib.suppress(ImportError):
        import torch

        torch.set_num_threads(1)
    with contextlib.suppress(ImportError):
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)


def machine() -> dict:
    """The facts a reader needs to compare figures: CPU, core count, load, versions."""
    import mujoco

    cpu = platform.processor() or platform.machine()
    info: dict = {}
    with contextlib.suppress(OSError), open("/proc/cpuinfo", encoding="utf-8") as fh:
        for line in fh:
            key, _, value = line.partition(":")
            key, value = key.strip(), value.strip()
            if key == "model name" and "cpu" not in info:
                info["cpu"] = cpu = value
            elif key == "cpu MHz" and "cpu_mhz" not in info:
                info["cpu_mhz"] = float(value)
            elif key == "flags" and "virtualized" not in info:
                info["virtualized"] = "hypervisor" in value.split()
    versions = {"python": platform.python_version(), "mujoco": mujoco.__version__, "numpy": np.__version__}
    for name, module in (("torch", "torch"), ("stable_baselines3", "stable_baselines3"), ("gymnasium", "gymnasium")):
        with contextlib.suppress(ImportError):
            versions[name] = __import__(module).__version__
    return {
        "cpu": cpu,
        "cpu_mhz": info.get("cpu_mhz"),
        "virtualized": info.get("virtualized"),
        "nproc": os.cpu_count(),
        "usable_cpus": usable_cpus(),
        "platform": platform.platform(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "versions": versions,
        "executable": sys.executable,
    }


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where unknown)."""
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def script_main(
    run: Callable[..., dict],
    doc: str | None,
    seconds_help: str = "time budget per measured figure [s]",
    env_id: bool = False,
) -> None:
    """The command line of a benchmark script: --seconds, --json (and --env-id); prints the figures."""
    import argparse
    import json
    from pathlib import Path

    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=2.0, help=seconds_help)
    if env_id:
        parser.add_argument("--env-id", default="UltraSpine/Bend-v3")
    parser.add_argument("--json", default=None, help="write the figures to this file")
    args = parser.parse_args()
    out = run(args.seconds, args.env_id) if env_id else run(args.seconds)
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
