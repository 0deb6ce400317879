"""The springs' rating in evaluation: an episode's share of steps with a cable over its rating is what the
env's `info["over_rating"]` says step by step, and a rating above every tension gives 0."""

import gymnasium as gym
import numpy as np
import pytest
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.registry import make_baseline
from ultra_spine_agents.evaluation.episodes import run_episode, summarize
from ultra_spine_env.config import resolve_config

ENV = "UltraSpine/Bend-v3"


def _recount(env: gym.Env, name: str, seed: int) -> tuple[float, float]:
    """The two shares counted by hand from the infos of the same episode."""
    controller = make_baseline(name, env)
    controller.reset()
    obs, _ = env.reset(seed=seed)
    any_over, cables_over, steps, n_cables = 0, 0, 0, 0
    while True:
        action, _ = controller.predict(obs, None, np.array([steps == 0]), True)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        any_over += bool(info["over_rating"].any())
        cables_over += int(info["over_rating"].sum())
        n_cables = info["over_rating"].size
        if terminated or truncated:
            return any_over / steps, cables_over / (steps * n_cables)


@pytest.mark.parametrize("name", ["ik_open_loop", "ik_feedback"])
def test_the_over_rating_shares_are_the_infos_counted(name):
    env = gym.make(ENV, randomization={"gear_ratio_error": 0.15})
    result = run_episode(env, make_baseline(name, env), seed=11, oracle=False)
    assert (result.over_rating_steps, result.over_rating_cable_steps) == pytest.approx(_recount(env, name, 11))
    # Table 3's springs (31.3 N) are below the tensions that hold the spine up: most steps are over.
    assert result.over_rating_steps > 0.5 and 0.0 < result.over_rating_cable_steps <= 1.0
    summary = summarize([result])
    assert summary["over_rating_steps"]["mean"] == pytest.approx(result.over_rating_steps)


def test_springs_rated_above_every_tension_are_never_over(tmp_path):
    spine = yaml.safe_load(resolve_config("paper", "spine").read_text())
    (tmp_path / "strong.yaml").write_text(yaml.safe_dump({**spine, "spring_ratings": {"vertical": 1e3, "saddle": 1e3}}))
    env = gym.make(ENV, spine=str(tmp_path / "strong.yaml"))
    result = run_episode(env, make_baseline("ik_feedback", env), seed=3, oracle=False)
    assert result.over_rating_steps == 0.0 and result.over_rating_cable_steps == 0.0
