import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.baselines import IKFeedback, IKOpenLoop
from ultra_spine_agents.controllers.registry import BASELINES, make_baseline
from ultra_spine_agents.evaluation.episodes import run_episode
from ultra_spine_agents.evaluation.paired import evaluate
from ultra_spine_env.rotations import log_map

IDS = list(ultra_spine_env.ENV_IDS)
COLUMN_IDS = [env_id for env_id in IDS if "Prototype" not in env_id]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("name", sorted(BASELINES))
def test_predict_has_the_sb3_interface(env_id, name):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    ctrl = make_baseline(name, env)
    action, state = ctrl.predict(obs)
    assert action.shape == (4,) and action.dtype == np.float32 and state is None
    assert env.action_space.contains(action)
    batch, _ = ctrl.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))
    assert batch.shape == (2, 4)


@pytest.mark.parametrize("env_id", COLUMN_IDS)
def test_open_loop_reaches_the_target_on_nominal_hardware(env_id):
    env = gym.make(env_id)
    result = run_episode(env, make_baseline("ik_open_loop", env), seed=5)
    assert result.success and result.orientation_error < 0.02 and result.position_error < 0.005


def test_open_loop_misses_on_the_prototype_even_on_nominal_hardware():
    # The prototype's routed cables share a spindle's turn among the gaps they span, so one set of
    # angles fitted to the rest lengths cannot place every gap (docs/paper.md, the layouts).
    env = gym.make("UltraSpine/BendPrototype-v3")
    results = [run_episode(env, make_baseline("ik_open_loop", env), seed=seed) for seed in (5, 6, 7)]
    assert not any(result.success for result in results)
    assert max(result.orientation_error for result in results) > 0.03


def test_open_loop_misses_with_gear_ratio_error_and_feedback_corrects():
    kwargs = {"randomization": {"gear_ratio_error": 0.15}}
    env = gym.make("UltraSpine/Bend-v3", **kwargs)
    open_loop, _ = evaluate(make_baseline("ik_open_loop", env), "UltraSpine/Bend-v3", 4, env_kwargs=kwargs)
    feedback, _ = evaluate(make_baseline("ik_feedback", env), "UltraSpine/Bend-v3", 4, env_kwargs=kwargs)
    assert open_loop["success_rate"] < 0.9
    assert feedback["orientation_error_rad"]["median"] < open_loop["orientation_error_rad"]["median"]


def test_open_loop_target_angles_come_from_the_exact_ik_fit():
    env = gym.make("UltraSpine/Bend-v3")
    ctrl = IKOpenLoop.from_env(env)
    u = env.unwrapped
    target = np.array([0.1, -0.05, 0.0])
    sol = u.design.inverse.solve(*target)
    np.testing.assert_allclose(ctrl.target_angles(target), u.design.actuation.fit_angles(sol.rest_lengths))


def test_unknown_controller():
    with pytest.raises(ValueError, match="unknown controller"):
        make_baseline("pid", gym.make("UltraSpine/Bend-v3"))


def test_feedback_jacobian_matches_finite_differences_of_forward_statics():
    env = gym.make("UltraSpine/Bend-v3")
    ctrl = IKFeedback.from_config(env.unwrapped.config, cutoff=0.0)
    target = np.array([0.08, -0.05, 0.0])
    P = ctrl.pinv_jacobian(target)
    design = ctrl.design
    phi0 = ctrl.target_angles(target)
    _, (R0, p0) = design.reachable_pose(target)
    dphi = np.array([0.004, -0.003, 0.002, 0.001])  # [rad]
    R, p = design.equilibrium(phi0 + dphi, init=(R0, p0))
    moved = np.concatenate([log_map(R[-1] @ R0[-1].T), ctrl.position_weight * (p[-1] - p0[-1])])
    np.testing.assert_allclose(P @ moved, dphi, atol=2e-4)  # J+ undoes J for a small move


@pytest.mark.parametrize("name", ["ik_open_loop", "ik_feedback", "ik_adaptive"])
def test_baselines_invert_a_cubic_action_curve(name):
    """On an env whose speed is the action's cube, a baseline commands the cube roots of its speeds, so its
    spindles move as on the linear env, up to the float32 action's rounding (without the inversion a
    half-speed command would turn them at an eighth)."""
    kwargs = {"randomization": {"gear_ratio_error": 0.15}}
    envs = [gym.make("UltraSpine/Bend-v3", action_curve=curve, **kwargs) for curve in ("linear", "cubic")]
    controllers = [make_baseline(name, env) for env in envs]
    assert [c.action_curve for c in controllers] == ["linear", "cubic"]
    obs = [env.reset(seed=21)[0] for env in envs]
    for _ in range(40):  # the approach: speeds between rest and full
        infos = []
        for k, (env, controller) in enumerate(zip(envs, controllers)):
            obs[k], _, _, _, info = env.step(controller.predict(obs[k])[0])
            infos.append(info)
        np.testing.assert_allclose(infos[1]["spindle_angles"], infos[0]["spindle_angles"], rtol=0, atol=1e-5)


def test_the_sway_damping_scales_with_the_spines_sway_period():
    """0.03 s on the paper's spine (its 1.9 Hz sway), exactly; on the rated spine the paper's frequency over its
    own times 0.03 s; given explicitly, as given."""
    from ultra_spine_agents.controllers.baselines import SWAY_DAMPING, lowest_sway_frequency, sway_damping_for

    paper = gym.make("UltraSpine/Bend-v3").unwrapped.design
    rated = gym.make("UltraSpine/Bend-v3", spine="rated").unwrapped.design
    assert sway_damping_for(paper) == SWAY_DAMPING == 0.03
    f_paper, f_rated = lowest_sway_frequency(paper), lowest_sway_frequency(rated)
    assert 1.85 < f_paper < 1.95 and f_rated > f_paper  # the rated spine's stiffer saddles
    assert sway_damping_for(rated) == pytest.approx(0.03 * f_paper / f_rated)
    env = gym.make("UltraSpine/Bend-v3", spine="rated")
    assert make_baseline("ik_feedback", env).sway_damping == pytest.approx(0.03 * f_paper / f_rated)
    assert BASELINES["ik_feedback"].from_env(env, sway_damping=0.05).sway_damping == 0.05
