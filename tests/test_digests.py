"""Each registered id's behaviour is pinned by its version: a change that moves results fails here until the id's
version is bumped, docs/versions.md's table says why, and the digests are written again
(`python -m ultra_spine_env.digest --write tests/data/env_digests.json`)."""

import json
import re
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import ultra_spine_env
from ultra_spine_env.config import CONFIG_DIR
from ultra_spine_env.digest import differences, env_digest
from ultra_spine_env.env_config import load_env_config

REPO = Path(__file__).resolve().parent.parent
STORED = json.loads((REPO / "tests" / "data" / "env_digests.json").read_text())
HOW = (
    "a change moved this id's results: bump ultra_spine_env.ENV_VERSION, add a row to docs/versions.md's "
    "table saying what changed, and write the digests again (python -m ultra_spine_env.digest --write "
    "tests/data/env_digests.json)"
)


@pytest.fixture(scope="module")
def digests():
    return {env_id: env_digest(env_id) for env_id in ultra_spine_env.ENV_IDS}


@pytest.mark.parametrize("env_id", list(ultra_spine_env.ENV_IDS))
def test_every_id_behaves_as_its_version_recorded(digests, env_id):
    assert env_id in STORED, f"no stored digest of {env_id}: {HOW}"
    assert STORED[env_id]["version"] == ultra_spine_env.ENV_VERSION
    lines = differences(STORED[env_id], digests[env_id])
    assert not lines, f"{env_id}: " + "; ".join(lines[:8]) + f" ({len(lines)} quantities): {HOW}"


def test_the_versions_table_says_what_the_current_version_changed():
    table = (REPO / "docs" / "versions.md").read_text()
    rows = re.findall(r"^\| v(\d+) \|", table, flags=re.M)
    assert str(ultra_spine_env.ENV_VERSION) in rows
    assert int(rows[-1]) == ultra_spine_env.ENV_VERSION  # the newest last


def test_an_older_version_is_deprecated_and_names_the_current_one():
    current = f"UltraSpine/Bend-v{ultra_spine_env.ENV_VERSION}"
    with pytest.raises(gym.error.DeprecatedEnv, match=current):
        gym.make("UltraSpine/Bend-v0")
    with pytest.raises(gym.error.DeprecatedEnv, match=current):
        gym.make_vec("UltraSpine/Bend-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert current in ultra_spine_env.env_id_error("UltraSpine/Bend-v0")
    assert ultra_spine_env.env_id_error(current) is None


def test_a_changed_physics_constant_moves_the_digest(digests, tmp_path):
    """Cable damping 1 % higher: the digest's check of the physics is finer than that."""
    spine = yaml.safe_load((CONFIG_DIR / "spine" / "paper.yaml").read_text())
    spine["damping"] *= 1.01
    path = tmp_path / "paper_damping.yaml"
    path.write_text(yaml.safe_dump(spine))
    env_id = "UltraSpine/Bend-v3"
    lines = differences(digests[env_id], env_digest(env_id, spine=str(path)))
    moved = {line.split(":")[0] for line in lines}
    assert {"obs/vertebra_4", "reward", "info/tip_position_error", "info/max_tension"} <= moved


def test_a_changed_reward_weight_moves_the_digest(digests):
    """Bend's position weight from 10 to 12: the reward and its term move, the physics does not."""
    env_id = "UltraSpine/Bend-v3"
    reward = {**load_env_config("bend").reward, "position": 12.0}
    moved = {line.split(":")[0] for line in differences(digests[env_id], env_digest(env_id, reward=reward))}
    assert moved == {"reward", "info/reward_position"}
