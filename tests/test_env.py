"""One suite over every registered id (dm_control's suite_test, Gymnasium's test_mujoco_v5)."""

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ultra_spine_env
from ultra_spine_env.config import CONFIG_DIR
from ultra_spine_env.errors import ConfigError

IDS = list(ultra_spine_env.ENV_IDS)
SET_POINT_IDS = [i for i in IDS if "Track" not in i]


@pytest.fixture(params=IDS)
def env(request):
    e = gym.make(request.param)
    yield e
    e.close()


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_checkers(env_id):
    gym_check_env(gym.make(env_id).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def test_spaces_and_registration(env):
    assert env.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    size = 87 if "Track" in env.spec.id else 75  # 4 x 13 vertebrae, 4 + 3 + 4, 6 + 6 errors; a preview: 12 more
    assert env.observation_space.dtype == np.float32 and env.observation_space.shape == (size,)
    assert env.unwrapped.observation_structure.size == size
    assert env.spec.max_episode_steps is None  # no TimeLimit: the task ends its episodes itself
    assert env.unwrapped.task.episode_steps == 250 and env.unwrapped.dt == pytest.approx(0.02)


def test_reward_is_the_sum_of_its_terms_and_obs_are_fresh(env):
    obs, info = env.reset(seed=3)
    previous = obs
    for _ in range(60):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 5
        assert reward == sum(terms)
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert not np.shares_memory(obs, previous)
        for key in ("tip_orientation_error", "tip_position_error", "is_success"):
            assert key in info
        assert info["motor_torque"].shape == (4,)
        previous = obs


def test_neutral_reset_holds_still_for_five_seconds(env):
    env.reset(seed=0, options={"start": "neutral"})
    u = env.unwrapped
    u.physics.forward()
    nodes0 = u.physics.node_positions()
    for _ in range(250):
        env.step(np.zeros(4, np.float32))
    assert np.max(np.linalg.norm(u.physics.node_positions() - nodes0, axis=-1)) < 1e-4


def test_ik_reset_starts_at_rest_in_equilibrium(env):
    env.reset(seed=1, options={"start": "ik"})
    u = env.unwrapped
    lin, ang = u.physics.vertebra_velocities()
    assert np.abs(lin).max() < 1e-6 and np.abs(ang).max() < 1e-6
    assert np.any(np.abs(u.spindle_angles) > 0.01)
    R0, p0 = u.physics.vertebra_poses()
    u.physics.step(200)
    assert np.abs(u.physics.vertebra_poses()[1] - p0).max() < 1e-5  # it was an equilibrium


@pytest.mark.parametrize("env_id", SET_POINT_IDS)
def test_reset_with_a_given_target(env_id):
    env = gym.make(env_id)
    target = (0.05, -0.02, 0.01) if "Twist" in env_id else (0.05, -0.02, 0.0)
    obs, info = env.reset(seed=0, options={"target": target})
    np.testing.assert_allclose(info["target"], target)
    np.testing.assert_allclose(obs[56:59], target, rtol=1e-6)
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": (0.1,)})
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"start": "sideways"})


@pytest.mark.parametrize("env_id", SET_POINT_IDS)
def test_targets_are_sampled_in_the_documented_workspace(env_id):
    u = gym.make(env_id).unwrapped
    w = u.config.workspace
    rng = np.random.default_rng(0)
    for _ in range(50):
        t = u.sample_target(rng)
        assert np.all(np.abs(t[:2]) <= w.theta_max)
        assert abs(t[2]) <= (w.psi_max if u.config.task == "bend_twist" else 0.0)
    # The corners of the workspace are feasible for the exact inverse statics.
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sp in (-1, 1):
                u.design.inverse.solve(sx * w.theta_max, sy * w.theta_max, sp * w.psi_max)


def test_twist_spindle_twists_about_the_axis():
    env = gym.make("UltraSpine/BendTwist-v3")
    env.reset(seed=0, options={"target": (0, 0, 0)})
    for _ in range(50):
        env.step(np.array([0, 0, 1, 0], np.float32))
    R, p = env.unwrapped.physics.vertebra_poses()
    yaw = np.arctan2(R[-1][1, 0], R[-1][0, 0])
    assert abs(yaw) > 0.1
    assert np.linalg.norm(p[-1][:2]) < 0.02


