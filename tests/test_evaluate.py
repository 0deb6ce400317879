"""`ultra-spine evaluate` and the evaluation machinery behind it (agents/evaluation/)."""

import csv
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import scaled_timeout

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.cli.main import main
from ultra_spine_agents.controllers.policy import load_policy, policy_label
from ultra_spine_agents.controllers.registry import make_baseline
from ultra_spine_agents.evaluation.episodes import EpisodeResult, summarize
from ultra_spine_agents.evaluation.paired import ControllerSpec, evaluate, evaluate_many

ENV = "UltraSpine/Bend-v3"
EPISODES = 2
SUMMARY_KEYS = {
    "episodes",
    "success_rate",
    "orientation_error_rad",
    "position_error_m",
    "settling_time_s",
    "peak_motor_torque_Nm",
    "peak_tension_N",
    "diverged",
    "overloaded",
    "finite_episodes",
}


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory) -> Path:
    """A PPO policy trained for 128 steps, saved as model.zip with vecnormalize.pkl beside it."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    folder = tmp_path_factory.mktemp("policy") / "tiny_policy"
    folder.mkdir()
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV)]))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [16, 16]}, seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-* folder under /tmp
    model.learn(128)
    model.save(folder / "model.zip")
    venv.save(str(folder / "vecnormalize.pkl"))
    venv.close()
    return folder / "model.zip"


@pytest.fixture(scope="module")
def cli_run(tiny_policy, tmp_path_factory):
    """One `ultra-spine evaluate` run of the tiny policy and both baselines, with every output."""
    out = tmp_path_factory.mktemp("evaluate")
    files = {k: out / f"eval.{k}" for k in ("json", "csv", "png")}
    argv = ["evaluate", "--policy", str(tiny_policy), "--controller", "ik_open_loop,ik_feedback"]
    argv += ["--env", ENV, "--episodes", str(EPISODES), "--no-progress"]
    argv += ["--json", str(files["json"]), "--csv", str(files["csv"]), "--plot", str(files["png"])]
    assert main(argv) == 0
    return files


def test_json_holds_every_figure_per_controller(cli_run):
    report = json.loads(cli_run["json"].read_text())
    assert report["env_id"] == ENV and report["episodes"] == EPISODES
    assert list(report["controllers"]) == ["tiny_policy", "ik_open_loop", "ik_feedback"]
    for c in report["controllers"].values():
        s = c["summary"]
        assert SUMMARY_KEYS <= set(s)
        for key in ("orientation_error_rad", "position_error_m"):
            assert set(s[key]) == {"mean", "median", "p95"} and all(math.isfinite(v) for v in s[key].values())
        assert {"mean", "median", "p95", "settled_episodes"} <= set(s["settling_time_s"])
        assert 0.0 <= s["success_rate"] <= 1.0 and s["diverged"] == 0
        assert s["peak_motor_torque_Nm"] > 0 and s["peak_tension_N"] > 0
        assert [e["seed"] for e in c["episodes"]] == [1_000_000 + i for i in range(EPISODES)]
    # Paired: every controller met the same targets.
    targets = [[e["target_rad"] for e in c["episodes"]] for c in report["controllers"].values()]
    assert targets[0] == targets[1] == targets[2]
    assert len({tuple(t) for t in targets[0]}) == EPISODES
    # The baselines reach nominal-hardware targets; a 128-step policy does not.
    assert report["controllers"]["ik_open_loop"]["summary"]["success_rate"] == 1.0


def test_csv_and_plot(cli_run):
    with cli_run["csv"].open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * EPISODES
    assert {r["controller"] for r in rows} == {"tiny_policy", "ik_open_loop", "ik_feedback"}
    assert all(float(r["orientation_error_rad"]) >= 0 for r in rows)
    assert cli_run["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_same_json_with_two_worker_processes_headless(cli_run, tiny_policy, tmp_path):
    """The real entry point in a process with no display: two workers give the identical report."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    out = tmp_path / "eval.json"
    cmd = [sys.executable, "-m", "ultra_spine_agents.cli", "evaluate", "--policy", str(tiny_policy)]
    cmd += ["--controller", "ik_open_loop", "--controller", "ik_feedback", "--env", ENV]
    cmd += ["--episodes", str(EPISODES), "--workers", "2", "--json", str(out), "--no-progress"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=scaled_timeout(300))
    assert proc.returncode == 0, proc.stderr
    assert "| ik_feedback |" in proc.stdout
    assert out.read_text() == cli_run["json"].read_text()


