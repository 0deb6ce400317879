"""The native vector env: the same episodes as single envs, autoresets, bad input, one env diverging, SB3."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ultra_spine_env
from ultra_spine_env.vector import UltraSpineVectorEnv

RANDOM = {
    "randomization": {
        "gear_ratio_error": 0.15,
        "stiffness_spread": 0.1,
        "mass_spread": 0.1,
        "damping_spread": 0.2,
    },
    "sensors": {  # every part of the sensor model at work: noise, latency, rates, the velocity estimator
        "pose": {"position_std": 0.001, "orientation_std": 0.002, "latency": 0.01, "rate": 100.0},
        "velocity": {"estimator": "poses", "cutoff": 10.0},
        "spindles": {"std": 0.001, "latency": 0.02, "rate": 25.0},
    },
}
EPISODE = 40  # steps: short episodes, so that a test crosses several autoresets


def _singles(env_id, n, seed, **kwargs):
    envs = [gym.make(env_id, max_episode_steps=EPISODE, **RANDOM, **kwargs) for _ in range(n)]
    return envs, [e.reset(seed=seed + i) for i, e in enumerate(envs)]


def _assert_step_equal(single, vector, i):
    """Env i of a vector step equals a single env's step: bit for bit, or within 1e-12 where the tip errors'
    batched numpy and the single env's scalar code round differently."""
    (o, r, term, trunc, info), (vo, vr, vt, vtr, vi) = single, vector
    np.testing.assert_allclose(vo[i], o, rtol=0, atol=1e-12)
    assert abs(vr[i] - r) < 1e-12 and vt[i] == term and vtr[i] == trunc
    for k, v in info.items():
        np.testing.assert_allclose(np.asarray(vi[k][i], float), np.asarray(v, float), rtol=0, atol=1e-12, err_msg=k)


LAST_ACTION = {"observe_last_action": True, "reward": {"action_rate": 0.5}}


# The optional observation entries, reward terms and the cubic curve step alike in both envs: test_one_step.py.
@pytest.mark.parametrize("env_id", list(ultra_spine_env.ENV_IDS), ids=lambda i: i.split("/")[1])
def test_env_i_is_the_single_env_seeded_seed_plus_i_across_autoresets(env_id):
    n, seed = 5, 11
    venv = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        max_episode_steps=EPISODE,
        threads=2,
        **RANDOM,
    )
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    singles, first = _singles(env_id, n, seed)
    vo, vi = venv.reset(seed=seed)
    for i, (o, info) in enumerate(first):
        _assert_step_equal((o, 0.0, False, False, info), (vo, np.zeros(n), [False] * n, [False] * n, vi), i)
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, (3 * EPISODE + 5, n, 4)).astype(np.float32)
    pending = np.zeros(n, bool)
    episodes = np.zeros(n, int)
    for a in actions:
        out = venv.step(a)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP: the ended env starts its next episode, its action ignored
                o, info = env.reset()
                single = (o, 0.0, False, False, info)
                episodes[i] += 1
            else:
                single = env.step(a[i])
            _assert_step_equal(single, out, i)
            pending[i] = single[2] or single[3]
    assert episodes.min() >= 3
    venv.close()


@pytest.mark.parametrize("extra", [{}, {"action_curve": "cubic", **LAST_ACTION}], ids=["plain", "cubic_last_action"])
def test_same_step_autoreset_keeps_the_final_observation(extra):
    n, seed = 3, 5
    venv = UltraSpineVectorEnv(n, "bend", max_episode_steps=EPISODE, autoreset_mode="SameStep", **RANDOM, **extra)
    singles, _ = _singles("UltraSpine/Bend-v3", n, seed, **extra)
    venv.reset(seed=seed)
    actions = np.random.default_rng(1).uniform(-1, 1, (EPISODE + 3, n, 4)).astype(np.float32)
    ended = 0
    for a in actions:
        obs, reward, terminated, truncated, info = venv.step(a)
        for i, env in enumerate(singles):
            o, r, term, trunc, inf = env.step(a[i])
            assert terminated[i] == term and truncated[i] == trunc and abs(reward[i] - r) < 1e-12
            if term or trunc:
                np.testing.assert_allclose(info["final_obs"][i], o, rtol=0, atol=1e-12)
                assert info["_final_obs"][i] and info["final_info"]["tip_orientation_error"][i] == pytest.approx(
                    inf["tip_orientation_error"], abs=1e-12
                )
                o, inf = env.reset()
                ended += 1
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-12)
    assert ended == n


