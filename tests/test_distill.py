"""Distillation before PPO (DAgger from an expert), the privileged expert, and the paired success test."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from scipy.stats import binomtest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.oracle import episode_oracle
from ultra_spine_agents.controllers.privileged import OracleFeedback, make_privileged
from ultra_spine_agents.evaluation.significance import exact_mcnemar, paired_successes
from ultra_spine_agents.runs import RunFolder
from ultra_spine_agents.training.config import load_train_config, train_config_from_data
from ultra_spine_agents.training.distill import Teacher, discounted_returns, distill, entry_columns
from ultra_spine_agents.training.trainer import build_model, train
from ultra_spine_env.errors import ConfigError, ForwardStaticsError
from ultra_spine_env.vector import UltraSpineVectorEnv

SMALL = [
    ("n_envs", 2),
    ("env_threads", 1),
    ("hyperparams.n_steps", 16),
    ("hyperparams.batch_size", 32),
    ("hyperparams.n_epochs", 1),
    ("policy_kwargs.net_arch", [16, 16]),
    ("eval_episodes", 2),
    ("eval_freq", 500),
    ("checkpoint_freq", 500),
    ("final_eval_episodes", 2),
    ("distill.n_timesteps", 1000),
    ("distill.gradient_steps", 30),
    ("distill.batch_size", 64),
    ("distill.buffer_size", 1000),
    ("distill.expert_share_steps", 500),
    ("n_timesteps", 1032),
]
KWARGS = {"randomization": {"gear_ratio_error": 0.15}}


@pytest.mark.parametrize(("b", "c"), [(8, 19), (0, 5), (12, 12), (1, 0)])
def test_exact_mcnemar_is_the_two_sided_binomial_test_of_the_discordant_pairs(b, c):
    assert exact_mcnemar(b, c) == pytest.approx(binomtest(b, b + c, 0.5).pvalue, rel=1e-12)


def test_paired_successes_count_the_discordant_episodes():
    out = paired_successes([True, True, False, True, False], [True, False, True, False, False])
    assert (out["only_first"], out["only_second"], out["episodes"]) == (2, 1, 5)
    assert out["difference"] == pytest.approx(0.2) and out["mcnemar_p"] == pytest.approx(1.0)
    assert exact_mcnemar(0, 0) == 1.0
    with pytest.raises(ValueError):
        paired_successes([True], [True, False])


def test_discounted_returns_end_at_episode_ends_and_bootstrap_the_rest():
    rewards = np.array([[1.0, 1.0], [1.0, 2.0], [1.0, 3.0]])
    dones = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    out = discounted_returns(rewards, dones, np.array([10.0, 100.0]), 0.5)
    np.testing.assert_allclose(out[:, 0], [1.5, 1.0, 1.0 + 5.0])
    np.testing.assert_allclose(out[:, 1], [1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 100, 2 + 0.5 * 3 + 0.25 * 100, 53.0])


def test_oracle_feedback_drives_to_the_oracle_angles_of_the_drawn_hardware():
    env = gym.make("UltraSpine/Bend-v3", **KWARGS)
    ctrl = make_privileged("oracle_feedback", env)
    obs, _ = env.reset(seed=990003)
    best = np.array(episode_oracle(env).phi)
    start = np.array([True])
    angles = []
    for _ in range(250):
        action, _ = ctrl.predict(obs, None, start)
        start = np.array([False])
        obs, _, _, _, info = env.step(action)
        angles.append(env.unwrapped.spindle_angles)
    # the sway damping moves them about the oracle's angles, by a few mrad
    np.testing.assert_allclose(np.mean(angles[-100:], axis=0), best, atol=5e-3)
    assert info["is_success"]
    nominal = ctrl.target_angles(obs[env.unwrapped.observation_structure["target"]])
    assert np.max(np.abs(best - nominal)) > 0.02  # the hardware's best angles are not the nominal ones
    env.close()
    with pytest.raises(ValueError, match="from_env"):
        OracleFeedback.from_config(env.unwrapped.config).episode_angles(0)


def test_oracle_feedback_takes_the_targets_linearisation_where_the_oracle_angles_have_no_equilibrium(monkeypatch):
    env = gym.make("UltraSpine/Bend-v3", **KWARGS)
    ctrl = make_privileged("oracle_feedback", env)
    obs, _ = env.reset(seed=990003)
    target = obs[env.unwrapped.observation_structure["target"]]
    nominal = ctrl.pinv_jacobian(target)  # at the target's nominal angles (no episode yet)
    ctrl._jac_cache.clear()
    plain = type(ctrl).__mro__[1].pinv_jacobian_at

    def no_equilibrium_at_the_oracle(self, phi0, target):
        if self._current is not None and np.array_equal(phi0, self._current):
            raise ForwardStaticsError("forward statics did not converge")
        return plain(self, phi0, target)

    monkeypatch.setattr(type(ctrl), "pinv_jacobian_at", no_equilibrium_at_the_oracle)
    action, _ = ctrl.predict(obs, None, np.array([True]))  # its first step takes the Jacobian: no raise
    assert np.all(np.isfinite(action))
    ctrl._current = np.array(episode_oracle(env).phi)
    np.testing.assert_allclose(ctrl.pinv_jacobian(target), nominal)
    env.close()


def test_distill_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="distill.teacher"):
        load_train_config("ppo_bend_distill", [("distill.teacher", "no_such_expert")])
    with pytest.raises(ConfigError, match="distill.n_timesteps"):
        load_train_config("ppo_bend_distill", [("distill.n_timesteps", 0)])
    with pytest.raises(ConfigError, match="distill.gradient_steps"):
        load_train_config("ppo_bend_distill", [("distill.gradient_steps", 0)])
    body = {"policy": "MlpPolicy", "n_timesteps": 1000, "n_envs": 1, "normalize": True}
    body["distill"] = {"teacher": "ik_feedback", "n_timesteps": 100}
    with pytest.raises(ConfigError, match="key 'distill'.*algo 'ppo'"):
        train_config_from_data({"UltraSpine/Bend-v3": {**body, "algo": "sac"}})
    assert train_config_from_data({"UltraSpine/Bend-v3": {**body, "algo": "ppo"}}).distill.teacher == "ik_feedback"


def _imitation_error(model, venv, teacher, steps: int = 40) -> float:
    """Mean squared difference of the student's and the teacher's actions along the teacher's own episodes."""
    venv.seed(123)
    obs = venv.reset()
    start = np.ones(venv.num_envs, bool)
    errors = []
    for _ in range(steps):
        raw = venv.get_original_obs()
        expert = teacher.act(raw, start)
        with torch.no_grad():
            student, _ = model.policy.predict(venv.normalize_obs(raw), deterministic=True)
        errors.append(np.mean((student - expert) ** 2))
        obs, _, dones, _ = venv.step(expert)
        start = dones
    return float(np.mean(errors))


