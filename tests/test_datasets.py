"""`ultra-spine dataset`: controllers' rollouts as Minari datasets that load and replay."""

import numpy as np
import pytest

minari = pytest.importorskip("minari")

from ultra_spine_agents.cli.main import main  # noqa: E402
from ultra_spine_agents.evaluation.datasets import dataset_id, write_dataset  # noqa: E402
from ultra_spine_agents.evaluation.paired import ControllerSpec  # noqa: E402

ENV = "UltraSpine/Bend-v3"
KWARGS = {"randomization": {"gear_ratio_error": 0.15}, "max_episode_steps": 12}


@pytest.fixture
def datasets_path(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    return tmp_path


def test_dataset_ids():
    assert dataset_id(ENV, "ik_feedback") == "ultra-spine/bend-v3-ik_feedback-v0"
    assert dataset_id("UltraSpine/BendTwist-v3", "ppo_bend s0", 3) == "ultra-spine/bend_twist-v3-ppo_bend_s0-v3"
    with pytest.raises(ValueError, match="Name-vN"):
        dataset_id("Bend", "ik_feedback")


def test_a_small_dataset_loads_and_its_episodes_replay(datasets_path):
    summary = write_dataset(ControllerSpec("baseline", "ik_open_loop"), ENV, 3, seed=40, env_kwargs=KWARGS)
    assert summary.dataset_id == "ultra-spine/bend-v3-ik_open_loop-v0"
    assert (summary.episodes, summary.steps) == (3, 36)
    data = minari.load_dataset(summary.dataset_id)
    assert (data.total_episodes, data.total_steps) == (3, 36)
    env = data.recover_environment()
    n_obs = env.observation_space.shape[0]
    seeds = [m["seed"] for m in data.storage.get_episode_metadata(range(3))]
    assert seeds == [40, 41, 42]
    ratios = []
    for ep, seed in zip(data.iterate_episodes(), seeds):
        assert ep.observations.shape == (13, n_obs) and ep.actions.shape == (12, 4)
        assert ep.rewards.shape == ep.terminations.shape == ep.truncations.shape == (12,)
        assert ep.truncations[-1] and not ep.terminations.any()
        assert ep.infos["hardware_gear_ratios"].shape == (13, 32, 4)
        assert ep.infos["hardware_gear_ratio_error"].shape == (13, 16)
        assert np.all(ep.infos["hardware_gear_ratios"] == ep.infos["hardware_gear_ratios"][0])  # per episode
        assert np.abs(ep.infos["hardware_gear_ratio_error"]).max() <= 0.15
        assert ep.infos["tip_orientation_error"].shape == (13,)
        assert ep.infos["hardware_rest_offset"].shape == (13, 32) and not ep.infos["hardware_rest_offset"].any()
        assert ep.infos["hardware_actuation_delay"].shape == (13,)
        ratios.append(ep.infos["hardware_gear_ratios"][0])
        obs, info = env.reset(seed=seed)  # the same seed: the same first observation and hardware
        np.testing.assert_array_equal(obs, ep.observations[0])
        np.testing.assert_array_equal(info["hardware_gear_ratios"], ep.infos["hardware_gear_ratios"][0])
        for t in range(3):  # and the recorded actions the same steps
            obs, reward, *_ = env.step(ep.actions[t])
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
            assert reward == pytest.approx(ep.rewards[t], abs=1e-12)
    assert not np.array_equal(ratios[0], ratios[1])  # each episode its own draw
    env.close()
    with pytest.raises(ValueError, match="exists"):
        write_dataset(ControllerSpec("baseline", "ik_open_loop"), ENV, 1, seed=40, env_kwargs=KWARGS)


def test_the_command_writes_a_privileged_controllers_dataset(datasets_path, capsys):
    other = datasets_path / "elsewhere"
    args = ["dataset", "--controller", "oracle_feedback", "--episodes", "2", "--path", str(other), "--no-progress"]
    kwargs = ["--env-kwargs", '{"randomization": {"gear_ratio_error": 0.15}, "max_episode_steps": 10}']
    assert main([*args, *kwargs, "--id", "test/oracle-v1"]) == 0  # --path sets MINARI_DATASETS_PATH
    assert "wrote test/oracle-v1: 2 episodes, 20 steps" in capsys.readouterr().out
    data = minari.load_dataset("test/oracle-v1")
    assert data.total_steps == 20 and "hardware_stiffness" in data[0].infos
    assert (other / "test" / "oracle-v1").is_dir()
    with pytest.raises(SystemExit) as exit_:  # exists: refused
        main([*args, *kwargs, "--id", "test/oracle-v1"])
    assert exit_.value.code == 2 and "exists" in capsys.readouterr().err


def test_the_command_takes_one_controller(datasets_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["dataset", "--controller", "ik_feedback,oracle_feedback"])
    assert exit_.value.code == 2 and "exactly one" in capsys.readouterr().err
