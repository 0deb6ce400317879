import gymnasium as gym
import numpy as np
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.action_modes import OffsetController, SpindleOffsetAction
from ultra_spine_agents.controllers.registry import make_baseline


def test_zero_offset_is_the_open_loop_baseline():
    """A zero offset drives the spindles like ik_open_loop."""
    kwargs = {"randomization": {"gear_ratio_error": 0.1}}
    wrapped = SpindleOffsetAction(gym.make("UltraSpine/Bend-v3", **kwargs))
    plain = gym.make("UltraSpine/Bend-v3", **kwargs)
    baseline = make_baseline("ik_open_loop", plain)
    o1, _ = wrapped.reset(seed=4)
    o2, _ = plain.reset(seed=4)
    for _ in range(100):
        o1, r1, *_ = wrapped.step(np.zeros(4, np.float32))
        o2, r2, *_ = plain.step(baseline.predict(o2)[0])
        # The wrapper reads phi* from the float32 observation, the baseline computes it in float64.
        np.testing.assert_allclose(o1, o2, rtol=1e-4, atol=1e-5)
        assert abs(r1 - r2) < 1e-4


def test_offset_moves_the_spindle_target():
    env = SpindleOffsetAction(gym.make("UltraSpine/Bend-v3"), max_offset=0.3)
    obs, _ = env.reset(seed=0, options={"target": (0.0, 0.0)})
    for _ in range(40):
        obs, *_ = env.step(np.array([1.0, -1.0, 0.5, 0.0], np.float32))
    np.testing.assert_allclose(env.unwrapped.spindle_angles, [0.3, -0.3, 0.15, 0.0], atol=1e-9)


class _Const:
    name = "const"

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full(4, 0.5, np.float32), state


def test_offset_controller_drives_the_plain_env():
    env = gym.make("UltraSpine/Bend-v3")
    ctrl = OffsetController(_Const(), env.unwrapped.config, max_offset=0.2)
    obs, _ = env.reset(seed=0, options={"target": (0.0, 0.0)})
    for _ in range(20):
        action, _ = ctrl.predict(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)
    np.testing.assert_allclose(env.unwrapped.spindle_angles, 0.1, atol=1e-9)


def test_load_policy_applies_the_action_mode(tmp_path):
    from stable_baselines3 import PPO

    from ultra_spine_agents.controllers.policy import load_policy

    model = PPO("MlpPolicy", gym.make("UltraSpine/Bend-v3"), n_steps=64, batch_size=32, device="cpu")
    model.save(tmp_path / "model.zip")
    assert not isinstance(load_policy(tmp_path / "model.zip"), OffsetController)
    from ultra_spine_agents.training.config import load_train_config

    # as train writes it (without normalisation: this model has no vecnormalize.pkl)
    config = load_train_config("ppo_bend", [("action_mode", "offset"), ("max_offset", 0.3), ("normalize", False)])
    (tmp_path / "config.yml").write_text(yaml.safe_dump(config.to_file_dict()))
    policy = load_policy(tmp_path / "model.zip")
    assert isinstance(policy, OffsetController)
    obs, _ = gym.make("UltraSpine/Bend-v3").reset(seed=0)
    assert policy.predict(obs)[0].shape == (4,)


def test_zero_residual_is_the_feedback_baseline():
    """FeedbackOffsetAction with a zero action drives the spindles exactly like ik_feedback."""
    from ultra_spine_agents.controllers.action_modes import FeedbackOffsetAction, FeedbackOffsetController

    kwargs = {"randomization": {"gear_ratio_error": 0.15}}
    wrapped = FeedbackOffsetAction(gym.make("UltraSpine/Bend-v3", **kwargs))
    plain = gym.make("UltraSpine/Bend-v3", **kwargs)
    baseline = make_baseline("ik_feedback", plain)
    o1, _ = wrapped.reset(seed=2)
    o2, _ = plain.reset(seed=2)
    for _ in range(150):
        o1, r1, *_ = wrapped.step(np.zeros(4, np.float32))
        o2, r2, *_ = plain.step(baseline.predict(o2)[0])
        np.testing.assert_array_equal(o1, o2)

    # and as a controller of the plain env
    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(4, np.float32), state

    ctrl = FeedbackOffsetController(Zero(), plain.unwrapped.config)
    baseline.reset()
    o, _ = plain.reset(seed=3)
    for _ in range(30):
        a1, _ = ctrl.predict(o)
        a2, _ = baseline.predict(o)
        np.testing.assert_array_equal(a1, a2)
        o, *_ = plain.step(a1)
