"""The identification study: the acceptance figures of the robot on the bench, on N hidden robots
(`ultra-spine identify --study --robots 10 --seed S`).

Per robot r (drawn by the env's randomisation from reset seed S + r: gear ratio error 0.15, stiffness and
mass spreads 0.1 by default):

1. the excitation (`excite.excitation`, at most 30 s) on that robot (pinned: the env's `hardware=`), recorded with
   the lab preset's motion-capture noise (0.5 mm and 2 mrad per vertebra pose; one sample per control period, 50 Hz:
   half the preset's 100 Hz, so the holds average half its samples);
2. `fit.identify` on the log, timed;
3. drum ratio errors |G_id / G_true - 1|; the parameters reported as determined and whether their 95 %
   intervals hold the true value;
4. on 50 held-out spindle-angle sets (the nominal reachable angles of targets drawn from the Bend workspace),
   the equilibrium tip pose of the identified model and of the nominal one against the robot's (forward
   statics of each);
5. `ik_open_loop` on the identified hardware, on the nominal design and on the robot's true hardware (what a
   perfect identification would give it), and the oracle's reachability, on 10 held-out episodes of that robot
   (reset seeds 1000000 + 1000 r + i, the robot pinned).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import ultra_spine_env  # noqa: F401  (registers the ids)
from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.hardware_file import HardwareSpec, pinned_kwargs
from ultra_spine_env.rotations import log_map

from ..controllers.registry import make_baseline
from ..evaluation.episodes import run_episode
from .excite import excitation, run_excitation
from .fit import equilibrium_tip, identify
from .mocap import LAB_MOCAP, MocapNoise

#: The hidden robots' spread (the acceptance's).
STUDY_RANDOMIZATION = {"gear_ratio_error": 0.15, "stiffness_spread": 0.1, "mass_spread": 0.1}
#: Held-out evaluation episodes start here (`evaluation.paired.EVAL_SEED`).
EVAL_SEED = 1_000_000


@dataclass
class RobotResult:
    """One robot's figures (module docstring)."""

    robot_seed: int
    seconds: float
    recorded_s: float
    holds: int
    drum_errors: list[float]
    determined: dict[str, int]
    covered: dict[str, int]
    tip_identified: list[tuple[float, float]]  # [m, rad] per held-out angle set
    tip_nominal: list[tuple[float, float]]
    success_identified: list[bool]
    success_nominal: list[bool]
    oracle_reachable: list[bool]
    success_truth: list[bool] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        tip_i, tip_n = np.array(self.tip_identified), np.array(self.tip_nominal)
        return {
            "robot_seed": self.robot_seed,
            "identification_s": self.seconds,
            "recorded_s": self.recorded_s,
            "holds": self.holds,
            "drum_ratio_error": {"median": float(np.median(self.drum_errors)), "max": float(np.max(self.drum_errors))},
            "determined": self.determined,
            "covered": self.covered,
            "tip_error_identified": {
                "median_mm": float(np.nanmedian(tip_i[:, 0]) * 1e3),
                "median_mrad": float(np.nanmedian(tip_i[:, 1]) * 1e3),
            },
            "tip_error_nominal": {
                "median_mm": float(np.nanmedian(tip_n[:, 0]) * 1e3),
                "median_mrad": float(np.nanmedian(tip_n[:, 1]) * 1e3),
            },
            "ik_open_loop_identified": int(np.sum(self.success_identified)),
            "ik_open_loop_nominal": int(np.sum(self.success_nominal)),
            "ik_open_loop_true_model": int(np.sum(self.success_truth)),
            "oracle_reachable": int(np.sum(self.oracle_reachable)),
            "episodes": len(self.oracle_reachable),
            **self.extra,
        }


def _tip_errors(design, spec: HardwareSpec, truth: HardwareSpec, angle_sets: np.ndarray) -> list[tuple[float, float]]:
    out = []
    for phi in angle_sets:
        try:
            R_t, p_t = equilibrium_tip(design, truth, phi)
            R, p = equilibrium_tip(design, spec, phi)
        except ForwardStaticsError:
            out.append((math.nan, math.nan))
            continue
        out.append((float(np.linalg.norm(p - p_t)), float(np.linalg.norm(log_map(R @ R_t.T)))))
    return out


