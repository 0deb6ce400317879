"""`ultra-spine faults`, the fault map (agents/evaluation/faults.py): the Wilson interval, the conditions' plan, a
tiny map's outputs on paired episodes, its resume, and the command line's bad input. Every map here is one axis
at two levels, 2 episodes, 2 controllers, 1 worker: a few seconds."""

import json
import math
import shutil

import gymnasium as gym
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.cli.main import main
from ultra_spine_agents.controllers.registry import make_baseline
from ultra_spine_agents.evaluation.episodes import run_episode
from ultra_spine_agents.evaluation.faults import (
    AXES,
    DEFAULT_AXES,
    FAULT_SEED,
    PRESET,
    FaultMap,
    default_controllers,
    lab_sensors,
    plan_conditions,
    resolve,
)
from ultra_spine_agents.evaluation.paired import ControllerSpec
from ultra_spine_agents.evaluation.significance import wilson_interval

ENV = "UltraSpine/Bend-v3"
EPISODES = 2
DELAYS = (0.0, 0.05)
CONTROLLERS = ("ik_feedback", "ik_filtered")


# -- the Wilson interval


def test_wilson_interval_of_8_of_10_is_the_hand_worked_one():
    # z = 1.95996: centre (0.8 + z²/20) / (1 + z²/10) = 0.71673, half z / (1 + z²/10) * sqrt(0.016 + z²/400)
    # = 0.22658
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=5e-4) and high == pytest.approx(0.9433, abs=5e-4)


def test_wilson_interval_at_none_and_all_successes_reaches_the_edge_and_is_not_empty():
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=5e-4)
    low, high = wilson_interval(10, 10)
    assert high == 1.0 and low == pytest.approx(1 - 0.2775, abs=5e-4)
    low, high = wilson_interval(1, 1)
    assert 0.0 < low < 1.0 and high == 1.0


def test_wilson_interval_narrows_with_episodes_and_widens_with_confidence():
    assert wilson_interval(40, 50)[0] > wilson_interval(8, 10)[0]
    wide, narrow = wilson_interval(8, 10, 0.99), wilson_interval(8, 10, 0.9)
    assert wide[0] < narrow[0] and wide[1] > narrow[1]


@pytest.mark.parametrize(
    ("successes", "episodes", "confidence"), [(0, 0, 0.95), (-1, 10, 0.95), (11, 10, 0.95), (5, 10, 0.0), (5, 10, 1.0)]
)
def test_wilson_interval_refuses_bad_input(successes, episodes, confidence):
    with pytest.raises(ValueError):
        wilson_interval(successes, episodes, confidence)


# -- the plan


@pytest.fixture(scope="module")
def default_plan():
    return plan_conditions(ENV)


def test_default_plan_has_every_axis_at_its_levels_then_the_preset(default_plan):
    axes = [c.axis for c in default_plan]
    assert list(dict.fromkeys(axes)) == list(DEFAULT_AXES) == [*AXES, PRESET]
    for name, axis in AXES.items():
        assert tuple(c.level for c in default_plan if c.axis == name) == axis.levels
    (preset,) = [c for c in default_plan if c.axis == PRESET]
    assert preset.level is None and preset.fault_kwargs == {"faults": PRESET} and preset.eyelet_friction > 0
    assert preset.label == "lab preset"


def test_every_level_0_is_the_fault_free_config_and_shares_its_digest(default_plan):
    _, fault_free, friction = resolve(ENV, {})
    zeros = {c.axis: c.digest for c in default_plan if c.level == 0}
    assert set(zeros) == set(AXES) and set(zeros.values()) == {fault_free} and friction == 0.0
    others = [c.digest for c in default_plan if c.level != 0]
    assert fault_free not in others and len(set(others)) == len(others)  # every fault at a level is its own config
    assert len({c.digest for c in default_plan}) == 22
    # gear error 0 and delay 0 are the same config, whatever keys say it
    assert resolve(ENV, {"randomization": {"gear_ratio_error": 0.0}})[1] == resolve(ENV, {"actuation_delay": 0.0})[1]


def test_pose_noise_at_1_is_the_lab_motion_capture():
    sensors = AXES["pose_noise"].env_kwargs(1.0)["sensors"]
    assert sensors["pose"] == lab_sensors()["pose"] and sensors["velocity"] == lab_sensors()["velocity"]
    doubled = AXES["pose_noise"].env_kwargs(2.0)["sensors"]["pose"]
    assert doubled["position_std"] == 2 * lab_sensors()["pose"]["position_std"]
    assert doubled["latency"] == lab_sensors()["pose"]["latency"]


def test_plan_levels_are_checked_and_sorted():
    plan = plan_conditions(ENV, ["actuation_delay"], {"actuation_delay": [0.1, 0.0]})
    assert [c.level for c in plan] == [0.0, 0.1]


