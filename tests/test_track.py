"""The tracking tasks: the reference, its reachable poses, the observation's preview, the vector env."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_env.rotations import mat_to_quat

TRACK_IDS = ["UltraSpine/Track-v3", "UltraSpine/TrackTwist-v3"]


@pytest.mark.parametrize("env_id", TRACK_IDS)
def test_random_reference_starts_upright_stays_in_the_workspace_and_in_the_spindles_reach(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    w, t = u.config.workspace, u.task
    limit = u.config.track.max_speed_fraction * u.design.max_speed
    for seed in range(4):
        env.reset(seed=seed)
        np.testing.assert_allclose(t.ref_theta[0, 0], 0.0, atol=1e-12)
        assert np.abs(t.ref_theta[0, :, :2]).max() <= w.theta_max * 1.2  # a spline through waypoints in the box
        assert np.abs(t.ref_theta[0, :, 2]).max() <= (w.psi_max * 1.2 if "Twist" in env_id else 0.0)
        speed = np.abs(np.diff(t.ref_phi[0], axis=0)).max() / u.dt
        assert speed <= limit * 1.021  # checked on the spline through the solved knots
        assert 0 < t.reference_scale[0] <= 1.0


def test_reference_poses_are_the_reachable_poses_of_the_reference():
    """Between the knots the interpolated tip pose stays within 0.5 mm and 1 mrad of the reachable pose."""
    env = gym.make("UltraSpine/Track-v3")
    env.reset(seed=1)
    u = env.unwrapped
    t, d = u.task, u.design
    for k in (0, 13, 40, 77, 131, 250):
        phi, (R, p) = d.reachable_pose(t.ref_theta[0, k])
        assert np.linalg.norm(p[-1] - t.refs_p[0, k, 0]) < 5e-4
        q_ref = mat_to_quat(R[-1])  # the reachable pose's tip: its error against the reference is the rotation
        e = t.refs_E[0, k, 0] @ q_ref
        assert 2 * np.arctan2(np.linalg.norm(e[1:]), abs(e[0])) < 1e-3
        np.testing.assert_allclose(t.ref_phi[0, k], phi, atol=5e-3)


def test_bend_and_return_is_the_fixed_profile():
    env = gym.make("UltraSpine/Track-v3", track={"profile": "bend_and_return", "bend_amplitude": 0.1})
    env.reset(seed=0)
    t = env.unwrapped.task
    time = np.arange(251) * 0.02
    np.testing.assert_allclose(t.ref_theta[0, :251, 0], 0.1 * np.sin(np.pi * time / 5.0) ** 2, atol=1e-12)
    np.testing.assert_allclose(t.ref_theta[0, :, 1:], 0.0)
    env.reset(seed=5)
    np.testing.assert_allclose(env.unwrapped.task.ref_theta[0, :251, 0], 0.1 * np.sin(np.pi * time / 5.0) ** 2)


def test_observation_holds_the_reference_now_and_its_preview():
    env = gym.make("UltraSpine/Track-v3")
    obs, _ = env.reset(seed=2)
    u = env.unwrapped
    s, t = u.observation_structure, u.task
    for k in range(1, 30):
        obs, _, _, _, info = env.step(env.action_space.sample())
        np.testing.assert_allclose(obs[s["target"]], t.ref_theta[0, k], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(obs[s["target_spindle_angles"]], t.ref_phi[0, k], rtol=1e-6, atol=1e-7)
        ahead = [t.ref_phi[0, k + round(dt / 0.02)] for dt in (0.1, 0.2, 0.4)]
        np.testing.assert_allclose(obs[s["preview_spindle_angles"]], np.concatenate(ahead), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(info["target"], t.ref_theta[0, k])


def test_waypoints_as_a_reset_option():
    env = gym.make("UltraSpine/Track-v3")
    _, info = env.reset(seed=0, options={"target": [[0.05, 0.0], [0.0, 0.05]]})
    np.testing.assert_allclose(env.unwrapped.task.waypoints_value[0], [[0.05, 0.0, 0.0], [0.0, 0.05, 0.0]])
    with pytest.raises(ValueError, match="waypoints"):
        env.reset(options={"target": [[0.1, 0.2, 0.3, 0.4]]})


def test_vector_track_env_follows_the_same_references():
    from ultra_spine_env.vector import UltraSpineVectorEnv

    n = 3
    kw = {"randomization": {"gear_ratio_error": 0.1}}
    venv = UltraSpineVectorEnv(n, "track", max_episode_steps=30, threads=2, **kw)
    singles = [gym.make("UltraSpine/Track-v3", max_episode_steps=30, **kw) for _ in range(n)]
    vo, _ = venv.reset(seed=4)
    so = [e.reset(seed=4 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vo, np.stack(so), rtol=0, atol=1e-12)
    a = np.random.default_rng(0).uniform(-1, 1, (65, n, 4)).astype(np.float32)
    pending = np.zeros(n, bool)
    for k in range(65):
        vo, vr, vt, vtr, _ = venv.step(a[k])
        for i, e in enumerate(singles):
            o, r, te, tr = (
                (*e.reset(), 0.0, False, False)[:1] + (0.0, False, False) if pending[i] else e.step(a[k, i])[:4]
            )
            np.testing.assert_allclose(vo[i], o, rtol=0, atol=1e-12)
            assert abs(vr[i] - r) < 1e-12 and (vt[i], vtr[i]) == (te, tr)
            pending[i] = te or tr


def test_tracking_evaluation_reports_errors_along_the_run():
    import math

    from ultra_spine_agents.controllers.registry import make_baseline
    from ultra_spine_agents.evaluation.paired import ControllerSpec, evaluate_many

    kwargs = {"max_episode_steps": 40}
    out = evaluate_many([ControllerSpec("baseline", "ik_open_loop")], "UltraSpine/Track-v3", 1, 5, kwargs)
    summary, results = out["ik_open_loop"]
    (r,) = results
    assert r.oracle is None  # no static oracle for a moving reference
    assert 0.0 < r.rms_position_error <= r.max_position_error
    assert r.rms_orientation_error <= r.max_orientation_error
    assert summary["rms_position_error_m"]["mean"] == pytest.approx(r.rms_position_error)
    assert math.isfinite(summary["max_orientation_error_rad"]["mean"])
    # the same episode stepped by hand: RMS and largest of the per-step errors
    env = gym.make("UltraSpine/Track-v3", **kwargs)
    ctrl = make_baseline("ik_open_loop", env)
    obs, _ = env.reset(seed=5)
    errors = []
    done, start = False, np.array([True])
    while not done:
        action, _ = ctrl.predict(obs, None, start, True)
        start = np.array([False])
        obs, _, term, trunc, info = env.step(action)
        errors.append(info["tip_position_error"])
        done = term or trunc
    assert r.rms_position_error == pytest.approx(math.sqrt(np.mean(np.square(errors))))
    assert r.max_position_error == pytest.approx(max(errors))
