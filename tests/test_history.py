"""The `history` observation entry: the last K steps' spindle angles, tip errors and actions, newest first."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.vector import UltraSpineVectorEnv

K = 3
KWARGS = {"observe_history": K, "randomization": {"gear_ratio_error": 0.15}}


def _rows(obs: np.ndarray, structure) -> np.ndarray:
    return obs[structure["history"]].reshape(K, -1)


def test_off_by_default():
    env = gym.make("UltraSpine/Bend-v3")
    assert "history" not in env.unwrapped.observation_structure
    env.close()


def test_rows_hold_the_past_observations_and_actions_newest_first():
    env = gym.make("UltraSpine/Bend-v3", **KWARGS)
    s = env.unwrapped.observation_structure
    scales = env.unwrapped.task.error_scales
    assert s.sizes()["history"] == K * 20
    obs, _ = env.reset(seed=5)
    rows = _rows(obs, s)
    errors = np.concatenate([obs[s["tip_rotation_error"]], obs[s["tip_position_error"]]])
    for row in rows:  # before the first step: the reset state, zero actions
        np.testing.assert_allclose(row[:4], obs[s["spindle_angles"]], atol=1e-7)
        np.testing.assert_allclose(row[4:10], errors, atol=1e-7)
        np.testing.assert_allclose(row[10:16], np.tanh(errors / scales), atol=1e-6)
        assert not row[16:].any()
    seen, actions = [obs], []
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        obs, *_ = env.step(a)
        seen.append(obs)
        actions.append(a)
    rows = _rows(obs, s)
    for k in range(K):  # row k: the observation k + 1 steps ago and the action taken from it
        past = seen[-2 - k]
        np.testing.assert_allclose(rows[k, :4], past[s["spindle_angles"]], atol=1e-7)
        np.testing.assert_allclose(rows[k, 4:7], past[s["tip_rotation_error"]], atol=1e-7)
        np.testing.assert_allclose(rows[k, 7:10], past[s["tip_position_error"]], atol=1e-7)
        np.testing.assert_allclose(rows[k, 16:], actions[-1 - k], atol=1e-7)
    obs, _ = env.reset(seed=6)  # a reset forgets the last episode
    assert not _rows(obs, s)[:, 16:].any()
    env.close()


def test_the_vector_env_has_the_single_envs_history_and_resets_only_its_reset_rows():
    n, seed = 2, 11
    venv = UltraSpineVectorEnv(n, "bend", **KWARGS)
    envs = [gym.make("UltraSpine/Bend-v3", **KWARGS) for _ in range(n)]
    vobs, _ = venv.reset(seed=seed)
    singles = [e.reset(seed=seed + i)[0] for i, e in enumerate(envs)]
    rng = np.random.default_rng(1)
    s = venv.observation_structure
    for t in range(4):
        for i in range(n):
            np.testing.assert_allclose(vobs[i], singles[i], atol=1e-6, err_msg=f"env {i}, step {t}")
        a = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        vobs = venv.step(a)[0]
        singles = [e.step(a[i])[0] for i, e in enumerate(envs)]
    vobs, _ = venv.reset(seed=[seed + 7, None], options={"reset_mask": np.array([True, False])})
    assert not _rows(vobs[0], s)[:, 16:].any()  # env 0 starts anew
    np.testing.assert_allclose(_rows(vobs[1], s)[0, 16:], a[1], atol=1e-7)  # env 1 remembers its last action
    b = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
    vobs = venv.step(b)[0]
    np.testing.assert_allclose(_rows(vobs[0], s)[0, 16:], b[0], atol=1e-7)
    assert not _rows(vobs[0], s)[1:, 16:].any()
    np.testing.assert_allclose(_rows(vobs[1], s)[:2, 16:], [b[1], a[1]], atol=1e-7)
    venv.close()
    for e in envs:
        e.close()


@pytest.mark.parametrize("value", [-1, 51, 2.5, True])
def test_bad_lengths_are_refused_naming_the_key(value):
    with pytest.raises(ConfigError, match="observe_history"):
        gym.make("UltraSpine/Bend-v3", observe_history=value)