def test_run_to_run_identical_in_process():
    spec = ControllerSpec("baseline", "ik_feedback")
    kwargs = {"randomization": {"gear_ratio_error": 0.1}}
    a = evaluate_many([spec], ENV, 2, seed=7, env_kwargs=kwargs)["ik_feedback"]
    b = evaluate(spec, ENV, 2, seed=7, env_kwargs=kwargs)
    assert a[0] == b[0]
    assert [r.to_dict() for r in a[1]] == [r.to_dict() for r in b[1]]


def test_evaluate_keeps_its_training_interface(tiny_policy):
    env = gym.make(ENV)
    summary, results = evaluate(make_baseline("zero", env), ENV, 1)
    assert summary["episodes"] == 1 and isinstance(results[0], EpisodeResult)
    ticks = []
    summary, _ = evaluate(load_policy(tiny_policy), ENV, 1, progress=ticks.append)
    assert ticks == [1] and summary["success_rate"] == 0.0
    with pytest.raises(ValueError, match="ControllerSpec"):
        evaluate(make_baseline("zero", env), ENV, 2, workers=2)


def test_summarize_known_answers():
    def result(rot, pos, settle, diverged=False):
        return EpisodeResult(0, settle is not None, rot, pos, settle, 1.0 + rot, 50.0 + pos, diverged, 250)

    results = [result(0.01, 0.001, 1.0), result(0.03, 0.003, 3.0), result(0.5, 0.1, None)]
    results.append(result(math.nan, math.nan, None, diverged=True))
    s = summarize(results)
    assert s["success_rate"] == 0.5 and s["diverged"] == 1 and s["finite_episodes"] == 3
    assert s["orientation_error_rad"]["mean"] == pytest.approx(0.18)
    assert s["orientation_error_rad"]["median"] == pytest.approx(0.03)
    assert s["orientation_error_rad"]["p95"] == pytest.approx(np.percentile([0.01, 0.03, 0.5], 95))
    assert s["settling_time_s"] == {"mean": 2.0, "median": 2.0, "p95": pytest.approx(2.9), "settled_episodes": 2}
    assert s["peak_motor_torque_Nm"] == pytest.approx(1.5) and s["peak_tension_N"] == pytest.approx(50.1)
    with pytest.raises(ValueError):
        summarize([])


def test_policy_labels():
    assert policy_label("ultra_spine_agents/pretrained/bend/model.zip") == "bend"
    assert policy_label("runs/x/best_model.zip") == "best_model"
    assert ControllerSpec("baseline", "zero").label == "zero"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--controller", "pid"], "--controller 'pid' is not a controller"),
        (["--policy", "no/such/model.zip"], "--policy 'no/such/model.zip': no policy"),
        (["--controller", "zero", "--env-kwargs", "{bad"], "--env-kwargs '{bad' is not valid JSON"),
        (["--controller", "zero", "--env-kwargs", "[1]"], "must be a JSON object"),
        (["--controller", "zero", "--env-kwargs", '{"workspace": {"theta_max": 9}}'], "--env-kwargs"),
        (["--controller", "zero", "--env", "bend"], "--env 'bend' is not an env id"),
        (["--controller", "zero", "--episodes", "0"], "--episodes 0 must be at least 1"),
        (["--controller", "zero", "--plot", "x.jpg"], "--plot 'x.jpg' must end in"),
        ([], "give at least one --policy PATH or --controller NAME"),
        (["--controller", "zero", "--json", "no/such/dir/x.json"], "--json 'no/such/dir/x.json': folder"),
        (["--controller", "zero", "--workers", "0"], "--workers 0 must be at least 1"),
    ],
)
def test_bad_input_names_the_flag_and_the_value(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", *argv, "--no-progress"])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_policy_for_another_observation_space(tiny_policy, capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--policy", str(tiny_policy), "--env-kwargs", '{"observe_tensions": true}'])
    err = capsys.readouterr().err
    assert "--policy" in err and re.search(r"observes shape \(\d+,\), the env .* gives \(\d+,\)", err)


