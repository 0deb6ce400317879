"""`ultra-spine bench` runs every benchmark and reports every figure (no timing is asserted)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import scaled_timeout

import ultra_spine_env

REPO = Path(__file__).resolve().parent.parent
ENV_IDS = ("UltraSpine/Bend-v3", "UltraSpine/BendTwist-v3")


def _positive(x) -> bool:
    return isinstance(x, float) and math.isfinite(x) and x > 0


def test_bench_runs_everything_with_tiny_budgets(tmp_path):
    out = tmp_path / "bench.json"
    cmd = [sys.executable, "-m", "ultra_spine_agents.cli", "bench", "--seconds", "0.05", "--smoke", "--json", str(out)]
    cmd += ["--plot", str(tmp_path / "vec.png")]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=scaled_timeout(300))
    assert proc.returncode == 0, proc.stderr
    assert "| env_over_raw [Bend-v3] |" in proc.stdout  # the table
    res = json.loads(out.read_text())
    assert res["command"].startswith("ultra-spine bench --seconds 0.05")
    m = res["machine"]
    assert m["nproc"] >= 1 and m["cpu"] and {"python", "mujoco"} <= set(m["versions"])
    for env_id in ENV_IDS:
        f = res["env"][env_id]
        assert f["n_substeps"] == round(0.02 / f["timestep_s"]) and f["integrator"] in ("euler", "implicitfast")
        assert f["speedup_over_old_default"]["cpu"] > 0 and f["env_over_physics"]["cpu"] > 0
        assert f["reset_target_ms"] == 5.0  # the set-point ids'
        for clock in ("cpu", "wall"):
            assert _positive(f["raw_mj_steps_per_s"][clock]) and _positive(f["env_steps_per_s"][clock])
            expected = f["env_steps_per_s"][clock] * f["n_substeps"] / f["raw_mj_steps_per_s"][clock]
            assert math.isclose(f["env_over_raw"][clock], expected)
            for kind in ("neutral", "ik"):
                r = f["reset_ms"][kind][clock]
                assert _positive(r["mean"]) and r["p95"] >= 0 and r["n"] >= 5
    for cm in ("routed", "segmented"):
        s = res["statics"][cm]
        assert _positive(s["ik_solves_per_s"]["cpu"]) and _positive(s["forward_statics_ms"]["upright"]["cpu"])
    assert _positive(res["statics"]["routed"]["forward_statics_ms"]["reset"]["wall"])
    v = res["vec"]
    assert _positive(v["vec_speedup"]) and _positive(v["parallel_capacity"]) and v["subproc_workers"] == 2
    assert _positive(v["native_vec_speedup"]) and v["headline"] == f"32x{len(os.sched_getaffinity(0))}"
    assert math.isclose(v["native_over_capacity"], v["native_vec_speedup"] / v["parallel_capacity"])
    assert {"1x1", "4x1", "32x1"} <= set(v["native_env_steps_per_s"]) and _positive(v["rollout_over_threads"])
    assert (tmp_path / "vec.png").stat().st_size > 1000
    acc = res["accuracy"]["routed"]
    assert acc["chosen"] is None or acc["chosen"] in acc["settings"]
    for row in acc["settings"]:
        assert row["position_mm"] >= 0 and row["orientation_mrad"] >= 0 and _positive(row["cost_us"])
        assert math.isclose(row["margin"], row["stability_limit_s"] / row["timestep_s"])
    for algo in ("sac", "ppo"):
        t = res["train"][algo]
        assert t["algo"] == algo and _positive(t["train_steps_per_s"]) and t["timed_steps"] > 0
    assert _positive(res["train"]["ppo"]["native_over_subproc"])
    sac = res["train"]["sac"]  # SBX is in the test extra: its SAC ran beside SB3's
    rates = sac["train_steps_per_s_by_algo"]
    assert set(rates) == {"sac", "sac_torch_threads_0", "sbx_sac"} and rates["sac"] == sac["train_steps_per_s"]
    assert sac["sbx_over_sb3"] == rates["sbx_sac"] / rates["sac_torch_threads_0"]
    assert sac["sbx_over_sb3_config_threads"] == rates["sbx_sac"] / rates["sac"]
    names = {r["figure"] for r in res["summary"]}
    assert "train sbx_over_sb3 [sac, update on all CPUs]" in names
    for name in ("env_over_raw [Bend-v3]", "ik_solves_per_s [routed]", "native_over_capacity"):
        assert name in names
    assert all(r["met"] in (True, False) for r in res["summary"] if r["target"])


def test_bench_rejects_unknown_sections(capsys):
    from ultra_spine_agents.cli.main import main

    with pytest.raises(SystemExit) as exit_:
        main(["bench", "--only", "nonsense"])
    assert exit_.value.code == 2 and "nonsense" in capsys.readouterr().err


def test_bench_summary_gives_the_reset_target_to_set_point_ids_only():
    from ultra_spine_agents.benchmarks.bench_env import reset_target_ms
    from ultra_spine_agents.benchmarks.run_all import summary

    targets = {env_id: reset_target_ms(env_id) for env_id in ultra_spine_env.ENV_IDS}
    assert targets == {
        "UltraSpine/Bend-v3": 5.0,
        "UltraSpine/BendPrototype-v3": 5.0,
        "UltraSpine/BendTwist-v3": 5.0,
        "UltraSpine/Track-v3": None,
        "UltraSpine/TrackTwist-v3": None,
    }

    def env_figures(reset_ms: float, target: float | None) -> dict:
        one = {"cpu": 1.0, "wall": 1.0}
        resets = {kind: {c: {"mean": reset_ms, "p95": reset_ms} for c in ("cpu", "wall")} for kind in ("neutral", "ik")}
        return {
            "raw_mj_steps_per_s": one,
            "env_steps_per_s": one,
            "env_over_raw": one,
            "env_over_physics": one,
            "reset_ms": resets,
            "reset_target_ms": target,
        }

    figures = {"UltraSpine/Bend-v3": env_figures(2.0, 5.0), "UltraSpine/Track-v3": env_figures(60.0, None)}
    rows = summary({"env": figures})
    by_name = {r["figure"]: r for r in rows}
    assert by_name["reset_ms mean [Bend-v3, ik]"]["target"] == "<= 5" and by_name["reset_ms mean [Bend-v3, ik]"]["met"]
    track = by_name["reset_ms mean [Track-v3, ik]"]
    assert track["cpu"] == 60.0 and track["target"] is None and track["met"] is None


def test_the_before_section_compares_a_checkout_and_lays_env_kwargs_over_the_current_side():
    """This checkout against itself (imported again under another name), the current side with the lab preset's
    sensors: both sides run and are reported with the env kwargs each ran on."""
    from ultra_spine_agents.benchmarks import bench_before

    sensors = {"faults": "lab", "eyelet_friction": 0.0}
    r = bench_before.run(REPO, seconds=0.05, now_kwargs=sensors)
    assert r["env_kwargs"]["now"] == {**bench_before.KWARGS, **sensors}
    assert r["env_kwargs"]["before"] == bench_before.KWARGS
    for side in ("now", "before"):
        assert _positive(r["env"][side]["best_cpu_rate"]) and _positive(r["vector"][side]["best_wall_rate"])
    assert _positive(r["env"]["ratio"]["cpu"]) and _positive(r["vector"]["ratio"]["wall"])
    assert r["vector"]["num_envs"] == bench_before.VECTOR_N
