"""ik_filtered (agents/controllers/filtered.py): the spindle predictor's tables and delay estimate by hand, the
controller against ik_feedback where the delay decides, its settings refused by name; oracle_filtered's delay."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.filtered import IKFiltered, SpindlePredictor
from ultra_spine_agents.controllers.privileged import make_privileged
from ultra_spine_agents.controllers.registry import make_baseline
from ultra_spine_agents.evaluation.episodes import run_episode


def test_the_predictor_tables_split_a_command_over_the_periods_it_acts_in():
    # 10 timesteps per period, a delay of 13. Relative to the last period's start, the command of i periods
    # ago acts on timesteps [13 - 10 i, 23 - 10 i): i = 0 (the last period's own) on [13, 23), none of the
    # last period [0, 10) and all of it still to come; i = 1 on [3, 13): 7 of the 10 timesteps, 3 to come;
    # i = 2 on [-7, 3): 3 of them, done.
    p = SpindlePredictor(n_spindles=1, n_substeps=10, max_step=0.1, delay=13, bound=20)
    np.testing.assert_allclose(p.weights[0], [0.0, 0.7, 0.3])
    np.testing.assert_allclose(p.pending[0], [1.0, 0.3, 0.0])
    # With no delay the last command moves the last period whole and nothing is pending.
    q = SpindlePredictor(1, 10, 0.1, delay=0, bound=20)
    np.testing.assert_allclose(q.weights[0], [1.0, 0.0])
    np.testing.assert_allclose(q.pending[0], 0.0)


def _spindles_with_delay(delay: int, shares: np.ndarray, n: int = 10, max_step: float = 0.1) -> np.ndarray:
    """Spindle angles after each period when share k holds from timestep n k + delay on (hand-worked plant)."""
    per_step = np.zeros(n * (len(shares) + 3))
    for k, s in enumerate(shares):
        per_step[n * k + delay : n * (k + 1) + delay] = s * max_step / n
    return np.concatenate([[0.0], np.cumsum(per_step)[n - 1 :: n]])


@pytest.mark.parametrize("delay", [0, 4, 10, 17])
def test_the_predictor_recovers_a_known_delay_from_the_encoders(delay):
    rng = np.random.default_rng(delay)
    shares = rng.uniform(-1, 1, size=12)
    phi = _spindles_with_delay(delay, shares)
    p = SpindlePredictor(n_spindles=1, n_substeps=10, max_step=0.1, delay=None, bound=20)
    for k, s in enumerate(shares):
        p.observe(np.array([phi[k]]))
        p.command(np.array([s]))
    p.observe(np.array([phi[len(shares)]]))
    assert p.delay == delay
    # What it predicts is where the spindles end once every command given has acted.
    ahead = p.predicted(np.array([phi[len(shares)]]))
    assert ahead[0] == pytest.approx(0.1 * shares.sum(), abs=1e-12)


def test_ik_filtered_beats_ik_feedback_where_the_actuation_delay_decides():
    env = gym.make("UltraSpine/Bend-v3", actuation_delay=0.04)
    seeds = range(5_100_000, 5_100_004)
    feedback = [run_episode(env, make_baseline("ik_feedback", env), s) for s in seeds]
    filtered = [run_episode(env, make_baseline("ik_filtered", env), s) for s in seeds]
    assert sum(r.success for r in filtered) == len(seeds)
    assert np.mean([r.orientation_error for r in filtered]) < np.mean([r.orientation_error for r in feedback])
    env.close()


def test_oracle_filtered_reads_each_episodes_true_delay():
    env = gym.make("UltraSpine/Bend-v3", randomization={"actuation_delay": 0.04})
    expert = make_privileged("oracle_filtered", env)
    obs, _ = env.reset(seed=5)
    expert.predict(obs, episode_start=np.array([True]))
    drawn = float(env.unwrapped.plant.hardware.spine(0).delay)
    assert expert.known_delay == round(drawn / env.unwrapped.design.timestep) > 0
    assert run_episode(env, expert, seed=5).success
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"spindle_gain": 0.0}, r"spindle_gain must be in \(0, 1\], got 0.0"),
        ({"spindle_gain": 1.5}, r"spindle_gain must be in \(0, 1\], got 1.5"),
        ({"delay": -0.01}, r"delay must be in \[0, 0.15\] s, got -0.01"),
        ({"delay": 0.2}, r"delay must be in \[0, 0.15\] s, got 0.2"),
    ],
)
def test_bad_settings_are_named(kwargs, match):
    env = gym.make("UltraSpine/Bend-v3")
    with pytest.raises(ValueError, match=match):
        IKFiltered.from_env(env, **kwargs)
    env.close()
