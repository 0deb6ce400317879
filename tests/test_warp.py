"""The vector env's MuJoCo Warp backend (`backend="warp"`) on Warp's CPU device, against the C engine.

Tolerances of the equivalence test (the C engine steps in float64, MuJoCo Warp in float32, the same laws):
- the top vertebra's centroid within 1e-4 m (0.1 mm), every observation entry within 1e-4 (positions [m],
  unit quaternions, velocities [m/s, rad/s]; measured: <= 1.5e-5, of the velocities);
- rewards within 1e-4 (measured: <= 4e-7: float32 positions of ~0.3 m carry ~3e-8 m, the reward weighs the
  position error by 10 per m), the tip errors within 1e-6 m and 1e-5 rad, tensions within 1e-3 N and motor
  torques within 1e-4 N m;
- exactly equal: success, terminations, truncations, divergence, overload, stalls, travel limits, the spindle
  angles (float64 on the device, from the same commands) and the targets (the same statics on the host).
The first test of the module compiles MuJoCo Warp's and the backend's kernels on a cold cache (about a minute;
Warp caches them on disk, under ~/.cache/warp or WARP_CACHE_PATH).
"""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401  (registers the ids)
from ultra_spine_env.errors import ConfigError

N = 4
STEPS = 250


@pytest.fixture(scope="module")
def torch():
    """torch, with the warp extra (skips the module's warp tests without it)."""
    pytest.importorskip("warp")
    pytest.importorskip("mujoco_warp")
    return pytest.importorskip("torch")


def make_warp(env_id: str = "UltraSpine/Bend-v3", n: int = N, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", backend="warp", device="cpu",
                        **kwargs)  # fmt: skip