@pytest.mark.parametrize("spindle, direction", [(0, (1, 0)), (1, (-1, 0)), (2, (0, -1)), (3, (0, 1))])
def test_column_spindle_bends_toward_its_column(spindle, direction):
    env = gym.make("UltraSpine/Bend-v3")
    env.reset(seed=0, options={"target": (0, 0)})
    a = np.zeros(4, np.float32)
    a[spindle] = 1.0
    for _ in range(40):
        env.step(a)
    _, p = env.unwrapped.physics.vertebra_poses()
    tip = p[-1][:2]
    assert tip @ np.array(direction, float) > 0.02  # moved > 2 cm toward the column
    assert abs(tip @ np.array(direction[::-1], float)) < 0.005


def test_rgb_render():
    env = gym.make("UltraSpine/Bend-v3", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 1
    env.close()


def test_divergence_terminates_and_reset_recovers(env):
    env.reset(seed=0)
    u = env.unwrapped
    u.physics.data.qvel[:] = np.nan
    obs, reward, terminated, truncated, info = env.step(np.zeros(4, np.float32))
    assert terminated and info["diverged"] and np.all(np.isfinite(obs)) and np.isfinite(reward)
    obs, _ = env.reset(seed=1)
    obs, _, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert not terminated and not info["diverged"]


def test_overload_terminates(tmp_path):
    data = yaml.safe_load((CONFIG_DIR / "spine" / "paper.yaml").read_text())
    data["tension_limit"] = 60.0  # below the upright saddle tensions of the routed spine
    spine = tmp_path / "weak.yaml"
    spine.write_text(yaml.safe_dump(data))
    env = gym.make("UltraSpine/Bend-v3", spine=str(spine))
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert terminated and info["overload"] and info["max_tension"] > 60.0


def test_spindle_travel_is_enforced_and_reported(env):
    env.reset(seed=0, options={"target": (0, 0, 0)})
    u = env.unwrapped
    for _ in range(120):
        _, _, term, _, info = env.step(np.array([1, 0, 0, 0], np.float32))
        if term:
            break
    assert u.spindle_angles[0] == pytest.approx(u.actuation.travel[0, 1])
    assert info["spindle_at_limit"][0]


def test_bad_actions_raise(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[1\]"):
        env.step(np.array([0, np.nan, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="dtype"):
        env.step(np.array(["a", "b", "c", "d"]))


def test_out_of_range_actions_are_clipped_to_the_unit_box(env):
    """A step with 7.0 (and -7.0) on every spindle is the step with 1.0 (-1.0), bit for bit."""
    out = {}
    for a in (7.0, 1.0, -7.0, -1.0, 0.5):
        env.reset(seed=0)
        obs, reward, *_ = env.step(np.full(4, a, np.float32))
        out[a] = (obs, reward, env.unwrapped.spindle_angles.copy())
    for big, edge in ((7.0, 1.0), (-7.0, -1.0)):
        for x, y in zip(out[big], out[edge]):
            np.testing.assert_array_equal(x, y)
    assert np.all(out[1.0][2] > out[0.5][2]) and np.all(out[0.5][2] > 0)  # the edge is not where any action lands


def test_env_overrides_are_validated():
    from ultra_spine_env.errors import ConfigError

    with pytest.raises(ConfigError, match="gear_ratio_error"):
        gym.make("UltraSpine/Bend-v3", randomization={"gear_ratio_error": -0.1})
    with pytest.raises(ConfigError, match="unknown key"):
        gym.make("UltraSpine/Bend-v3", rewardz={})


def test_gear_ratio_error_changes_the_hardware_only():
    env = gym.make("UltraSpine/Bend-v3", randomization={"gear_ratio_error": 0.1}).unwrapped
    env.reset(seed=0)
    G_hw = env.hardware.G
    assert not np.allclose(G_hw, env.actuation.G)
    np.testing.assert_array_equal(G_hw == 0, env.actuation.G == 0)
    nz = env.actuation.G != 0
    assert np.abs(G_hw[nz] / env.actuation.G[nz] - 1).max() <= 0.1


def test_scaled_tip_errors_are_the_errors_in_threshold_units_through_tanh():
    env = gym.make("UltraSpine/Bend-v3", observe_scaled_errors=True)
    s = env.unwrapped.observation_structure
    obs, _ = env.reset(seed=4)
    for _ in range(3):
        obs, *_ = env.step(np.array([1.0, -1.0, 0.5, 0.0], np.float32))
    cfg = env.unwrapped.config
    rot, pos = obs[s["tip_rotation_error"]], obs[s["tip_position_error"]]
    expected = np.tanh(np.concatenate([rot / cfg.success_orientation, pos / cfg.success_position]))
    np.testing.assert_allclose(obs[s["tip_error_scaled"]], expected, rtol=1e-6, atol=1e-7)  # float32
    assert env.observation_space.shape == (
        gym.make("UltraSpine/Bend-v3", observe_scaled_errors=False).observation_space.shape[0] + 6,
    )


def test_precision_term_known_answer():
    env = gym.make("UltraSpine/Bend-v3", reward={"precision": 2.0})
    vec = gym.make_vec(
        "UltraSpine/Bend-v3", num_envs=1, vectorization_mode="vector_entry_point", reward={"precision": 2.0}
    )
    env.reset(seed=5)
    vec.reset(seed=5)
    for _ in range(4):
        _, _, _, _, info = env.step(np.array([0.3, 0.0, -0.2, 0.1], np.float32))
        _, _, _, _, vinfo = vec.step(np.array([[0.3, 0.0, -0.2, 0.1]], np.float32))
    e = info["tip_orientation_error"] / 0.02 + info["tip_position_error"] / 0.005
    assert info["reward_precision"] == pytest.approx(2.0 * np.exp(-e), rel=1e-12)
    assert vinfo["reward_precision"][0] == pytest.approx(info["reward_precision"], rel=1e-12)
    assert type(info["reward_precision"]) is float  # as the other terms, not a numpy scalar


def test_precision_worst_term_pays_for_the_worse_error_in_threshold_units():
    from ultra_spine_agents.controllers.registry import make_baseline

    kw = {"reward": {"precision_worst": 2.0}, "randomization": {"gear_ratio_error": 0.15}}
    env = gym.make("UltraSpine/Bend-v3", **kw)
    vec = gym.make_vec("UltraSpine/Bend-v3", num_envs=1, vectorization_mode="vector_entry_point", **kw)
    drive = make_baseline("ik_open_loop", env)
    obs, _ = env.reset(seed=0)
    vec.reset(seed=0)
    rotation_worse = []
    for _ in range(40):  # on the way to the target, each error is the worse one at some steps
        action, _ = drive.predict(obs, None, None, True)
        obs, _, _, _, info = env.step(action)
        _, _, _, _, vinfo = vec.step(action[None])
        rot, pos = info["tip_orientation_error"] / 0.02, info["tip_position_error"] / 0.005
        rotation_worse.append(rot > pos)
        assert info["reward_precision_worst"] == pytest.approx(2.0 * np.exp(-max(rot, pos)), rel=1e-12)
        assert vinfo["reward_precision_worst"][0] == info["reward_precision_worst"]  # bit for bit
    assert type(info["reward_precision_worst"]) is float
    assert any(rotation_worse) and not all(rotation_worse)


def test_spindle_correction_is_the_least_squares_correction_of_the_tip_error():
    env = gym.make("UltraSpine/Bend-v3", observe_spindle_correction=True, randomization={"gear_ratio_error": 0.15})
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.5, -0.3, 0.2, 0.1], np.float32))
    u, s = env.unwrapped, env.unwrapped.observation_structure
    task = u.task
    J = u.design.tip_jacobian(task.target_phi[0], task.target_pose(0), 4.0)  # (rotation, 4 * position) per rad
    singular = np.linalg.svd(J, compute_uv=False)
    assert singular.min() >= 0.15 * singular.max()  # no direction truncated at this target: plain least squares
    e = np.concatenate([obs[s["tip_rotation_error"]], 4.0 * obs[s["tip_position_error"]]]).astype(float)
    expected = np.linalg.lstsq(J, e, rcond=None)[0]
    np.testing.assert_allclose(obs[s["spindle_correction"]], expected, rtol=1e-5, atol=1e-6)  # float32
    assert env.observation_space.shape[0] == gym.make("UltraSpine/Bend-v3").observation_space.shape[0] + 4


def test_spindle_correction_is_refused_for_tracking_with_the_key_named():
    with pytest.raises(ConfigError, match="observe_spindle_correction"):
        gym.make("UltraSpine/Track-v3", observe_spindle_correction=True)


def test_correction_integral_sums_the_spindle_correction_over_the_gated_steps():
    env = gym.make(
        "UltraSpine/Bend-v3",
        observe_spindle_correction=True,
        observe_correction_integral=True,
        randomization={"gear_ratio_error": 0.15},
    )
    u = env.unwrapped
    s, dt, motor = u.observation_structure, u.dt, u.design.layout.motor
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs[s["correction_integral"]], 0.0)  # nothing at the reset
    expected, gated = np.zeros(4), [False, False]
    for _ in range(150):  # ik_open_loop's commands: the tip comes within the gate and rests off the target
        phi, target_phi = obs[s["spindle_angles"]].astype(float), obs[s["target_spindle_angles"]].astype(float)
        a = np.clip((target_phi - phi) / (motor.max_speed * dt), -1.0, 1.0).astype(np.float32)
        obs, _, _, _, info = env.step(a)
        inside = info["tip_orientation_error"] < 3 * 0.02 and info["tip_position_error"] < 3 * 0.005
        gated[inside] = True
        if inside:  # the correction of this step's error, times the control period [s]
            error = u.task.quantities(*u.plant.reading().tip_pose, u.core.state.steps)["tip_errors"][0]
            expected += (u.task.correction_map[0] @ error) * dt
        np.testing.assert_allclose(obs[s["correction_integral"]], expected, rtol=1e-5, atol=1e-7)  # float32
    assert gated == [True, True]  # both branches ran: outside the gate (on the way) and inside it
    assert np.abs(expected).max() > 0.01  # the gear ratios leave a correction that keeps growing [rad s]
    obs, _ = env.reset(seed=6)
    np.testing.assert_array_equal(obs[s["correction_integral"]], 0.0)  # a new episode starts from zero
    assert env.observation_space.shape[0] == gym.make("UltraSpine/Bend-v3").observation_space.shape[0] + 8
    with pytest.raises(ConfigError, match="observe_correction_integral"):
        gym.make("UltraSpine/Track-v3", observe_correction_integral=True)