def study_robot(
    r: int,
    seed: int = 0,
    env_id: str = "UltraSpine/Bend-v3",
    randomization: dict | None = None,
    noise: MocapNoise = LAB_MOCAP,
    seconds: float = 30.0,
    episodes: int = 10,
    angle_sets: int = 50,
    log_dir: str | None = None,
) -> RobotResult:
    """The figures of robot r of a study of seed `seed` (module docstring)."""
    robot_seed = seed + r
    draw = gym.make(env_id, randomization=randomization or STUDY_RANDOMIZATION)
    draw.reset(seed=robot_seed)
    u = draw.unwrapped
    design = u.design
    truth = HardwareSpec.from_hardware(u.hardware, design, source=f"{env_id} hidden robot, reset seed {robot_seed}")
    draw.close()
    pinned = pinned_kwargs(truth, design)
    bench = gym.make(env_id, episode_duration=600.0, **pinned)  # the excitation ends it, not the episode's length
    plan = excitation(design, seconds)
    log, _ = run_excitation(bench, plan, noise, seed=robot_seed, noise_seed=10_000 + robot_seed)
    bench.close()
    if log_dir is not None:
        from pathlib import Path

        from .mocap import write_table

        write_table(log, Path(log_dir) / f"robot_{robot_seed}.csv")
    start = time.perf_counter()
    ident = identify(log, design, truth=truth)
    elapsed = time.perf_counter() - start
    drums = [abs((1.0 + p.estimate) / (1.0 + p.truth) - 1.0) for p in ident.parameters if p.kind == "gear"]
    determined: dict[str, int] = {}
    covered: dict[str, int] = {}
    for p in ident.parameters:
        if p.determined:
            determined[p.kind] = determined.get(p.kind, 0) + 1
            covered[p.kind] = covered.get(p.kind, 0) + int(abs(p.estimate - p.truth) <= p.half_width)
    rng = np.random.default_rng(robot_seed + 77_000)
    theta = 0.15
    sets = []
    while len(sets) < angle_sets:
        target = rng.uniform(-theta, theta, 2)
        try:
            sets.append(design.reachable_pose(np.array([target[0], target[1], 0.0]))[0])
        except ForwardStaticsError:
            continue
    sets = np.array(sets)
    tip_i = _tip_errors(design, ident.spec, truth, sets)
    tip_n = _tip_errors(design, HardwareSpec.nominal(design), truth, sets)
    env = gym.make(env_id, **pinned)  # the episodes: the env's own length
    ctrl_i = make_baseline("ik_open_loop", env, ident.spec)
    ctrl_n = make_baseline("ik_open_loop", env)
    ctrl_t = make_baseline("ik_open_loop", env, truth)
    ok_i, ok_n, ok_t, reach = [], [], [], []
    for i in range(episodes):
        s = EVAL_SEED + 1000 * r + i
        res_n = run_episode(env, ctrl_n, s)
        ok_n.append(bool(res_n.success))
        ok_i.append(bool(run_episode(env, ctrl_i, s).success))
        ok_t.append(bool(run_episode(env, ctrl_t, s).success))
        reach.append(bool(res_n.oracle.reachable))
    env.close()
    return RobotResult(
        robot_seed,
        elapsed,
        log.duration,
        len(ident.holds),
        drums,
        determined,
        covered,
        tip_i,
        tip_n,
        ok_i,
        ok_n,
        reach,
        ok_t,
        {"undetermined": ident.undetermined[:3], "chi2_scale": ident.chi2_scale},
    )


def run_study(
    robots: int = 10,
    seed: int = 0,
    env_id: str = "UltraSpine/Bend-v3",
    randomization: dict | None = None,
    noise: MocapNoise = LAB_MOCAP,
    seconds: float = 30.0,
    episodes: int = 10,
    progress: Callable[[RobotResult], None] | None = None,
    log_dir: str | None = None,
) -> dict[str, Any]:
    """The study over robots 0..robots-1 (module docstring): every robot's figures and the summary."""
    results = []
    for r in range(robots):
        res = study_robot(r, seed, env_id, randomization, noise, seconds, episodes, log_dir=log_dir)
        results.append(res)
        if progress is not None:
            progress(res)
    return summarize_study(results, env_id, seed, randomization or STUDY_RANDOMIZATION, noise, seconds)


