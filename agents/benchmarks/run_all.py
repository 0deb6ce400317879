"""Run every benchmark and collect the figures: how close the environment runs to MuJoCo's own speed.

Sections (each a script of its own here, see their docstrings):
- env (bench_env.py): raw_mj_steps_per_s, env_steps_per_s, env_over_raw, reset_ms per env id;
- statics (bench_statics.py): ik_solves_per_s, forward_statics_ms;
- accuracy (bench_accuracy.py): every integrator x timestep against an RK4 reference, its cost and
  stability margin, and the setting chosen by them;
- vec (bench_vec.py): the native vector env for N spines and 1..cores threads over one env
  (native_vec_speedup), MuJoCo alone and SubprocVecEnv beside it;
- train (bench_train.py): train_steps_per_s of the PPO and SAC configs, native against SubprocVecEnv;
- warp (bench_warp.py, only when named, with the warp extra): the vector env's MuJoCo Warp backend on
  --device against N (--sizes), the C engine's figure beside it, the resets' host cost, PPO on both.

The single-core figures are measured on one pinned CPU, each against its baseline, interleaved, on
two clocks: `cpu` (the benchmark thread's CPU time: what the code costs) and `wall` (elapsed time,
which on a shared machine also counts other processes' turns). The targets are judged on `cpu`, and
vec_speedup and the training figures on `wall`, the only clock that covers worker processes.

Run: `ultra-spine bench [--seconds S] [--json FILE] [--only env,statics,vec,train] [--smoke]`
     `ultra-spine bench --only warp --device cuda|cpu [--sizes 1,64,1024]`
(also python -m ultra_spine_agents.benchmarks.run_all, same options).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ._common import load_average, machine

SECTIONS = ("env", "statics", "accuracy", "vec", "train")
#: Sections run only when named in --only: `before` (the env against another checkout, --before PATH) and `warp`
#: (the MuJoCo Warp backend, --device, --sizes; the warp extra).
OPTIONAL_SECTIONS = ("before", "warp")
#: Tiny training runs for --smoke (a check that everything runs, not a measurement).
SMOKE_TRAIN = {
    "overrides": {
        "sac": [
            ("hyperparams.learning_starts", 20),
            ("hyperparams.batch_size", 16),
            ("hyperparams.buffer_size", 1000),
            ("policy_kwargs.net_arch", [16, 16]),
        ],
        "ppo": [
            ("hyperparams.n_steps", 32),
            ("hyperparams.batch_size", 32),
            ("hyperparams.n_epochs", 1),
            ("policy_kwargs.net_arch", [16, 16]),
        ],
    },
    "sac_chunk": 20,
}
#: A tiny accuracy study for --smoke.
SMOKE_ACCURACY = {
    "cable_models": ("routed",),
    "timesteps": (0.004, 0.01),
    "scenarios": ("bang_hold",),
    "episode_s": 0.1,
    "reference_dt": 0.001,
}
ENV_IDS = ("UltraSpine/Bend-v3", "UltraSpine/BendTwist-v3")


def run(
    seconds: float = 2.0,
    only: Sequence[str] | None = None,
    smoke: bool = False,
    cpu: int | None = None,
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    before: str | None = None,
    now: str | None = None,
    now_kwargs: dict | None = None,
    device: str = "cpu",
    sizes: Sequence[int] | None = None,
) -> dict:
    """All figures (or the sections in `only`), with the machine and the command that produced them."""
    only = tuple(only or SECTIONS)
    unknown = set(only) - set(SECTIONS) - set(OPTIONAL_SECTIONS)
    if unknown:
        raise ValueError(
            f"unknown benchmark section(s) {sorted(unknown)}; expected some of {list(SECTIONS + OPTIONAL_SECTIONS)}"
        )
    if "before" in only and not before:
        raise ValueError("section 'before' needs --before PATH (a checkout of an earlier commit: git worktree add)")
    log = log or (lambda msg: None)
    out: dict = {
        "command": command,
        "seconds": seconds,
        "smoke": smoke,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": machine(),
    }
    t0 = time.perf_counter()
    for section in SECTIONS + OPTIONAL_SECTIONS:
        if section not in only:
            continue
        log(f"bench: {section} ...")
        t = time.perf_counter()
        if section == "env":
            from . import bench_env

            out["env"] = bench_env.run(seconds, cpu=cpu)
        elif section == "statics":
            from . import bench_statics

            out["statics"] = bench_statics.run(seconds, cpu=cpu)
        elif section == "accuracy":
            from . import bench_accuracy

            out["accuracy"] = bench_accuracy.run(seconds, cpu=cpu, log=log, **(SMOKE_ACCURACY if smoke else {}))
        elif section == "before":
            from . import bench_before

            out["before"] = bench_before.run(before, seconds, cpu=cpu, now=now, now_kwargs=now_kwargs)
        elif section == "warp":
            from . import bench_warp

            out["warp"] = bench_warp.run(seconds, device=device, sizes=sizes, log=log)
        elif section == "vec":
            from . import bench_vec

            out["vec"] = bench_vec.run(seconds, sizes=(1, 4, 32) if smoke else bench_vec.SIZES)
        else:
            from . import bench_train

            kwargs = {"overrides": SMOKE_TRAIN["overrides"], "sac_chunk": SMOKE_TRAIN["sac_chunk"]} if smoke else {}
            out["train"] = bench_train.run(seconds, **kwargs)
        log(f"bench: {section} done in {time.perf_counter() - t:.1f} s")
    out["elapsed_s"] = time.perf_counter() - t0
    out["load_average_end"] = load_average()
    out["summary"] = summary(out)
    return out


def summary(results: dict) -> list[dict]:
    """The issue's figures as rows: name, cpu and wall values, target and whether it is met."""
    rows: list[dict] = []

    def row(name: str, cpu=None, wall=None, target: str | None = None, met: bool | None = None) -> None:
        rows.append({"figure": name, "cpu": cpu, "wall": wall, "target": target, "met": met})

    for env_id, f in results.get("env", {}).items():
        short = env_id.split("/")[-1]
        row(f"raw_mj_steps_per_s [{short}]", f["raw_mj_steps_per_s"]["cpu"], f["raw_mj_steps_per_s"]["wall"])
        row(f"env_steps_per_s [{short}]", f["env_steps_per_s"]["cpu"], f["env_steps_per_s"]["wall"])
        ratio = f["env_over_raw"]
        row(f"env_over_raw [{short}]", ratio["cpu"], ratio["wall"])
        share = f["env_over_physics"]
        row(f"env_over_physics [{short}]", share["cpu"], share["wall"])
        if "speedup_over_old_default" in f:
            up = f["speedup_over_old_default"]
            row(f"speedup_over_old_default [{short}]", up["cpu"], up["wall"], ">= 3", up["cpu"] >= 3)
        for kind in ("neutral", "ik"):
            r = f["reset_ms"][kind]
            mean, target = r["cpu"]["mean"], f["reset_target_ms"]  # None: a tracking id's
            if target is None:
                row(f"reset_ms mean [{short}, {kind}]", mean, r["wall"]["mean"])
            else:
                row(f"reset_ms mean [{short}, {kind}]", mean, r["wall"]["mean"], f"<= {target:g}", mean <= target)
            row(f"reset_ms p95 [{short}, {kind}]", r["cpu"]["p95"], r["wall"]["p95"])
    acc = results.get("accuracy", {})
    for cm in ("routed", "segmented"):
        if cm not in acc:
            continue
        best = acc[cm]["chosen"]
        name = f"accuracy [{cm}]: " + (f"{best['integrator']} {best['timestep_s'] * 1e3:g} ms" if best else "none")
        if best:
            ok = best["position_mm"] <= 0.5 and best["orientation_mrad"] <= 2.5 and best["margin"] >= 2.5
            row(f"{name}, deviation [mm]", best["position_mm"], None, "<= 0.5", ok)
            row(f"{name}, deviation [mrad]", best["orientation_mrad"], None, "<= 2.5", ok)
            row(f"{name}, stability margin", best["margin"], None, ">= 2.5", best["margin"] >= 2.5)
            row(f"{name}, cost per 20 ms [us]", best["cost_us"], None)
    for cm, f in results.get("statics", {}).items():
        ik = f["ik_solves_per_s"]
        row(f"ik_solves_per_s [{cm}]", ik["cpu"], ik["wall"], ">= 2000", ik["cpu"] >= 2000)
        for kind, ms in f["forward_statics_ms"].items():
            row(f"forward_statics_ms [{cm}, {kind}]", ms["cpu"], ms["wall"])
    if "vec" in results:
        v = results["vec"]
        head = v["headline"]
        s = v["native_vec_speedup"]
        cap = v["parallel_capacity"]
        row(f"native_vec_speedup [N x threads = {head}]", None, s, ">= 1.7", s >= 1.7)
        row("parallel_capacity [2 processes, no IPC]", None, cap)
        row("native_over_capacity", None, v["native_over_capacity"], ">= 0.9", v["native_over_capacity"] >= 0.9)
        row(f"native_over_raw [{head}]", None, v["native_over_raw"])
        row("rollout_over_threads [no cable law]", None, v["rollout_over_threads"])
        row(f"vec_speedup [SubprocVecEnv, {v['subproc_workers']} workers]", None, v["vec_speedup"])
    if "before" in results:
        b = results["before"]
        env, vec = b["env"], b["vector"]
        row("one env [before, best block]", env["before"]["best_cpu_rate"], env["before"]["best_wall_rate"])
        row("one env [now, best block]", env["now"]["best_cpu_rate"], env["now"]["best_wall_rate"])
        x = env["ratio"]
        row("one env: now over before (best blocks)", x["cpu"], x["wall"], ">= 1.0", x["cpu"] >= 1.0)
        row(
            f"vector env [N {vec['num_envs']}]: now over before (best blocks)",
            None,
            vec["ratio"]["wall"],
            ">= 1.0",
            vec["ratio"]["wall"] >= 1.0,
        )
    if "warp" in results:
        from .bench_warp import summary_rows

        for name, value in summary_rows(results["warp"]):
            row(name, None, value)
    for algo, f in results.get("train", {}).items():
        for kind, rate in f["train_steps_per_s_by_vec_env"].items():
            row(f"train_steps_per_s [{algo}, {kind}, n_envs {f['n_envs']}]", None, rate)
        if "native_over_subproc" in f:
            x = f["native_over_subproc"]
            row(f"train native_over_subproc [{algo}]", None, x, ">= 2", x >= 2)
        row(f"train_over_env [{algo}]", None, f["train_over_env"])
        if "sbx_over_sb3" in f:
            x = f["sbx_over_sb3"]
            row(f"train sbx_over_sb3 [{algo}, update on all CPUs]", None, x, "> 1 (pays)", x > 1)
            row(f"train sbx_over_sb3 [{algo}, SB3 on the config's threads]", None, f["sbx_over_sb3_config_threads"])
    return rows


