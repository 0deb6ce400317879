"""The native vector env: the same episodes as single envs (the same info keys, the same values, observations within
1e-12), through autoresets and a divergence injected into one spine; same-step autoresets, bad input, one env
diverging, SB3. One info key set at every step of the single env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ultra_spine_env
from ultra_spine_env.info import INFO_KEYS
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
EPISODE = 30  # steps: short episodes, so that a run crosses several autoresets
STEPS = 100
DIVERGE_AT = 47  # the step at which env 0's spine (in every face) is made non-finite
SEED = 21
N = 5  # a batch on two threads: two MuJoCo models of unequal size
EVERY_ENTRY = {
    "observe_tensions": True,
    "observe_last_action": True,
    "observe_gear_ratio_error": True,
    "reward": {"action_rate": 0.3, "precision": 0.5, "precision_worst": 0.5},
}
SET_POINT_ENTRIES = {**EVERY_ENTRY, "observe_spindle_correction": True, "observe_correction_integral": True}
CASES = [(env_id, {}) for env_id in ultra_spine_env.ENV_IDS] + [
    ("UltraSpine/Bend-v3", SET_POINT_ENTRIES),
    ("UltraSpine/Track-v3", EVERY_ENTRY),
    ("UltraSpine/BendTwist-v3", {**SET_POINT_ENTRIES, "action_curve": "cubic", "start": "ik"}),
]


def _singles(env_id, n, seed, **kwargs):
    envs = [gym.make(env_id, max_episode_steps=EPISODE, **RANDOM, **kwargs) for _ in range(n)]
    return envs, [e.reset(seed=seed + i) for i, e in enumerate(envs)]


def _blow_up(physics) -> None:
    """Make one spine's state non-finite (MuJoCo's state, as a physics blow-up leaves it)."""
    physics.free_joint_state()[1][:] = np.nan
    physics.batch.invalidate()


def _env_i(out, i):
    """Env i's (obs, reward, terminated, truncated, info) of a vector step (the info's `_` masks left out)."""
    obs, reward, terminated, truncated, info = out
    return obs[i], reward[i], terminated[i], truncated[i], {k: v[i] for k, v in info.items() if not k.startswith("_")}


def _same(a, b, what):
    """A single env's step `a` and a vector env's env i `b`: the same info keys and shapes; observation, reward and
    every info value within 1e-12 (where the tip errors' batched numpy and the single env's scalar code round
    differently), the same ends."""
    (o1, r1, t1, tr1, i1), (o2, r2, t2, tr2, i2) = a, b
    np.testing.assert_allclose(o2, o1, rtol=0, atol=1e-12, err_msg=f"{what}: observation")
    assert abs(r2 - r1) <= 1e-12 and t2 == t1 and tr2 == tr1, what
    assert set(i2) == set(i1), f"{what}: info keys {sorted(set(i1) ^ set(i2))}"
    for k, v in i1.items():
        x, y = np.asarray(v, float), np.asarray(i2[k], float)
        assert x.shape == y.shape, f"{what}: {k} shapes {x.shape} {y.shape}"
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12, err_msg=f"{what}: info {k}")


LAST_ACTION = {"observe_last_action": True, "reward": {"action_rate": 0.5}}


@pytest.mark.parametrize(("env_id", "extra"), CASES, ids=lambda x: x if isinstance(x, str) else "+".join(x) or "plain")
def test_env_i_of_a_batch_and_a_vector_env_of_one_step_like_the_single_env_seeded_seed_plus_i(env_id, extra):
    """Every env i of a batch of N (gym.make_vec, two threads) and the one env of a vector env of one step like the
    single env seeded SEED + i, through NEXT_STEP autoresets (the ended env starts its next episode, its action
    ignored), actions beyond the bounds and a divergence injected into env 0's spine, which ends its episode only:
    the others go on like their single envs. Every id, and the optional observation entries, reward terms, the
    cubic action curve and the IK start."""
    batch = gym.make_vec(
        env_id,
        num_envs=N,
        vectorization_mode="vector_entry_point",
        max_episode_steps=EPISODE,
        threads=2,
        **RANDOM,
        **extra,
    )
    assert batch.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    config = ultra_spine_env.ENV_IDS[env_id]
    one = UltraSpineVectorEnv(1, config, max_episode_steps=EPISODE, threads=2, **RANDOM, **extra)
    singles, first = _singles(env_id, N, SEED, **extra)
    resets = (batch.reset(seed=SEED), one.reset(seed=SEED))
    for i, (o, info) in enumerate(first):
        for face, (vo, vi) in zip((f"env {i} of N = {N}", "N = 1"), resets):
            n = len(vo)
            _same((o, 0.0, False, False, info), _env_i((vo, np.zeros(n), [False] * n, [False] * n, vi), i), face)
            if i > 0:
                break  # the vector env of one has env 0 only
    physics = [singles[0].unwrapped.physics, batch.unwrapped.plant.physics(0), one.plant.physics(0)]
    actions = np.random.default_rng(3).uniform(-1.2, 1.2, (STEPS, N, 4)).astype(np.float32)
    pending = np.zeros(N, bool)
    resets = np.zeros(N, int)
    diverged = 0
    for k, a in enumerate(actions):
        if k == DIVERGE_AT:
            for ph in physics:
                _blow_up(ph)
        out_batch = batch.step(a)
        out_one = one.step(a[:1])
        for i, env in enumerate(singles):
            if pending[i]:
                o, info = env.reset()
                single = (o, 0.0, False, False, info)
                resets[i] += 1
            else:
                single = env.step(a[i])
            _same(single, _env_i(out_batch, i), f"env {i} of N = {N}, step {k}")
            if i == 0:
                _same(single, _env_i(out_one, 0), f"N = 1, step {k}")
                diverged += single[4]["diverged"]
            pending[i] = single[2] or single[3]
    assert diverged == 1 and resets.min() >= 3  # the injected divergence, and the time limits
    batch.close()
    one.close()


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


def test_every_step_reports_every_info_key():
    """One set of info keys whatever happens: at a reset, a step, a diverged step (the single env used to drop
    `family_*_error`, `spindle_angles` and `target` on divergence)."""
    env = gym.make("UltraSpine/Bend-v3", reward={"precision": 1.0})
    expected = {k.name for k in INFO_KEYS} | {f"reward_{t}" for t in env.unwrapped.task.term_names}
    _, info = env.reset(seed=0)
    assert set(info) == expected
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert set(info) == expected and not info["diverged"]
    _blow_up(env.unwrapped.physics)
    _, reward, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert set(info) == expected and info["diverged"] and terminated and reward == 0.0
    assert np.isnan(info["tip_orientation_error"]) and np.isnan(info["family_position_error"])
    assert info["is_success"] is False and info["reward_precision"] == 0.0
    assert np.isfinite(info["spindle_angles"]).all() and np.isfinite(info["target"]).all()