def test_distill_regresses_the_actor_on_the_expert_and_writes_the_curve(tmp_path):
    more = [("distill.gradient_steps", 300), ("distill.learning_rate", 1e-3), ("policy_kwargs.net_arch", [64, 64])]
    cfg = load_train_config("ppo_bend_distill", SMALL + more)
    run = RunFolder(tmp_path / "run")
    run.create()
    model, venv = build_model(cfg, run=run)
    inner = venv.venv.venv.venv  # VecNormalize > VecMonitor > SB3VectorEnv > UltraSpineVectorEnv
    teacher = Teacher("oracle_feedback", inner)
    before = _imitation_error(model, venv, teacher)
    steps = distill(cfg, model, venv, run, log=None)
    after = _imitation_error(model, venv, teacher)
    venv.close()
    assert steps == model.num_timesteps == 1000
    assert after < 0.7 * before
    assert model.policy.log_std.detach().numpy() == pytest.approx(np.full(4, -2.0))
    curve = run.curve()
    assert [p["timesteps"] for p in curve] == [500, 1000] and all(p["phase"] == "distill" for p in curve)
    assert curve[-1]["episodes"] == 2


@pytest.fixture(scope="module")
def teacher_run(tmp_path_factory):
    """A tiny PPO run without the history entry, to teach a student that has it (RMA's shape)."""
    path = tmp_path_factory.mktemp("teacher") / "run"
    cfg = load_train_config("ppo_bend", [*SMALL[:10], ("n_timesteps", 64), ("final_eval_episodes", 0)])
    train(cfg, path, progress_bar=False)
    return path