def test_gear_ratio_error_entry_is_the_episodes_drawn_drum_ratios():
    env = gym.make("UltraSpine/Bend-v3", observe_gear_ratio_error=True, randomization={"gear_ratio_error": 0.15})
    u = env.unwrapped
    s = u.observation_structure
    G = u.design.actuation.G
    assert s.size == gym.make("UltraSpine/Bend-v3").observation_space.shape[0] + np.count_nonzero(G) == 75 + 16
    seen = []
    for seed in (4, 5):
        obs, _ = env.reset(seed=seed)
        G_hw = u.hardware.G
        expected = np.array([G_hw[r, c] / G[r, c] - 1.0 for r, c in zip(*np.nonzero(G))])  # row order
        np.testing.assert_array_equal(obs[s["gear_ratio_error"]], expected.astype(np.float32))
        assert np.all(np.abs(expected) <= 0.15) and np.abs(expected).max() > 0.05
        for _ in range(3):  # the hardware of the episode: it does not change while it runs
            obs, *_ = env.step(np.full(4, 0.3, np.float32))
            np.testing.assert_array_equal(obs[s["gear_ratio_error"]], expected.astype(np.float32))
        seen.append(expected)
    assert not np.allclose(seen[0], seen[1])  # a reset draws new hardware
    obs, _ = gym.make("UltraSpine/Bend-v3", observe_gear_ratio_error=True).reset(seed=4)
    np.testing.assert_array_equal(obs[s["gear_ratio_error"]], 0.0)  # no error drawn: nominal ratios


