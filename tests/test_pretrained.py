"""The shipped controllers load with their normalisation stats and action mode, and behave as pinned on fixed
episodes of their own env (tests/data/pretrained_pins.json; after retraining a shipped policy, or a change meant
to move its results: python -m ultra_spine_agents.evaluation.pins --write tests/data/pretrained_pins.json)."""

import json
from pathlib import Path

import pytest
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.action_modes import FeedbackOffsetController, OffsetController
from ultra_spine_agents.controllers.policy import SB3Policy, load_policy
from ultra_spine_agents.evaluation import pins
from ultra_spine_agents.runs import shipped_policies

PRETRAINED = Path(__file__).resolve().parent.parent / "agents" / "pretrained"
FOLDERS = sorted(d for d in PRETRAINED.iterdir() if (d / "model.zip").is_file())
PINS = Path(__file__).resolve().parent / "data" / "pretrained_pins.json"
STORED = json.loads(PINS.read_text())
HOW = (
    "a shipped policy's episodes moved: if the change is meant to move them (a retrained policy, a new env "
    "version), write the pins again (python -m ultra_spine_agents.evaluation.pins --write "
    "tests/data/pretrained_pins.json)"
)


@pytest.fixture(scope="module")
def current_pins():
    return pins.pins()


def test_both_set_point_ids_and_tracking_have_a_shipped_controller():
    env_ids = {pins.policy_env(d.name)[0] for d in FOLDERS}
    assert env_ids >= {"UltraSpine/Bend-v3", "UltraSpine/BendTwist-v3", "UltraSpine/Track-v3"}


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda d: d.name)
def test_shipped_controller_loads_with_its_action_mode_and_evaluation(folder):
    ((env_id, body),) = yaml.safe_load((folder / "config.yml").read_text()).items()
    assert (folder / "vecnormalize.pkl").is_file()
    assert sum(p.stat().st_size for p in folder.iterdir()) < 5e6  # a few MB at most
    policy = load_policy(folder / "model.zip")
    mode = body.get("action_mode", "speed")
    expected = {
        "speed": SB3Policy,
        "offset": OffsetController,
        "feedback_offset": FeedbackOffsetController,
        "filtered_offset": FeedbackOffsetController,
    }[mode]
    assert isinstance(policy, expected)  # loaded through the action mode it was trained with
    saved = json.loads((folder / "evaluation.json").read_text())
    assert saved["env_id"] == env_id  # the evaluation shipped beside it is of its own env
    assert saved["controllers"]["policy"]["episodes"] == saved["episodes"] > 0


def test_every_shipped_policy_is_pinned():
    assert sorted(STORED) == shipped_policies(), HOW


@pytest.mark.parametrize("name", shipped_policies())
def test_shipped_policy_behaves_as_pinned(current_pins, name):
    got = current_pins[name]
    assert all(e["steps"] == 250 and not e["diverged"] for e in got["episodes"])
    lines = pins.differences(STORED.get(name, {}), got)
    assert not lines, f"{name}: " + "; ".join(lines[:8]) + f" ({len(lines)} differences): {HOW}"


def test_the_pins_see_bends_position_weight_and_nothing_else_moves(current_pins):
    """Bend's position weight 12 instead of 10 (the policy's own env kwargs otherwise): the same episodes, the
    same errors, other returns."""
    _, env_kwargs = pins.policy_env("bend")
    reward = {**env_kwargs.get("reward", {}), "position": 12.0}
    seeds = pins.SEEDS[:2]
    changed = pins.policy_pin("bend", seeds, reward=reward)
    pinned = {**current_pins["bend"], "episodes": [e for e in current_pins["bend"]["episodes"] if e["seed"] in seeds]}
    lines = pins.differences(pinned, changed)
    assert lines and {line.split(": ")[1].split(" ")[0] for line in lines} == {"return"}, lines
