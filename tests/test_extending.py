"""Extending the env through its public API: a reward term is one function and one config key, a spindle
layout is one YAML file."""

import gymnasium as gym
import numpy as np
import pytest
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_env.tasks import PoseTask


@pytest.fixture
def spindle_travel_term():
    @PoseTask.reward_term("spindle_travel")
    def spindle_travel(q):
        return -np.abs(q.spindle_angles).sum(axis=-1)

    yield spindle_travel
    PoseTask.reward_terms.pop("spindle_travel")
    for sub in PoseTask.__subclasses__():
        sub.reward_terms.pop("spindle_travel", None)


def test_a_reward_term_is_one_function_and_one_config_key(spindle_travel_term):
    weights = {"orientation": 1.0, "spindle_travel": 0.1}
    env = gym.make("UltraSpine/Bend-v3", reward=weights)
    vec = gym.make_vec("UltraSpine/Bend-v3", num_envs=2, vectorization_mode="vector_entry_point", reward=weights)
    env.reset(seed=3)
    vec.reset(seed=3)
    action = np.array([0.5, -0.5, 1.0, 0.0], np.float32)
    for _ in range(3):
        _, reward, _, _, info = env.step(action)
        _, vreward, _, _, vinfo = vec.step(np.stack([action, action]))
    phi = env.unwrapped.spindle_angles
    assert info["reward_spindle_travel"] == pytest.approx(-0.1 * np.abs(phi).sum(), rel=1e-12)
    terms = [k for k in info if k.startswith("reward_")]  # the config's terms, merged with the new one
    assert "reward_position" in terms and "reward_spindle_travel" in terms
    assert reward == pytest.approx(sum(info[k] for k in terms), rel=1e-12)
    assert vinfo["reward_spindle_travel"][0] == pytest.approx(info["reward_spindle_travel"], rel=1e-12)
    assert vreward[0] == pytest.approx(reward, rel=1e-12)


def test_an_unknown_reward_term_names_itself():
    from ultra_spine_env.errors import ConfigError

    with pytest.raises(ConfigError, match="reward.spindle_travel"):
        gym.make("UltraSpine/Bend-v3", reward={"spindle_travel": 1.0})


def test_a_spindle_layout_is_one_yaml_file(tmp_path):
    layout = {
        "name": "three_columns",
        "drum_radius": 0.01116,
        "motor": {"max_torque": 2.586, "stall_torque": 5.172, "no_load_speed": 24.0, "max_speed": 1.0},
        "spindles": [
            {
                "name": f"column_{c}",
                "travel": [-1.5, 1.5],
                "windings": [{"column": c, "vertebra": v, "ratio": v} for v in (1, 2, 3, 4)],
            }
            for c in "ABC"
        ],
    }
    path = tmp_path / "three_columns.yaml"
    path.write_text(yaml.safe_dump(layout))
    env = gym.make("UltraSpine/Bend-v3", layout=str(path))
    assert env.action_space.shape == (3,)
    structure = env.unwrapped.observation_structure
    assert structure.sizes()["spindle_angles"] == 3
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    assert info["motor_torque"].shape == (3,)
    assert env.unwrapped.spindle_angles[0] == pytest.approx(env.unwrapped.dt * 1.0)  # full speed for one period
