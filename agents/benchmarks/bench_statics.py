"""Statics benchmark: exact inverse-statics solves per second and forward statics, on one core.

- ik_solves_per_s: `InverseStatics(cfg, cable_model, "exact").solve(theta_x, theta_y, psi)` at random
  poses of the pose family (|angles| <= 0.2 rad per gap), the geometry included; its baseline is the
  QP of the same poses alone (DAQP on the prepared data), interleaved: `qp_share` is the share of a
  solve spent in the QP solver.
- forward_statics_ms: the equilibrium of a pose's exact IK rest lengths found from the upright pose
  (`upright`), and the solve a reset does (`reset`: least-squares spindle angles of the `columns`
  layout, from the family pose; bending poses, |theta| <= 0.15 rad per gap, as in Bend-v3; routed
  cables, as in the envs). Its
  baseline, `simulate_to_rest_ms`, is MuJoCo simulating the same spine from upright until every
  vertebra is within 1e-6 m of the IK pose (measured only with a budget of 1 s or more: it takes
  about a second per pose).

Run: `python -m ultra_spine_agents.benchmarks.bench_statics [--seconds S] [--json FILE]`
"""

from __future__ import annotations

import time

import daqp
import numpy as np

from ultra_spine_env.actuation import Actuation, load_layout
from ultra_spine_env.config import load_spine_config
from ultra_spine_env.physics import SpinePhysics
from ultra_spine_env.statics import ForwardStatics, InverseStatics

from ._common import CLOCKS, interleave, limit_threads, one_core, script_main

CABLE_MODELS = ("routed", "segmented")  # routed: the envs' model; segmented: the paper's simulation
BLOCK = 40  # solves per timed block


def bench_ik(cable_model: str, seconds: float, n_poses: int = 512) -> dict:
    cfg = load_spine_config("paper")
    ik = InverseStatics(cfg, cable_model, "exact")
    poses = np.random.default_rng(0).uniform(-0.2, 0.2, size=(n_poses, 3))
    qps = [ik.build_qp(*ik.pose(*t)).daqp_args() for t in poses[:64]]
    state = {"i": 0, "j": 0}

    def ik_block() -> int:
        for _ in range(BLOCK):
            state["i"] = (state["i"] + 1) % n_poses
            ik.solve(*poses[state["i"]])
        return BLOCK

    def qp_block() -> int:
        for _ in range(BLOCK):
            state["j"] = (state["j"] + 1) % len(qps)
            daqp.solve(*qps[state["j"]])
        return BLOCK

    ik_block()
    r = interleave({"ik": ik_block, "qp": qp_block}, seconds)
    return {
        "ik_solves_per_s": {c: r["ik"][f"{c}_rate"] for c in CLOCKS},
        "qp_solves_per_s": {c: r["qp"][f"{c}_rate"] for c in CLOCKS},
        "qp_share": {c: r["ik"][f"{c}_rate"] / r["qp"][f"{c}_rate"] for c in CLOCKS},
    }


def bench_forward(cable_model: str, seconds: float, simulate: bool) -> dict:
    cfg = load_spine_config("paper")
    ik = InverseStatics(cfg, cable_model, "exact")
    fs = ForwardStatics(cfg, cable_model)
    poses = np.random.default_rng(1).uniform(-0.15, 0.15, size=(32, 3))
    poses[:, 2] = 0.0  # bending poses (Bend-v3's workspace): the columns layout cannot twist
    sols = [ik.solve(*t) for t in poses]
    act = Actuation(
        load_layout("columns"), ik.cable_names, cfg.n_vertebrae, cable_model, ik.solve(0, 0, 0).rest_lengths
    )
    fitted = [act.rest_lengths(act.fit_angles(sol.rest_lengths)) for sol in sols]
    state = {"i": 0, "j": 0}

    def upright_block() -> int:
        state["i"] = (state["i"] + 1) % len(sols)
        fs.solve(sols[state["i"]].rest_lengths)  # from upright
        return 1

    def reset_block() -> int:
        state["j"] = (state["j"] + 1) % len(sols)
        sol = sols[state["j"]]
        fs.solve(fitted[state["j"]], init=(sol.R, sol.p))
        return 1

    # The columns fit leaves the segmented spine without an equilibrium near the pose (with the old
    # finite-difference Newton as well): the reset figure is the envs' routed model only.
    blocks = {"upright": upright_block, "reset": reset_block} if cable_model == "routed" else {"upright": upright_block}
    r = interleave(blocks, seconds)
    out = {"forward_statics_ms": {k: {c: 1e3 / r[k][f"{c}_rate"] for c in CLOCKS} for k in blocks}}
    if simulate:
        physics = SpinePhysics.from_config(cfg, cable_model)
        sol = sols[0]
        c0, w0 = time.thread_time(), time.perf_counter()
        physics.reset()
        physics.set_rest_lengths(sol.rest_lengths)
        physics.set_vertebra_poses(*fs.neutral())
        steps = 0
        while steps < 200000 and np.max(np.abs(physics.vertebra_poses()[1] - sol.p)) >= 1e-6:
            physics.step(10)
            steps += 10
        elapsed = {"cpu": time.thread_time() - c0, "wall": time.perf_counter() - w0}
        c0, w0 = time.thread_time(), time.perf_counter()
        fs.solve(sol.rest_lengths)
        solve = {"cpu": time.thread_time() - c0, "wall": time.perf_counter() - w0}
        out["simulate_to_rest_ms"] = {c: 1e3 * elapsed[c] for c in CLOCKS}
        out["simulate_to_rest_steps"] = steps
        out["forward_over_simulate"] = {c: solve[c] / elapsed[c] for c in CLOCKS}
    return out


def run(seconds: float = 2.0, cable_models: tuple[str, ...] = CABLE_MODELS, cpu: int | None = None) -> dict:
    """Figures per cable model, measured on one core."""
    limit_threads()
    out = {}
    with one_core(cpu):
        for cm in cable_models:
            out[cm] = {**bench_ik(cm, seconds), **bench_forward(cm, seconds, simulate=seconds >= 1.0)}
    return out


def main() -> None:
    script_main(run, __doc__)


if __name__ == "__main__":
    main()