def test_last_action_entry_and_action_rate_term_known_answer():
    env = gym.make("UltraSpine/Bend-v3", observe_last_action=True, reward={"action_rate": 0.5})
    s = env.unwrapped.observation_structure
    obs, info = env.reset(seed=6)
    np.testing.assert_array_equal(obs[s["last_action"]], 0.0)
    assert info["reward_action_rate"] == 0.0
    actions = [[0.4, -0.2, 1.7, 0.0], [0.1, -0.2, 0.5, -0.6], [0.1, -0.2, 0.5, -0.6]]
    previous = np.zeros(4)
    for a in actions:
        obs, _, _, _, info = env.step(np.array(a, np.float32))
        clipped = np.clip(np.array(a, np.float32).astype(float), -1.0, 1.0)  # 1.7 is applied as 1
        np.testing.assert_array_equal(obs[s["last_action"]], clipped.astype(np.float32))
        assert info["reward_action_rate"] == pytest.approx(-0.5 * np.mean((clipped - previous) ** 2), rel=1e-12)
        previous = clipped
    assert info["reward_action_rate"] == 0.0  # the same command twice: no change, no cost
    obs, info = env.reset(seed=7)  # a new episode starts from zeros again
    np.testing.assert_array_equal(obs[s["last_action"]], 0.0)
    _, _, _, _, info = env.step(np.full(4, 0.5, np.float32))
    assert info["reward_action_rate"] == pytest.approx(-0.5 * 0.25, rel=1e-12)
    assert env.observation_space.shape[0] == gym.make("UltraSpine/Bend-v3").observation_space.shape[0] + 4


