"""A policy carries its env: `load_policy`, `evaluate` and `record` take the env id and env kwargs from the policy's
run config unless told otherwise, refuse a contradicting env naming both, and refuse a policy whose observation
normalisation is missing; `load_sb3` gives plain SB3 code the model with its `VecNormalize`."""

import json
import shutil

import numpy as np
import pytest

from ultra_spine_agents.cli.main import main as ultra_spine
from ultra_spine_agents.controllers.policy import check_policy_env, load_policy, policy_env
from ultra_spine_agents.evaluation.paired import DEFAULT_ENV_ID, ControllerSpec, env_for_policies
from ultra_spine_agents.runs import PRETRAINED_DIR, RunFolder
from ultra_spine_env import current_env_id
from ultra_spine_env.errors import CheckpointError


def _config(name: str) -> tuple[str, dict]:
    return RunFolder(PRETRAINED_DIR / name).read_config()


def _spec(source) -> ControllerSpec:
    return ControllerSpec("policy", str(source))


@pytest.mark.parametrize("name", ["bend", "bend_twist", "track"])
def test_a_shipped_policy_names_the_env_of_its_run_config(name):
    trained_id, body = _config(name)
    env = policy_env(name)
    assert env.trained_env_id == trained_id
    assert env.env_id == current_env_id(trained_id)  # a policy trained on an older version runs on the current
    expected = {k: v for k, v in body["env_kwargs"].items() if k != "reward"}  # the reward shapes training only
    assert env.env_kwargs == expected and expected["randomization"] == {"gear_ratio_error": 0.15}
    assert load_policy(name).env == env


def test_a_zip_without_a_run_config_has_no_env(tmp_path):
    shutil.copy(PRETRAINED_DIR / "bend" / "model.zip", tmp_path / "model.zip")
    assert policy_env(tmp_path / "model.zip") is None
    assert env_for_policies([_spec(tmp_path / "model.zip")]) == (DEFAULT_ENV_ID, {})


def test_the_env_defaults_to_the_policys():
    assert env_for_policies([_spec("track")])[0].startswith("UltraSpine/Track-")
    env_id, kwargs = env_for_policies([_spec("bend_twist"), ControllerSpec("baseline", "ik_feedback")])
    assert env_id == policy_env("bend_twist").env_id and kwargs == policy_env("bend_twist").env_kwargs
    assert env_for_policies([ControllerSpec("baseline", "ik_feedback")]) == (DEFAULT_ENV_ID, {})


def test_given_kwargs_are_laid_over_the_policys_and_may_restate_them():
    trained = policy_env("bend")
    env_id, kwargs = env_for_policies([_spec("bend")], trained.env_id, {"randomization": {"gear_ratio_error": 0.15}})
    assert (env_id, kwargs) == (trained.env_id, trained.env_kwargs)
    _, kwargs = env_for_policies([_spec("bend")], None, {"reward": {"success": 1.0}})  # the reward: not a conflict
    assert kwargs == {**trained.env_kwargs, "reward": {"success": 1.0}}


def test_a_contradicting_env_id_is_refused_naming_both():
    with pytest.raises(ValueError) as err:
        env_for_policies([_spec("bend")], "UltraSpine/BendTwist-v3")
    message = str(err.value)
    assert "UltraSpine/BendTwist-v3" in message and _config("bend")[0] in message and "policy bend" in message


def test_contradicting_kwargs_are_refused_naming_the_key_and_both_values():
    with pytest.raises(ValueError) as err:
        env_for_policies([_spec("bend")], None, {"randomization": {"gear_ratio_error": 0.3}})
    assert "randomization.gear_ratio_error=0.3 (the policy's: 0.15)" in str(err.value)
    with pytest.raises(ValueError, match=r"randomization.stiffness_spread=0.2 \(the policy's: 0.0\)"):
        env_for_policies([_spec("bend")], None, {"randomization": {"stiffness_spread": 0.2}})  # a default changed


def test_force_env_runs_a_policy_on_other_hardware_on_purpose():
    _, kwargs = env_for_policies([_spec("bend")], None, {"randomization": {"gear_ratio_error": 0.3}}, force=True)
    assert kwargs["randomization"] == {"gear_ratio_error": 0.3}