def test_bad_actions_name_the_env_and_the_entry():
    venv = UltraSpineVectorEnv(3, "bend")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        venv.step(np.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        venv.step(np.zeros(12))
    a = np.zeros((3, 4))
    a[2, 1] = np.nan
    with pytest.raises(ValueError, match="env 2, entry 1"):
        venv.step(a)
    a[2, 1] = np.inf
    with pytest.raises(ValueError, match="env 2, entry 1"):
        venv.step(a)
    with pytest.raises(ValueError, match="num_envs"):
        UltraSpineVectorEnv(0, "bend")


def test_one_env_diverging_ends_its_episode_only():
    n = 4
    venvs = [UltraSpineVectorEnv(n, "bend", threads=1) for _ in range(2)]
    for v in venvs:
        v.reset(seed=3)
    a = np.random.default_rng(2).uniform(-1, 1, (n, 4)).astype(np.float32)
    for v in venvs:
        v.step(a)
    venvs[1].plant.physics(2).free_joint_state()[1][:] = np.nan  # env 2 of the second batch blows up
    venvs[1].batches[0].invalidate()
    (o0, r0, t0, _, _), (o1, r1, t1, _, i1) = (v.step(a) for v in venvs)
    assert t1[2] and i1["diverged"][2] and not t1[[0, 1, 3]].any() and not t0.any()
    others = [0, 1, 3]
    np.testing.assert_array_equal(o1[others], o0[others])  # the others as if nothing happened
    np.testing.assert_array_equal(r1[others], r0[others])
    o1, r1, t1, _, i1 = venvs[1].step(a)  # NEXT_STEP: env 2 starts again
    assert not i1["diverged"].any() and np.isfinite(o1).all() and r1[2] == 0.0


def test_make_vec_passes_env_kwargs_and_threads():
    venv = gym.make_vec(
        "UltraSpine/BendTwist-v3",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        randomization={"gear_ratio_error": 0.1},
        threads=2,
    )
    u = venv.unwrapped
    assert isinstance(u, UltraSpineVectorEnv) and u.threads == 2 and len(u.batches) == 2
    assert u.config.randomization.gear_ratio_error == 0.1 and u.max_episode_steps == 250
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 75) and venv.action_space.shape == (3, 4)


def test_sb3_adapter_seeds_like_dummy_vec_env_and_reports_episode_ends():
    from stable_baselines3.common.env_util import make_vec_env

    from ultra_spine_agents.training.vec import make_native_vec_env

    native = make_native_vec_env("UltraSpine/Bend-v3", 3, RANDOM)
    dummy = make_vec_env("UltraSpine/Bend-v3", n_envs=3, seed=7, env_kwargs=RANDOM)
    native.seed(7)
    np.testing.assert_allclose(native.reset(), dummy.reset(), rtol=0, atol=1e-12)
    native.venv.max_episode_steps = 2
    a = np.zeros((3, 4), np.float32)
    native.step(a)
    obs, rewards, dones, infos = native.step(a)
    assert dones.all() and rewards.dtype == np.float32 and len(infos) == 3
    for info in infos:
        assert info["TimeLimit.truncated"] and info["terminal_observation"].shape == (75,)
        assert isinstance(info["is_success"], bool)
    assert native.get_attr("dt") == [0.02] * 3 and native.env_is_wrapped(object) == [False] * 3