def test_is_tracking_id_follows_the_env_config():
    assert [ultra_spine_env.is_tracking_id(i) for i in IDS] == ["Track" in i for i in IDS]
    # gym.make's overrides count: a set-point id made to follow a reference is a tracking env, and back
    assert ultra_spine_env.is_tracking_id("UltraSpine/Bend-v3", {"task": "track"})
    assert not ultra_spine_env.is_tracking_id("UltraSpine/Track-v3", {"task": "bend"})


def test_cubic_action_curve_turns_a_spindle_at_the_cube_of_the_action():
    cubic = gym.make("UltraSpine/Bend-v3", action_curve="cubic")
    linear = gym.make("UltraSpine/Bend-v3")
    cubic.reset(seed=8)
    linear.reset(seed=8)
    for a in ([0.5, -0.5, 1.0, 0.0], [-1.0, 0.25, 0.5, 0.75]):
        a = np.array(a, np.float32)
        _, _, _, _, info_c = cubic.step(a)
        _, _, _, _, info_l = linear.step(a.astype(float) ** 3)  # 0.5 -> 0.125 of max_speed: exact in binary
        np.testing.assert_array_equal(info_c["spindle_angles"], info_l["spindle_angles"])
    with pytest.raises(ConfigError, match="action_curve"):
        gym.make("UltraSpine/Bend-v3", action_curve="square")


def test_the_task_owns_the_episodes_length_in_both_faces():
    """One owner: the env config's episode_duration, through the task; the single env truncates itself (no TimeLimit
    wrapper) and the vector env at the same step; gym.make's max_episode_steps can only shorten it."""
    from ultra_spine_env.vector import UltraSpineVectorEnv

    env = gym.make("UltraSpine/Bend-v3", episode_duration=0.2)  # 10 control periods
    venv = UltraSpineVectorEnv(2, "bend", episode_duration=0.2)
    env.reset(seed=0)
    venv.reset(seed=0)
    a = np.zeros(4, np.float32)
    for k in range(10):
        _, _, terminated, truncated, _ = env.step(a)
        _, _, vterminated, vtruncated, _ = venv.step(np.zeros((2, 4), np.float32))
        assert truncated == (k == 9) and not terminated
        assert vtruncated.tolist() == [k == 9] * 2 and not vterminated.any()
    short = gym.make("UltraSpine/Bend-v3", max_episode_steps=3)
    short.reset(seed=0)
    assert [short.step(a)[3] for _ in range(3)] == [False, False, True]
    with pytest.raises(ConfigError, match="track.duration is now episode_duration"):
        gym.make("UltraSpine/Track-v3", track={"duration": 4.0})