def test_an_older_version_of_the_policys_id_is_the_same_env():
    trained = policy_env("bend")
    older = trained.env_id.rpartition("-v")[0] + "-v1"
    check_policy_env("bend", trained, older)  # no error: -v1 is the current id's older version


def test_policies_trained_on_different_envs_are_evaluated_apart():
    with pytest.raises(ValueError, match="trained on different envs.*evaluate them apart"):
        env_for_policies([_spec("bend"), _spec("bend_twist")])
    env_id, _ = env_for_policies([_spec("bend"), _spec("bend_twist")], "UltraSpine/Bend-v3", force=True)
    assert env_id == "UltraSpine/Bend-v3"  # on purpose: one env for both


def test_load_policy_checks_a_given_env():
    with pytest.raises(CheckpointError, match="contradicts policy bend"):
        load_policy("bend", "UltraSpine/Track-v3")
    assert load_policy("bend", env_kwargs={"randomization": {"gear_ratio_error": 0.15}}).env == policy_env("bend")


def test_a_run_without_its_normalisation_statistics_is_refused(tmp_path):
    run = tmp_path / "bend"
    shutil.copytree(PRETRAINED_DIR / "bend", run)
    (run / "vecnormalize.pkl").unlink()
    with pytest.raises(CheckpointError, match="normalize: true.*statistics are missing"):
        load_policy(run)


def test_evaluate_runs_a_policy_on_its_env_without_flags(tmp_path):
    out = tmp_path / "eval.json"
    assert (
        ultra_spine(["evaluate", "--policy", "bend_twist", "--episodes", "1", "--no-progress", "--json", str(out)]) == 0
    )
    report = json.loads(out.read_text())
    trained = policy_env("bend_twist")
    assert report["env_id"] == trained.env_id and report["env_kwargs"] == trained.env_kwargs


@pytest.mark.parametrize("command", ["evaluate", "record"])
def test_evaluate_and_record_refuse_a_contradicting_env_with_status_2(command, tmp_path, capsys):
    args = [command, "--policy", "bend_twist", "--env", "UltraSpine/Bend-v3", "--episodes", "1"]
    with pytest.raises(SystemExit) as exit_:
        ultra_spine(args + (["--out", str(tmp_path / "r.rrd")] if command == "record" else []))
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "contradicts policy bend_twist" in err and "UltraSpine/Bend-v3" in err and "--force-env" in err
    assert not (tmp_path / "r.rrd").exists()


def test_record_help_does_not_call_policy_repeatable(capsys):
    with pytest.raises(SystemExit):
        ultra_spine(["record", "--help"])
    help_text = capsys.readouterr().out
    assert "repeatable" not in help_text and "--policy" in help_text
    with pytest.raises(SystemExit):
        ultra_spine(["evaluate", "--help"])
    assert "repeatable" in capsys.readouterr().out


def test_every_policy_in_evaluates_help_resolves_outside_the_checkout(tmp_path, monkeypatch, capsys):
    from ultra_spine_agents.runs import resolve_policy

    monkeypatch.chdir(tmp_path)
    for command in ("evaluate", "record"):
        with pytest.raises(SystemExit):
            ultra_spine([command, "--help"])
        words = capsys.readouterr().out.split()
        for i, word in enumerate(words[:-1]):
            if word == "--policy" and not words[i + 1].isupper():  # an example, not the metavar
                assert resolve_policy(words[i + 1]).is_file()


def test_load_sb3_gives_the_model_and_its_normalisation():
    from ultra_spine_agents.training.loading import load_sb3

    model, venv = load_sb3("bend")
    policy = load_policy("bend")
    assert venv.norm_obs and not venv.training
    obs = venv.reset()
    raw = venv.get_original_obs()
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        assert np.allclose(action[0], policy.predict(raw[0])[0], atol=1e-6)  # the same actions from raw obs
        obs, _, _, _ = venv.step(action)
        raw = venv.get_original_obs()
    venv.close()


def test_load_sb3_of_an_offset_policy_wraps_its_action_mode():
    from ultra_spine_agents.controllers.action_modes import SpindleOffsetAction
    from ultra_spine_agents.training.loading import load_sb3

    _, body = _config("track")
    assert body["action_mode"] == "offset"
    _, venv = load_sb3("track")
    assert venv.env_is_wrapped(SpindleOffsetAction) == [True]
    venv.close()