def make_c(env_id: str = "UltraSpine/Bend-v3", n: int = N, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def test_the_default_vector_env_imports_no_warp():
    code = (
        "import sys, gymnasium as gym, ultra_spine_env\n"
        "v = gym.make_vec('UltraSpine/Bend-v3', num_envs=2, vectorization_mode='vector_entry_point')\n"
        "v.reset(seed=0); v.step(v.action_space.sample())\n"
        "print(sorted(m for m in ('warp', 'mujoco_warp') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


@pytest.mark.slow  # the module's heavy test: two ids x 250 steps on both engines (and the first compile)
@pytest.mark.parametrize(
    "env_id, autoreset_mode", [("UltraSpine/Bend-v3", "NextStep"), ("UltraSpine/BendTwist-v3", "SameStep")]
)
def test_the_warp_backend_steps_the_c_engines_episodes(torch, env_id, autoreset_mode):
    """N = 4 spines, the same seeds and random actions, 250 steps with autoresets (100-step episodes), against the
    C engine: the tolerances of the module docstring."""
    kw = {"max_episode_steps": 100, "autoreset_mode": autoreset_mode}
    w, c = make_warp(env_id, **kw), make_c(env_id, **kw)
    ow, iw = w.reset(seed=7)
    oc, ic = c.reset(seed=7)
    assert isinstance(ow, torch.Tensor) and ow.dtype == torch.float32 and ow.shape == oc.shape
    np.testing.assert_allclose(ow.numpy(), oc, rtol=0, atol=1e-6)
    structure = c.unwrapped.observation_structure
    top = structure["vertebra_4"].start
    rng = np.random.default_rng(1)
    exact = ("is_success", "diverged", "overload", "motor_stalled", "spindle_at_limit", "spindle_angles", "target")
    close = {"tip_position_error": 1e-6, "tip_orientation_error": 1e-5, "max_tension": 1e-3, "motor_torque": 1e-4}
    ended = 0
    for k in range(STEPS):
        a = rng.uniform(-1, 1, (N, 4)).astype(np.float32)
        ow, rw, tw, uw, iw = w.step(torch.as_tensor(a) if k % 2 else a)  # tensors or arrays
        oc, rc, tc, uc, ic = c.step(a)
        ow = ow.numpy()
        where = f"step {k}"
        np.testing.assert_array_less(np.abs(ow[:, top : top + 3] - oc[:, top : top + 3]), 1e-4, err_msg=where)
        np.testing.assert_allclose(ow, oc, rtol=0, atol=1e-4, err_msg=where)
        np.testing.assert_allclose(rw.numpy(), rc, rtol=0, atol=1e-4, err_msg=where)
        np.testing.assert_array_equal(tw.numpy(), tc, err_msg=where)
        np.testing.assert_array_equal(uw.numpy(), uc, err_msg=where)
        for key in exact:
            np.testing.assert_array_equal(iw[key].numpy(), ic[key], err_msg=f"{where}: {key}")
        for key, tol in close.items():
            np.testing.assert_allclose(iw[key].numpy(), ic[key], rtol=0, atol=tol, err_msg=f"{where}: {key}")
        assert set(iw) == set(ic), where
        if "final_obs" in ic:
            np.testing.assert_allclose(iw["final_obs"].numpy(), ic["final_obs"], rtol=0, atol=1e-4, err_msg=where)
        ended += int(tc.sum() + uc.sum())
    assert ended >= 2 * N  # every spine went through at least two autoresets
    w.close()
    c.close()


def test_a_diverged_world_leaves_the_others_untouched(torch):
    a = np.random.default_rng(2).uniform(-1, 1, (6, N, 4)).astype(np.float32)
    runs = []
    for broken in (False, True):
        v = make_warp()
        v.reset(seed=3)
        v.step(a[0])
        if broken:
            spines = v.unwrapped.plant.spines
            spines.qvel[2] = float("nan")  # world 2 blows up
            spines.stage()
        steps = [v.step(x) for x in a[1:]]
        runs.append(steps)
        v.close()
    (o0, r0, t0, _, _), (o1, r1, t1, _, i1) = runs[0][0], runs[1][0]
    others = [0, 1, 3]
    assert t1[2] and i1["diverged"][2] and not t1[others].any() and not t0.any()
    assert r1[2] == 0.0 and torch.isfinite(o1[2]).all()  # its last observation, reward 0
    for (o0, r0, *_), (o1, r1, *_) in zip(*runs):  # the others bitwise as if nothing happened, step after step
        assert torch.equal(o1[others], o0[others]) and torch.equal(r1[others], r0[others])
    o1, r1, t1, _, i1 = runs[1][1]  # NEXT_STEP: world 2 starts again
    assert not i1["diverged"].any() and torch.isfinite(o1).all() and r1[2] == 0.0


def test_gymnasium_vector_checks(torch):
    from gymnasium.utils.env_checker import data_equivalence
    from gymnasium.utils.passive_env_checker import check_action_space, check_obs, check_observation_space
    from gymnasium.wrappers.vector import ArrayConversion

    envs = make_warp(n=3, max_episode_steps=3)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP and envs.metadata["torch"]
    check_action_space(envs.single_action_space)
    check_observation_space(envs.single_observation_space)
    np_envs = ArrayConversion(envs, env_xp=torch, target_xp=np)  # numpy where a caller asks for it
    obs, info = np_envs.reset(seed=5)
    assert isinstance(obs, np.ndarray) and envs.observation_space.contains(obs)
    check_obs(obs, envs.observation_space, "reset")
    assert all(isinstance(v, np.ndarray) and v.shape[0] == 3 for v in info.values())
    again, info_again = np_envs.reset(seed=5)  # reset determinism
    assert data_equivalence(obs, again) and data_equivalence(info, info_again)
    actions = np.random.default_rng(0).uniform(-1, 1, (4, 3, 4)).astype(np.float32)
    first = [np_envs.step(x) for x in actions]
    np_envs.reset(seed=5)
    second = [np_envs.step(x) for x in actions]
    assert data_equivalence(first, second)  # step determinism
    for o, r, term, trunc, inf in first:
        assert envs.observation_space.contains(o) and r.dtype == np.float64 and term.dtype == trunc.dtype == bool
        assert set(inf) == set(info)
    assert first[2][3].all() and not first[3][3].any()  # truncated at 3 steps; NEXT_STEP resets at the 4th
    assert (first[3][1] == 0).all() and (envs.unwrapped.steps == 0).all()
    o1, *_ = envs.step(torch.zeros(3, 4))  # the torch face: fresh tensors every step, on the device
    o2, *_ = envs.step(torch.zeros(3, 4))
    assert o1.data_ptr() != o2.data_ptr() and o1.device == torch.device("cpu")
    with pytest.raises(ValueError, match="env 1, entry 2 is not finite"):
        bad = torch.zeros(3, 4, dtype=torch.float64)
        bad[1, 2] = float("nan")
        envs.step(bad)
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        envs.step(torch.zeros(2, 4))
    envs.close()


def test_what_the_warp_backend_cannot_do_names_the_option(torch):
    with pytest.raises(ValueError, match="eyelet_friction"):
        make_warp(eyelet_friction=0.1)
    with pytest.raises(ValueError, match="render"):
        make_warp(render_mode="rgb_array")
    with pytest.raises(ValueError, match="backend must be"):
        make_c(backend="jax")
    with pytest.raises(ValueError, match="backend='warp'"):
        make_c(device="cpu")
    with pytest.raises(ValueError, match="njmax"):
        make_warp(warp_options={"njmax": 0})


def test_training_configs_check_the_warp_settings():
    from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, load_train_config

    path = TRAIN_CONFIG_DIR / "ppo_bend_warp.yaml"
    cfg = load_train_config(path)
    assert (cfg.vec_env, cfg.device, cfg.policy_device) == ("warp", "cuda", "cuda") and cfg.n_envs > 256
    for overrides, key in (
        ([("device", "gpu")], "device"),
        ([("vec_env", "native")], "device"),  # cuda is the warp backend's
        ([("vec_env", "native"), ("device", "cpu")], "n_envs"),  # 1024 envs need a GPU batch
    ):
        with pytest.raises(ConfigError, match=key):
            load_train_config(path, overrides)


def test_sb3_trains_on_the_warp_backend(torch):
    """SB3's PPO on the warp backend through the training config (vec_env warp, device cpu): the tensors become
    numpy at SB3's boundary, episodes end and are reported (a short run; docs/benchmarks.md has one that learns)."""
    from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, load_train_config
    from ultra_spine_agents.training.trainer import build_model

    overrides = [("device", "cpu"), ("n_envs", 4), ("hyperparams.n_steps", 64), ("hyperparams.batch_size", 64)]
    overrides += [("hyperparams.n_epochs", 1), ("policy_kwargs.net_arch", [16, 16])]
    cfg = load_train_config(TRAIN_CONFIG_DIR / "ppo_bend_warp.yaml", overrides)
    model, venv = build_model(cfg, seed=0)
    model.learn(1024)  # 256 steps of each env: one 250-step episode each
    assert model.num_timesteps == 1024 and len(model.ep_info_buffer) == 4
    assert all(np.isfinite(e["r"]) and e["l"] == 250 for e in model.ep_info_buffer)
    venv.close()


def test_bench_warp_section_runs(torch):
    """`ultra-spine bench --only warp` in miniature: figures for the warp backend, the C engine and PPO on both."""
    from ultra_spine_agents.benchmarks import run_all

    out = run_all.run(0.05, only=["warp"], sizes=[2])
    w = out["warp"]
    assert w["device"] == "cpu" and w["warp"]["2"]["steps_per_s"] > 0 and w["c_engine"]["2"]["steps_per_s"] > 0
    assert w["train"]["warp"]["train_steps_per_s"] > 0 and w["train"]["c_engine"]["train_steps_per_s"] > 0
    names = [r["figure"] for r in out["summary"]]
    assert "warp env_steps_per_s [cpu, N 2]" in names and "C engine env_steps_per_s [N 2]" in names


def test_the_training_streams_of_both_backends_agree_through_the_wrapper_stack(torch):
    """SB3VectorEnv, VecMonitor and VecNormalize over each backend, the same actions, across autoresets: the raw
    observations within float32's reach, the same episode ends, the same normalisation (measured over 520 steps of
    8 envs: raw observations within 7e-5, rewards within 2e-6, normalised observations within 3e-3)."""
    from ultra_spine_agents.benchmarks.bench_warp import compare_streams

    out = compare_streams(n_envs=4, steps=260)
    assert out["episode_ends"] == 4 and out["episode_ends_that_differ"] == 0
    assert out["max_diff_raw_obs"] < 1e-3 and out["max_diff_raw_reward"] < 1e-4
    assert out["max_diff_obs"] < 3e-2 and out["max_diff_reward"] < 1e-4
    assert out["max_diff_obs_rms_mean"] < 1e-5 and out["max_diff_obs_rms_var"] < 1e-5
    a, b = out["ret_rms_var"]
    assert abs(a - b) <= 1e-6 * abs(a)