def _fmt(x) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"
    return str(x)


def table(results: dict) -> str:
    """The summary as a Markdown table."""
    lines = ["| figure | cpu | wall | target | met |", "|---|---:|---:|---|---|"]
    for r in results["summary"]:
        met = "" if r["met"] is None else ("yes" if r["met"] else "**no**")
        lines.append(f"| {r['figure']} | {_fmt(r['cpu'])} | {_fmt(r['wall'])} | {r['target'] or ''} | {met} |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the runner (shared with `ultra-spine bench`)."""
    parser.add_argument("--seconds", type=float, default=2.0, help="time budget per measured figure [s] (default: 2)")
    parser.add_argument("--json", metavar="FILE", default=None, help="write every figure as JSON (- for stdout)")
    parser.add_argument(
        "--only", default=None, help=f"comma-separated sections to run (default: all of {','.join(SECTIONS)})"
    )
    parser.add_argument("--cpu", type=int, default=None, help="the CPU to pin the single-core figures to")
    parser.add_argument("--plot", metavar="FILE.png", default=None, help="plot the vec section's steps/s against N")
    parser.add_argument(
        "--smoke", action="store_true", help="tiny training configs: checks that everything runs (figures meaningless)"
    )
    parser.add_argument(
        "--before", metavar="PATH", default=None, help="section before: a checkout of the commit to compare against"
    )
    parser.add_argument(
        "--device",
        default=None,
        help="section warp: the device of the MuJoCo Warp backend (cpu, cuda, cuda:1; default cpu)",
    )
    parser.add_argument(
        "--sizes",
        default=None,
        help="section warp: comma-separated N to measure (default: 1,4,16,64,256 on cpu; 1 .. 65536 on cuda)",
    )
    parser.add_argument(
        "--now",
        metavar="PATH",
        default=None,
        help="section before: a checkout for the current side (default: this one)",
    )
    parser.add_argument(
        "--now-env-kwargs",
        metavar="JSON",
        default=None,
        help='section before: env kwargs laid over the current side\'s, e.g. \'{"faults": "lab"}\' (the cost of a '
        "feature against the earlier envs without it)",
    )


def main_args(args: argparse.Namespace, command: str) -> int:
    """Run with parsed options; prints the table, writes --json."""
    if args.seconds <= 0:
        print(f"{command.split()[0]}: --seconds must be positive, got {args.seconds}", file=sys.stderr)
        raise SystemExit(2)  # bad input, as every subcommand (ultra_spine_agents.cli.exits)
    only = None if args.only is None else [s.strip() for s in args.only.split(",") if s.strip()]
    try:
        sizes = None if args.sizes is None else [int(x) for x in args.sizes.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"{command.split()[0]}: --sizes takes whole numbers (1,64,1024), got {args.sizes!r}") from None
    if sizes is not None and (not sizes or min(sizes) < 1):
        raise SystemExit(f"{command.split()[0]}: --sizes takes positive whole numbers, got {args.sizes!r}")
    now_kwargs = None
    if getattr(args, "now_env_kwargs", None):
        name = command.split()[0]
        try:
            now_kwargs = json.loads(args.now_env_kwargs)
        except json.JSONDecodeError:
            now_kwargs = None  # not JSON: refused below with the rest
        if not isinstance(now_kwargs, dict):
            print(f"{name}: --now-env-kwargs must be a JSON object, got {args.now_env_kwargs!r}", file=sys.stderr)
            raise SystemExit(2)
    try:
        results = run(
            args.seconds,
            only,
            args.smoke,
            args.cpu,
            command,
            log=lambda m: print(m, file=sys.stderr),
            before=args.before,
            now=args.now,
            now_kwargs=now_kwargs,
            device=args.device or "cpu",
            sizes=sizes,
        )
    except ValueError as err:
        print(f"{command.split()[0]}: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    if args.plot and "vec" in results:
        from .bench_vec import plot

        plot(results["vec"], args.plot)
        print(f"plot written to {args.plot}", file=sys.stderr)
    if args.json == "-":
        print(json.dumps(results, indent=2))
    else:
        print(table(results))
        m = results["machine"]
        print(f"\n{m['cpu']}, {m['nproc']} CPUs, load average {m['load_average']} -> {results['load_average_end']}")
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2))
            print(f"figures written to {args.json}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    argv = sys.argv[1:] if argv is None else list(argv)
    return main_args(args, shlex.join(["python", "-m", "ultra_spine_agents.benchmarks.run_all", *argv]))


if __name__ == "__main__":
    sys.exit(main())