def test_a_policy_teacher_sees_its_own_entries_of_the_students_observation(teacher_run):
    from ultra_spine_agents.controllers.policy import load_policy

    student = UltraSpineVectorEnv(2, "bend", observe_history=4, observe_gear_ratio_error=True, **KWARGS)
    plain = UltraSpineVectorEnv(2, "bend", **KWARGS)
    teacher = Teacher(str(teacher_run), student)
    obs, _ = student.reset(seed=7)
    plain_obs, _ = plain.reset(seed=7)
    cols = entry_columns(plain.observation_structure, student.observation_structure)
    np.testing.assert_array_equal(obs[:, cols], plain_obs)
    expected, _ = load_policy(teacher_run).predict(plain_obs, None, None, True)
    np.testing.assert_allclose(teacher.act(obs, np.ones(2, bool)), np.clip(expected, -1, 1), atol=1e-6)
    with pytest.raises(ConfigError, match="observes .gear_ratio_error.*lacks"):
        entry_columns(student.observation_structure, plain.observation_structure)
    student.close()
    plain.close()


def test_a_distilled_run_trains_on_and_is_evaluated_paired(tmp_path, teacher_run):
    cfg = load_train_config("ppo_bend_distill", [*SMALL, ("distill.teacher", str(teacher_run)), ("n_timesteps", 1512)])
    evaluation = train(cfg, tmp_path / "run", progress_bar=False)
    run = RunFolder(tmp_path / "run")
    assert run.read_status()["status"] == "finished" and run.read_status()["timesteps"] >= 1512
    phases = [p.get("phase") for p in run.curve()]
    assert phases[:2] == ["distill", "distill"] and phases[-1] is None  # then PPO's own rounds
    assert [s for s, _ in run.checkpoints()][0] == 1000  # the distilled model, for --resume
    paired = evaluation["paired"]["ik_feedback"]
    assert paired["episodes"] == 2 and 0.0 <= paired["mcnemar_p"] <= 1.0
    assert evaluation["oracle"]["episodes"] == 2
    assert len(evaluation["successes"]["policy"]) == 2
    from ultra_spine_agents.training.curves import load_run, paired_table

    table = paired_table([load_run(run.path)])
    assert "McNemar" in table[0] and len(table) == 4  # header, rule, the run, a blank line
    assert f"| {paired['only_first']} / {paired['only_second']} |" in table[2]


def test_the_privileged_expert_is_evaluated_paired_like_a_baseline():
    from ultra_spine_agents.evaluation.paired import ControllerSpec, PrivilegedSpec, evaluate_many

    specs = [PrivilegedSpec("privileged", "oracle_feedback"), ControllerSpec("baseline", "ik_open_loop")]
    out = evaluate_many(specs, "UltraSpine/Bend-v3", 2, 990000, KWARGS)
    (expert, expert_eps), (_, open_eps) = out["oracle_feedback"], out["ik_open_loop"]
    assert [r.seed for r in expert_eps] == [r.seed for r in open_eps] == [990000, 990001]
    assert expert["success_rate"] == 1.0  # both targets reachable on their hardware, and reached
    assert expert["orientation_error_rad"]["mean"] < out["ik_open_loop"][0]["orientation_error_rad"]["mean"]
    with pytest.raises(ValueError, match="privileged"):
        PrivilegedSpec("privileged", "ik_feedback")
