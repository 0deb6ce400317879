"""What a config error says: a wrong type is called a type error, naming the type expected and the value; a
misspelt key, choice, hyperparameter, reward term, env id or config name gets a "did you mean"."""

import pytest
import yaml

from ultra_spine_agents.training.config import load_train_config, read_train_config_data
from ultra_spine_env.config import did_you_mean, load_spine_config
from ultra_spine_env.env_config import load_env_config
from ultra_spine_env.errors import ConfigError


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


def test_the_env_and_spine_configs_suggest_too():
    with pytest.raises(ConfigError, match=r"did you mean 'success_position'\?"):
        load_env_config("bend", succes_position=0.01)
    with pytest.raises(ConfigError, match=r"did you mean 'stiffness'\?"):
        load_spine_config("paper", stifness=100.0)
    with pytest.raises(ConfigError, match=r"type error: expected a number \(float\), got 'heavy' \(str\)"):
        load_spine_config("paper", mass="heavy")


def test_a_misspelt_env_id_in_a_config_file_suggests_the_registered_one(tmp_path):
    ((_, body),) = read_train_config_data("ppo_bend").items()
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"UltraSpine/Bnd-v2": body}))
    with pytest.raises(ConfigError, match=r"did you mean 'UltraSpine/Bend-v3'\?"):
        load_train_config(path)
