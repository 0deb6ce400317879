"""The sensor model: each observed quantity measured in its own units, with its noise, latency and rate, the
velocities estimated from the measured poses; success, reward and infos from the true state; the `lab` fault
preset; bad sensor or preset input named."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401  (registers the ids)
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.vector import UltraSpineVectorEnv

ENV = "UltraSpine/Bend-v3"
MOVE = np.array([0.6, -0.4, 0.3, -0.2], np.float32)


def _run(steps: int, **kwargs):
    """(observations, the true qpos after each step (n, 4, 7), infos) of an env moving its spindles."""
    env = gym.make(ENV, **kwargs)
    u = env.unwrapped
    obs, info = env.reset(seed=4)
    out, true, infos = [obs], [u.plant.reading().qpos[0].copy()], [info]
    for _ in range(steps):
        obs, _, _, _, info = env.step(MOVE)
        out.append(obs)
        true.append(u.plant.reading().qpos[0].copy())
        infos.append(info)
    return u, np.array(out), np.array(true), infos


def _vertebrae(u, obs):
    """The observed vertebrae (n, 4, 13) of observations (n, size)."""
    s = u.observation_structure
    return obs[:, s["vertebra_1"].start : s["vertebra_4"].stop].reshape(len(obs), 4, 13)


def test_exact_sensors_observe_the_true_state():
    u, obs, true, _ = _run(5)
    v = _vertebrae(u, obs)
    np.testing.assert_allclose(v[:, :, :3], true[:, :, :3], atol=1e-7)  # float32 of the true centroids


def test_a_pose_sensors_noise_has_its_std():
    u, obs, true, _ = _run(300, sensors={"pose": {"position_std": 1e-3, "orientation_std": 2e-3}})
    v = _vertebrae(u, obs)
    err = v[:, :, :3] - true[:, :, :3]
    assert np.std(err) == pytest.approx(1e-3, rel=0.1)
    # the orientation: a small rotation of 2 mrad per axis, so the quaternion's vector part moves by 1 mrad per axis
    q_meas, q_true = v[:, :, 3:7].astype(float), true[:, :, 3:]
    dot = np.abs(np.sum(q_meas * q_true, -1)).clip(max=1.0)
    angle = 2 * np.arccos(dot)  # each vertebra's rotation from the true to the measured orientation
    assert np.sqrt(np.mean(angle**2)) == pytest.approx(2e-3 * np.sqrt(3), rel=0.15)


def test_a_latency_of_one_control_period_shows_the_last_steps_pose():
    u, obs, true, _ = _run(20, sensors={"pose": {"latency": 0.02}})
    v = _vertebrae(u, obs)
    np.testing.assert_allclose(v[1:, :, :3], true[:-1, :, :3], atol=1e-7)  # step k sees step k - 1
    np.testing.assert_allclose(v[0, :, :3], true[0, :, :3], atol=1e-7)  # before any sample: the start state


def test_half_a_period_of_latency_interpolates_between_the_steps():
    u, obs, true, _ = _run(20, sensors={"pose": {"latency": 0.01}})
    v = _vertebrae(u, obs)
    np.testing.assert_allclose(v[2:, :, :3], 0.5 * (true[2:, :, :3] + true[1:-1, :, :3]), atol=1e-7)


def test_a_rate_below_the_control_rate_holds_each_sample():
    u, obs, true, _ = _run(12, sensors={"pose": {"rate": 25.0, "position_std": 1e-4}})  # a sample every 40 ms
    v = _vertebrae(u, obs)[:, :, :3]
    for k in range(0, 12, 2):
        np.testing.assert_array_equal(v[k + 1], v[k])  # held, its noise too
        assert np.abs(v[k] - true[k, :, :3]).max() < 6e-4  # the sample of the even step
    assert not np.array_equal(v[2], v[0])


def test_the_velocity_estimate_is_the_finite_difference_of_the_measured_poses():
    sensors = {"velocity": {"estimator": "poses", "cutoff": 1e4}}  # cutoff far above 50 Hz: no filtering to speak of
    u, obs, true, _ = _run(30, sensors=sensors)
    v = _vertebrae(u, obs)
    diff = (true[1:, :, :3] - true[:-1, :, :3]) / u.dt
    np.testing.assert_allclose(v[1:, :, 7:10], diff, atol=2e-5)
    assert np.abs(diff).max() > 1e-3  # it moved
    _, obs_f, _, _ = _run(30, sensors={"velocity": {"estimator": "poses", "cutoff": 2.0}})  # 2 Hz: a slow filter
    assert np.abs(_vertebrae(u, obs_f)[1:6, :, 7:10]).max() < 0.5 * np.abs(diff[:5]).max()


def test_success_and_the_reward_read_the_true_state():
    noisy = {"pose": {"position_std": 0.01, "orientation_std": 0.02}}
    u_exact, obs_exact, _, info_exact = _run(40)
    u, obs, _, info = _run(40, sensors=noisy)
    for a, b in zip(info_exact, info):
        assert a["tip_orientation_error"] == pytest.approx(b["tip_orientation_error"], abs=1e-12)
        assert a["is_success"] == b["is_success"]
    s = u.observation_structure["tip_position_error"]
    assert np.abs(obs[:, s] - obs_exact[:, s]).max() > 1e-3  # what the controller sees is the measurement


def test_the_vector_env_measures_as_the_single_env():
    sensors = {"pose": {"position_std": 1e-3, "latency": 0.013, "rate": 70.0}, "spindles": {"std": 1e-3}}
    venv = UltraSpineVectorEnv(3, "bend", sensors=sensors, threads=2)
    singles = [gym.make(ENV, sensors=sensors) for _ in range(3)]
    vo, _ = venv.reset(seed=9)
    for i, e in enumerate(singles):
        np.testing.assert_allclose(vo[i], e.reset(seed=9 + i)[0], atol=1e-12)
    for _ in range(10):
        vo = venv.step(np.tile(MOVE, (3, 1)))[0]
        for i, e in enumerate(singles):
            np.testing.assert_allclose(vo[i], e.step(MOVE)[0], atol=1e-12)


def test_the_lab_preset_lays_its_keys_under_the_ones_given():
    u = gym.make(ENV, faults="lab").unwrapped
    c = u.config
    assert c.faults == "lab" and c.eyelet_friction == 0.15 and c.randomization.gear_ratio_error == 0.15
    assert c.sensors.pose.position_std == 5e-4 and c.sensors.pose.rate == 100.0 and c.sensors.spindles.std == 1e-3
    assert c.sensors.velocity.estimator == "poses" and c.randomization.actuation_delay == 0.04
    mine = gym.make(ENV, faults="lab", randomization={"gear_ratio_error": 0.05}, sensors={"pose": {"latency": 0.0}})
    c = mine.unwrapped.config
    assert c.randomization.gear_ratio_error == 0.05 and c.randomization.eyelet_friction_spread == 0.5
    assert c.sensors.pose.latency == 0.0 and c.sensors.pose.position_std == 5e-4


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"faults": "labb"}, r"unknown fault preset 'labb' \(did you mean 'lab'\?\)"),
        ({"sensors": {"pose": {"position_std": -1e-3}}}, r"sensors\.pose\.position_std.*out of range"),
        ({"sensors": {"pose": {"latency": -0.01}}}, r"sensors\.pose\.latency.*out of range"),
        ({"sensors": {"spindles": {"rate": 0.0}}}, r"sensors\.spindles\.rate.*out of range, expected \(0"),
        (
            {"sensors": {"camera": {"std": 0.1}}},
            r"sensors\.camera'?: unknown key\(s\) \['camera'\]; expected keys are \['pose'",
        ),
        ({"randomization": {"actuation_delay": 2.0}}, r"randomization\.actuation_delay.*out of range"),
        ({"randomization": {"observation_noise": 0.001}}, r"observation_noise is gone.*sensors\.pose\.position_std"),
    ],
)
def test_bad_sensor_and_fault_input_is_named(kwargs, words):
    with pytest.raises(ConfigError, match=words):
        gym.make(ENV, **kwargs)


def test_the_warp_backend_refuses_the_sensor_model_by_name():
    pytest.importorskip("mujoco_warp")
    with pytest.raises(ValueError, match="backend='warp' has no sensor model"):
        UltraSpineVectorEnv(2, "bend", backend="warp", device="cpu", sensors={"spindles": {"std": 1e-3}})