def summarize_study(
    results: list[RobotResult], env_id: str, seed: int, randomization: dict, noise: MocapNoise, seconds: float
) -> dict[str, Any]:
    """The acceptance figures over the robots."""
    drums = np.concatenate([r.drum_errors for r in results])
    tip_i = np.concatenate([np.array(r.tip_identified) for r in results])
    tip_n = np.concatenate([np.array(r.tip_nominal) for r in results])
    det = sum(sum(r.determined.values()) for r in results)
    cov = sum(sum(r.covered.values()) for r in results)
    kinds = sorted({k for r in results for k in r.determined})
    reach = sum(sum(r.oracle_reachable) for r in results)
    ok_i = sum(sum(r.success_identified) for r in results)
    ok_n = sum(sum(r.success_nominal) for r in results)
    ok_t = sum(sum(r.success_truth) for r in results)
    episodes = sum(len(r.oracle_reachable) for r in results)
    return {
        "setup": {
            "env_id": env_id,
            "seed": seed,
            "robots": len(results),
            "randomization": randomization,
            "mocap_noise": {"position_m": noise.position, "rotation_rad": noise.rotation, "rate_Hz": noise.rate},
            "excitation_s": seconds,
        },
        "summary": {
            "drum_ratio_error_median": float(np.median(drums)),
            "drum_ratio_error_max": float(np.max(drums)),
            "tip_error_identified_median_mm": float(np.nanmedian(tip_i[:, 0]) * 1e3),
            "tip_error_identified_median_mrad": float(np.nanmedian(tip_i[:, 1]) * 1e3),
            "tip_error_nominal_median_mm": float(np.nanmedian(tip_n[:, 0]) * 1e3),
            "tip_error_nominal_median_mrad": float(np.nanmedian(tip_n[:, 1]) * 1e3),
            "determined": det,
            "determined_covered": cov,
            "coverage": cov / det if det else None,
            "coverage_by_kind": {
                k: {
                    "determined": sum(r.determined.get(k, 0) for r in results),
                    "covered": sum(r.covered.get(k, 0) for r in results),
                }
                for k in kinds
            },
            "identification_s_max": float(max(r.seconds for r in results)),
            "identification_s_median": float(np.median([r.seconds for r in results])),
            "episodes": episodes,
            "oracle_reachable": reach,
            "ik_open_loop_identified": ok_i,
            "ik_open_loop_nominal": ok_n,
            "ik_open_loop_true_model": ok_t,
            "identified_over_oracle": ok_i / reach if reach else None,
            "true_model_over_oracle": ok_t / reach if reach else None,
            "nominal_over_oracle": ok_n / reach if reach else None,
        },
        "robots": [r.to_dict() for r in results],
    }


def format_study(report: dict[str, Any]) -> str:
    """The study as a Markdown table per robot and the summary lines."""
    lines = [
        "| robot seed | fit [s] | holds | drum error median / max [%] | tip identified [mm, mrad] | tip nominal "
        "[mm, mrad] | determined (covered) | ik_open_loop identified / nominal / true model / oracle |",
        "|---:|---:|---:|---|---|---|---|---|",
    ]
    for r in report["robots"]:
        det = sum(r["determined"].values())
        cov = sum(r["covered"].values())
        lines.append(
            f"| {r['robot_seed']} | {r['identification_s']:.1f} | {r['holds']} | "
            f"{100 * r['drum_ratio_error']['median']:.2f} / {100 * r['drum_ratio_error']['max']:.2f} | "
            f"{r['tip_error_identified']['median_mm']:.2f}, {r['tip_error_identified']['median_mrad']:.2f} | "
            f"{r['tip_error_nominal']['median_mm']:.2f}, {r['tip_error_nominal']['median_mrad']:.2f} | "
            f"{det} ({cov}) | {r['ik_open_loop_identified']} / {r['ik_open_loop_nominal']} / "
            f"{r['ik_open_loop_true_model']} / {r['oracle_reachable']} of {r['episodes']} |"
        )
    s = report["summary"]
    lines += [
        "",
        f"drum ratio error: median {100 * s['drum_ratio_error_median']:.2f} % "
        f"(max {100 * s['drum_ratio_error_max']:.2f} %)",
        "equilibrium tip error on held-out angle sets (median): identified "
        f"{s['tip_error_identified_median_mm']:.3f} mm "
        f"{s['tip_error_identified_median_mrad']:.3f} mrad; nominal {s['tip_error_nominal_median_mm']:.2f} mm "
        f"{s['tip_error_nominal_median_mrad']:.2f} mrad",
        f"determined parameters whose 95 % interval holds the truth: {s['determined_covered']} of {s['determined']} "
        f"({100 * (s['coverage'] or 0):.1f} %) "
        + ", ".join(f"{k} {v['covered']}/{v['determined']}" for k, v in s["coverage_by_kind"].items()),
        f"ik_open_loop successes on {s['episodes']} held-out episodes: identified {s['ik_open_loop_identified']}, "
        f"nominal {s['ik_open_loop_nominal']}, the true hardware as its model {s['ik_open_loop_true_model']}, "
        f"oracle reachable {s['oracle_reachable']} (identified / oracle "
        f"{100 * (s['identified_over_oracle'] or 0):.0f} %, nominal / oracle "
        f"{100 * (s['nominal_over_oracle'] or 0):.0f} %)",
        f"identification time: median {s['identification_s_median']:.1f} s, max {s['identification_s_max']:.1f} s",
    ]
    return "\n".join(lines)
