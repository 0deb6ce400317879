"""The spine config: the paper's design numbers, frozen; what a config error says: the file, the key and the value;
a wrong type is called a type error, naming the type expected and the value; a misspelt key, choice,
hyperparameter, reward term, env id or config name gets a "did you mean"."""

import dataclasses

import pytest
import yaml

from ultra_spine_agents.training.config import load_train_config, read_train_config_data
from ultra_spine_env.config import CONFIG_DIR, SpineConfig, did_you_mean, load_spine_config
from ultra_spine_env.env_config import load_env_config
from ultra_spine_env.errors import ConfigError

PAPER = CONFIG_DIR / "spine" / "paper.yaml"


def test_paper_config_holds_design_numbers(paper_cfg):
    c = paper_cfg
    assert (c.n_vertebrae, c.edge_length, c.spacing, c.mass) == (5, 0.20, 0.075, 1.6)
    assert (c.stiffness, c.damping, c.q_min, c.gravity) == (1220.0, 10.0, 200.0, 9.81)
    assert c.cable_model == "segmented"
    assert c.height == pytest.approx(0.2 / 2**0.5)


def test_config_is_frozen(paper_cfg):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper_cfg.mass = 2.0


def _write(tmp_path, **changes):
    data = yaml.safe_load(PAPER.read_text())
    data.update(changes)
    path = tmp_path / "spine.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _refusal(tmp_path, source, **changes) -> tuple[str, object]:
    """(the ConfigError's message, the file it must name) loading the paper config changed by `changes`: written to
    a file of its own, or passed to load_spine_config as overrides (the error then names paper.yaml)."""
    if source == "file":
        path = _write(tmp_path, **changes)
        load = lambda: load_spine_config(path)  # noqa: E731
    else:
        path = PAPER
        load = lambda: load_spine_config("paper", **changes)  # noqa: E731
    with pytest.raises(ConfigError) as err:
        load()
    return str(err.value), path


@pytest.mark.parametrize(
    "source, key, value, words",
    [
        ("file", "mass", -1.0, "out of range"),
        ("file", "spacing", 0.0, "out of range"),
        ("file", "stiffness", 0, "out of range"),
        ("file", "n_vertebrae", 1, "out of range"),
        ("file", "n_vertebrae", 2.5, "type error: expected a whole number (int), got 2.5 (float)"),
        ("file", "mass", "heavy", "type error: expected a number (float), got 'heavy' (str)"),
        ("overrides", "mass", "heavy", "type error: expected a number (float), got 'heavy' (str)"),
        ("file", "cable_model", "knotted", "not one of"),
        ("file", "damping", float("nan"), "finite"),
    ],
)
def test_bad_value_names_file_key_and_value(tmp_path, source, key, value, words):
    msg, path = _refusal(tmp_path, source, **{key: value})
    assert str(path) in msg and f"'{key}'" in msg and words in msg
    if not isinstance(value, float) or value == value:
        assert repr(value) in msg or str(value) in msg
    if words == "out of range":
        assert "type error" not in msg


@pytest.mark.parametrize("source, key, suggestion", [("file", "masss", "mass"), ("overrides", "stifness", "stiffness")])
def test_an_unknown_key_is_named_with_a_did_you_mean(tmp_path, source, key, suggestion):
    msg, path = _refusal(tmp_path, source, **{key: 1.0})
    assert str(path) in msg and f"unknown key(s) ['{key}'] (did you mean '{suggestion}'?)" in msg


def test_a_missing_key_is_named(tmp_path):
    data = yaml.safe_load(PAPER.read_text())
    del data["stiffness"]
    path = tmp_path / "spine.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="'stiffness'.*missing"):
        load_spine_config(path)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="no spine config"):
        load_spine_config(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_spine_config(bad)


def test_replace_validates(paper_cfg):
    assert paper_cfg.replace(n_vertebrae=3).n_vertebrae == 3
    with pytest.raises(ConfigError, match="n_vertebrae"):
        paper_cfg.replace(n_vertebrae=0)
    assert isinstance(paper_cfg.replace(), SpineConfig)


# --- the training config's messages ---------------------------------------------------------------------


def _message(override: tuple[str, object], config: str = "ppo_bend") -> str:
    with pytest.raises(ConfigError) as err:
        load_train_config(config, [override])
    return str(err.value)


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("hyperparams.learning_rate", "abc", "type error: expected a number (float), got 'abc' (str)"),
        ("hyperparams.n_steps", "many", "type error: expected a whole number (int), got 'many' (str)"),
        ("n_envs", "abc", "type error: expected a whole number (int), got 'abc' (str)"),
        ("n_envs", 2.5, "type error: expected a whole number (int), got 2.5 (float)"),
        ("max_minutes", [1], "type error: expected a number (float), got [1] (list)"),
        ("normalize", "yes", "type error: expected true or false, got 'yes' (str)"),
        ("algo", 3, "type error: expected a string, got 3 (int)"),
        ("hyperparams", 3, "type error: expected a mapping of keys, got 3 (int)"),
        ("critic_only", "gear_ratio_error", "type error: expected a list, got 'gear_ratio_error' (str)"),
    ],
)
def test_a_wrong_type_is_named_a_type_error(key, value, expected):
    message = _message((key, value))
    assert expected in message and f"key '{key}'" in message
    assert "out of range" not in message


def test_a_number_out_of_range_is_not_called_a_type_error():
    message = _message(("hyperparams.learning_rate", 5.0))
    assert "out of range" in message and "type error" not in message


@pytest.mark.parametrize(
    "key, value, suggestion",
    [
        ("n_env", 3, "n_envs"),
        ("hyperparams.lerning_rate", 0.1, "learning_rate"),
        ("algo", "ppp", "ppo"),
        ("policy_kwargs.net_arc", [16], "net_arch"),
        ("env_kwargs.randomisation", {"gear_ratio_error": 0.1}, "randomization"),
        ("env_kwargs.randomization.gear_ratio_eror", 0.1, "gear_ratio_error"),
        ("env_kwargs.reward.precison", 1.0, "precision"),
    ],
)
def test_a_misspelt_key_or_value_gets_a_did_you_mean(key, value, suggestion):
    assert f"(did you mean {suggestion!r}?)" in _message((key, value))


def test_did_you_mean_is_silent_for_a_name_like_none_of_the_options():
    assert did_you_mean("zzzz", ["n_envs", "seed"]) == ""
    assert did_you_mean("sede", ["n_envs", "seed"]) == " (did you mean 'seed'?)"


def test_the_env_config_suggests_too():  # the spine config's: test_an_unknown_key_is_named_with_a_did_you_mean
    with pytest.raises(ConfigError, match=r"did you mean 'success_position'\?"):
        load_env_config("bend", succes_position=0.01)


def test_a_misspelt_env_id_in_a_config_file_suggests_the_registered_one(tmp_path):
    ((_, body),) = read_train_config_data("ppo_bend").items()
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"UltraSpine/Bnd-v2": body}))
    with pytest.raises(ConfigError, match=r"did you mean 'UltraSpine/Bend-v3'\?"):
        load_train_config(path)