@pytest.mark.parametrize(
    ("axes", "levels", "message"),
    [
        (["actuation_dealy"], None, "unknown fault axis 'actuation_dealy' (did you mean 'actuation_delay'?)"),
        (["gear_ratio_error", "gear_ratio_error"], None, "named twice"),
        (["actuation_delay"], {"actuation_delay": [0.0, 2.0]}, "actuation_delay level 2 is out of range"),
        (["actuation_delay"], {"actuation_delay": [-0.01]}, "out of range"),
        (["actuation_delay"], {"actuation_delay": [math.nan]}, "out of range"),
        (["actuation_delay"], {"actuation_delay": [0.05, 0.05]}, "actuation_delay level 0.05 is given twice"),
        (["actuation_delay"], {"actuation_delay": []}, "at least one level"),
        (["actuation_delay"], {"gear_ratio_error": [0.1]}, "levels are given for 'gear_ratio_error', which"),
        (["lab"], {"lab": [1.0]}, "'lab' is a fault preset, one condition: it has no levels"),
        ([], None, "at least one fault axis"),
    ],
)
def test_plan_refuses_bad_axes_and_levels_naming_them(axes, levels, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        plan_conditions(ENV, axes, levels)


def test_plan_refuses_an_unknown_env_id():
    with pytest.raises(ValueError, match=r"'UltraSpine/Bnd-v3' is not an env id \(did you mean"):
        plan_conditions("UltraSpine/Bnd-v3", ["actuation_delay"])


def test_default_controllers_are_every_baseline_but_zero():
    assert default_controllers() == ["ik_open_loop", "ik_feedback", "ik_filtered", "ik_adaptive"]


# -- a tiny map


def tiny_map(out, episodes: int = EPISODES) -> FaultMap:
    specs = [ControllerSpec("baseline", name) for name in CONTROLLERS]
    conditions = plan_conditions(ENV, ["actuation_delay"], {"actuation_delay": list(DELAYS)})
    return FaultMap(out, ENV, specs, conditions, episodes=episodes)


@pytest.fixture(scope="module")
def mapped(tmp_path_factory):
    """A tiny map run once (1 worker), its folder and the episodes its progress callback counted."""
    out = tmp_path_factory.mktemp("faults") / "map"
    fault_map = tiny_map(out)
    assert fault_map.resumed == 0 and fault_map.pending_episodes == fault_map.total_episodes == 8
    calls = []
    fault_map.run(calls.append, workers=1)
    return out, calls


def test_a_map_writes_every_condition_and_controller_on_paired_episodes(mapped):
    out, calls = mapped
    assert sum(calls) == len(DELAYS) * len(CONTROLLERS) * EPISODES
    doc = json.loads((out / "faults.json").read_text())
    assert doc["kind"] == "ultra-spine fault map" and doc["complete"] and doc["episodes"] == EPISODES
    assert doc["seed"] == FAULT_SEED and list(doc["controllers"]) == list(CONTROLLERS) and doc["presets"] == {}
    levels = doc["axes"]["actuation_delay"]["levels"]
    assert [lv["level"] for lv in levels] == list(DELAYS) and [lv["fault_free"] for lv in levels] == [True, False]
    assert levels[1]["env_kwargs"] == {"actuation_delay": 0.05}
    for lv in levels:
        assert len(lv["oracle"]["reachable"]) == EPISODES and not lv["oracle"]["estimate"]  # frictionless
        for name in CONTROLLERS:
            c = lv["controllers"][name]
            k = sum(c["successes"])
            assert len(c["successes"]) == EPISODES and c["success_rate"] == k / EPISODES
            assert c["success_ci95"] == pytest.approx(list(wilson_interval(k, EPISODES)))
            assert ("vs_fault_free" in c) == (not lv["fault_free"])
    pair = levels[1]["controllers"]["ik_feedback"]["vs_fault_free"]
    assert pair["fault_free_success_rate"] == levels[0]["controllers"]["ik_feedback"]["success_rate"]
    assert 0.0 <= pair["mcnemar_p"] <= 1.0


def test_the_fault_free_episodes_are_those_of_run_episode_on_the_same_seeds(mapped):
    out, _ = mapped
    free = json.loads((out / "faults.json").read_text())["axes"]["actuation_delay"]["levels"][0]["controllers"]
    env = gym.make(ENV)
    try:
        for name in CONTROLLERS:
            controller = make_baseline(name, env)
            results = [run_episode(env, controller, FAULT_SEED + i) for i in range(EPISODES)]
            assert free[name]["successes"] == [r.success for r in results]
            mean = sum(r.orientation_error for r in results) / EPISODES
            assert free[name]["orientation_error_mean_rad"] == pytest.approx(mean, rel=1e-9)
    finally:
        env.close()


def test_a_map_writes_its_tables_and_figure(mapped):
    out, _ = mapped
    text = (out / "faults.md").read_text()
    assert "| fault | level | oracle: reachable | ik_feedback | ik_filtered |" in text
    assert "| actuation_delay | 0 ms |" in text and "| actuation_delay | 50 ms |" in text
    assert "Not run yet" not in text and "no fault-free condition" not in text
    png = (out / "faults.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_a_resumed_map_runs_nothing_and_keeps_its_results(mapped, tmp_path):
    out, _ = mapped
    folder = shutil.copytree(out, tmp_path / "map")
    before = (folder / "faults.json").read_text()
    fault_map = tiny_map(folder)
    assert fault_map.replaced is None and fault_map.resumed == len(DELAYS) * len(CONTROLLERS)
    assert fault_map.pending() == [] and fault_map.pending_episodes == 0
    calls = []
    fault_map.run(calls.append, workers=1)
    assert calls == [] and (folder / "faults.json").read_text() == before


def test_a_changed_episode_count_replaces_the_map(mapped, tmp_path):
    out, _ = mapped
    folder = shutil.copytree(out, tmp_path / "map")
    fault_map = tiny_map(folder, episodes=1)
    assert "'episodes': 2" in fault_map.replaced and fault_map.resumed == 0
    assert fault_map.pending_episodes == fault_map.total_episodes == len(DELAYS) * len(CONTROLLERS)
    calls = []
    fault_map.run(calls.append, workers=1)
    assert sum(calls) == 4
    doc = json.loads((folder / "faults.json").read_text())
    assert doc["episodes"] == 1
    levels = doc["axes"]["actuation_delay"]["levels"]
    assert all(len(c["successes"]) == 1 for lv in levels for c in lv["controllers"].values())


def test_a_map_not_run_yet_without_a_fault_free_condition_says_so(tmp_path):
    specs = [ControllerSpec("baseline", name) for name in CONTROLLERS]
    conditions = plan_conditions(ENV, ["actuation_delay"], {"actuation_delay": [0.05]})
    fault_map = FaultMap(tmp_path, ENV, specs, conditions, episodes=EPISODES)
    fault_map.write(figure=True)
    text = (tmp_path / "faults.md").read_text()
    assert "no fault-free condition" in text and "Not run yet: -." in text
    assert "| actuation_delay | 50 ms | - | - | - |" in text
    assert not json.loads((tmp_path / "faults.json").read_text())["complete"]
    assert not (tmp_path / "faults.png").exists()  # nothing to draw


def test_a_folder_with_another_json_is_refused(tmp_path):
    (tmp_path / "faults.json").write_text('{"kind": "something else"}')
    with pytest.raises(ValueError, match="is not a fault map's JSON"):
        tiny_map(tmp_path)


# -- the command line


def test_the_command_runs_a_map_and_resumes_it(tmp_path, capsys):
    out = tmp_path / "map"
    args = ["faults", "--axes", "actuation_delay", "--levels", "actuation_delay=0", "--controller", "ik_feedback"]
    args += ["--episodes", "1", "--workers", "1", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    printed = capsys.readouterr()
    assert "| actuation_delay | 0 ms |" in printed.out and f"wrote {out / 'faults.png'}" in printed.err
    assert main(args) == 0
    assert "resuming, 1 controller-conditions done" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--axes", "gear_ratio_eror"], "unknown fault axis 'gear_ratio_eror' (did you mean 'gear_ratio_error'?)"),
        (["--levels", "actuation_delay:0.1"], "--levels 'actuation_delay:0.1' must be AXIS=V1,V2,..."),
        (["--levels", "actuation_delay=0,fast"], "the levels must be numbers"),
        (["--levels", "actuation_dealy=0"], "unknown fault axis 'actuation_dealy' (did you mean 'actuation_delay'?)"),
        (["--levels", "lab=1"], "'lab' is a fault preset, one condition: it has no levels"),
        (["--axes", "actuation_delay", "--levels", "actuation_delay=3"], "actuation_delay level 3 is out of range"),
        (["--episodes", "0"], "--episodes 0 must be at least 1"),
        (["--workers", "0"], "--workers 0 must be at least 1"),
        (["--controller", "ik_fedback"], "--controller 'ik_fedback' is not a controller"),
    ],
)
def test_bad_input_exits_naming_the_problem_before_anything_runs(argv, message, tmp_path, capsys):
    out = tmp_path / "map"
    with pytest.raises(SystemExit) as exc:
        main(["faults", *argv, "--out", str(out), "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("ultra-spine faults: ") and message in err
    assert not out.exists()