def test_a_policy_inside_an_action_wrapper_is_checked_through_it(tiny_policy, monkeypatch):
    """load_policy may return a wrapper of the SB3 policy (e.g. for spindle-offset actions)."""
    import ultra_spine_agents.evaluation.paired as paired

    class Wrapped:
        def __init__(self, policy):
            self.policy = policy

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return self.policy.predict(observation, state, episode_start, deterministic)

    plain = paired.load_policy
    monkeypatch.setattr(paired, "load_policy", lambda path: Wrapped(plain(path)))
    ctrl = ControllerSpec("policy", str(tiny_policy)).build(gym.make(ENV))
    assert isinstance(ctrl, Wrapped) and ctrl.name == "tiny_policy"
    with pytest.raises(paired.CheckpointError, match="observes shape"):
        ControllerSpec("policy", str(tiny_policy)).build(gym.make(ENV, observe_tensions=True))


def test_a_policy_trained_on_an_extra_observation_entry_is_evaluated_on_it(tmp_path):
    from ultra_spine_agents.evaluation.paired import ControllerSpec, with_policy_observation

    def policy_folder(name: str, kwargs: dict) -> str:
        folder = tmp_path / name
        folder.mkdir()
        (folder / "model.zip").write_bytes(b"")
        (folder / "config.yml").write_text(yaml.safe_dump({"UltraSpine/Bend-v3": {"env_kwargs": kwargs}}))
        return str(folder / "model.zip")

    flagged = policy_folder("a", {"observe_spindle_correction": True, "randomization": {"gear_ratio_error": 0.15}})
    plain = policy_folder("b", {"observe_spindle_correction": False})
    base = {"randomization": {"gear_ratio_error": 0.3}}
    specs = [ControllerSpec("policy", flagged), ControllerSpec("baseline", "ik_feedback")]
    out = with_policy_observation(base, specs)
    assert out == {**base, "observe_spindle_correction": True}  # the observation key only, not the hardware
    assert with_policy_observation({"observe_spindle_correction": False}, specs) == {
        "observe_spindle_correction": False
    }  # --env-kwargs wins (the shape check then tells a mismatch)
    with pytest.raises(ValueError, match="observe_spindle_correction=True and False"):
        with_policy_observation(base, [ControllerSpec("policy", flagged), ControllerSpec("policy", plain)])
    cubic = policy_folder("c", {"action_curve": "cubic", "reward": {"precision": 3.0}})
    assert with_policy_observation(base, [ControllerSpec("policy", cubic)]) == {
        **base,
        "action_curve": "cubic",
    }  # a cubic policy acts on a cubic env (and the reward stays the evaluation's)


def test_a_policy_is_refused_on_an_env_of_another_action_curve(tiny_policy, tmp_path):
    import shutil

    import ultra_spine_agents.evaluation.paired as paired
    from ultra_spine_agents.controllers.policy import trained_action_curve
    from ultra_spine_agents.evaluation.paired import ControllerSpec
    from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR

    assert trained_action_curve(tiny_policy) is None  # no run config: nothing to check
    body = yaml.safe_load((TRAIN_CONFIG_DIR / "ppo_bend.yaml").read_text())[ENV]
    for curve, kwargs in (("linear", {}), ("cubic", {"action_curve": "cubic"})):
        folder = tmp_path / curve
        shutil.copytree(tiny_policy.parent, folder)
        (folder / "config.yml").write_text(yaml.safe_dump({ENV: {**body, "env_kwargs": kwargs}}))
        assert trained_action_curve(folder / "model.zip") == curve
    ControllerSpec("policy", str(tmp_path / "linear" / "model.zip")).build(gym.make(ENV))
    with pytest.raises(paired.CheckpointError, match="action_curve=linear, the env has action_curve=cubic"):
        ControllerSpec("policy", str(tmp_path / "linear" / "model.zip")).build(gym.make(ENV, action_curve="cubic"))
    with pytest.raises(paired.CheckpointError, match="action_curve=cubic, the env has action_curve=linear"):
        ControllerSpec("policy", str(tmp_path / "cubic" / "model.zip")).build(gym.make(ENV))
