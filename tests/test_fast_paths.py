"""The fast paths of the statics, physics and env against the plain computations they replace."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401  (registers the ids)
from ultra_spine_env.physics import SpinePhysics
from ultra_spine_env.rotations import exp_map, log_map, mat_to_quat_batch, quat_error_matrix
from ultra_spine_env.statics import ForwardStatics, InverseStatics
from ultra_spine_env.statics.forward import _exp_rows
from ultra_spine_env.tasks import tip_errors


@pytest.mark.parametrize("cable_model", ["segmented", "routed"])
def test_analytic_jacobian_matches_finite_differences(paper_cfg, cable_model):
    fs = ForwardStatics(paper_cfg, cable_model)
    sol = InverseStatics(paper_cfg, cable_model, "exact").solve(0.1, -0.05, 0.03)
    rng = np.random.default_rng(0)
    n_c = len(sol.rest_lengths)
    stiffness = paper_cfg.stiffness * (1 + rng.uniform(-0.1, 0.1, n_c))
    mass = paper_cfg.mass * (1 + rng.uniform(-0.1, 0.1, paper_cfg.n_vertebrae - 1))
    upright = fs.neutral()
    cases = [
        (sol.R, sol.p, sol.rest_lengths, None, None),  # at an equilibrium
        (*upright, sol.rest_lengths, None, None),  # away from it
        (sol.R, sol.p, sol.rest_lengths + 0.01 * rng.standard_normal(n_c), stiffness, mass),  # some cables slack
    ]
    for R, p, rest, k, m in cases:
        r, J = fs.residual_jacobian(R, p, rest, k, m)
        np.testing.assert_allclose(r, fs.residual(R, p, rest, k, m).ravel(), rtol=0, atol=1e-11)
        J_fd = fs.jacobian_fd(R, p, rest, k, m)
        assert np.abs(J - J_fd).max() < 1e-8 * np.abs(J).max()


def test_exp_rows_equals_exp_map():
    rng = np.random.default_rng(1)
    for scale in (0.0, 1e-12, 1e-5, 1e-3, 0.3, 2.0):
        r = rng.standard_normal((4, 3)) * scale
        np.testing.assert_allclose(_exp_rows(r), exp_map(r), rtol=0, atol=1e-15)


@pytest.mark.parametrize("env_id", list(ultra_spine_env.ENV_IDS))
def test_advance_is_the_plain_loop_bit_for_bit(env_id):
    """advance(n) reuses the last call's position stage; it must equal the plain loop that recomputes it:
    n x (mj_step1, cable law, mj_step2), then mj_step1 and the law, also after the state was changed."""
    env = gym.make(env_id, randomization={"damping_spread": 0.5}).unwrapped
    env.reset(seed=0, options={"start": "ik"})
    ph = env.physics
    m = ph.model
    ref = SpinePhysics(ph.spine)  # the same model, its own data and law
    ref.set_cable_stiffness(ph.cable_stiffness())
    ref.set_cable_damping(ph.cable_damping())
    mujoco.mj_copyData(ref.data, m, ph.data)
    rng = np.random.default_rng(0)
    rest = ph.rest_lengths()
    n = env.plant.n_substeps
    for k in range(40):
        if k == 20:  # a change of the state between calls: advance must start over
            ref.data.qvel[1] = ph.data.qvel[1] = 0.01
        ctrl = rest + rng.normal(0.0, 0.002, rest.shape)
        ref.set_rest_lengths(ctrl)
        mujoco.mj_step1(m, ref.data)
        for _ in range(n):
            ref.apply_cable_law()
            mujoco.mj_step2(m, ref.data)
            mujoco.mj_step1(m, ref.data)
        ref.apply_cable_law()
        ph.set_rest_lengths(ctrl)
        ph.advance(n)
        for field in ("qpos", "qvel", "ten_length", "xpos", "xmat", "site_xpos", "time", "ctrl"):
            np.testing.assert_array_equal(getattr(ph.data, field), getattr(ref.data, field), err_msg=field)
        np.testing.assert_array_equal(ph.cable_tensions(), ref.cable_tensions())


def test_tip_errors_through_quaternions_equal_the_log_map_of_the_rotation_matrices():
    """The tip errors (quaternions, elementwise) against the plain computation: the rotation vector of R_ref R_tip^T
    (`log_map`) and the centroids' difference, for two references each, near and far (up to pi)."""
    rng = np.random.default_rng(2)
    for scale in (1e-9, 1e-4, 0.3, 3.0):
        R_tip = exp_map(rng.standard_normal((6, 3)))
        R_ref = np.einsum("nkij,njl->nkil", exp_map(scale * rng.standard_normal((6, 2, 3))), R_tip)
        p_tip, p_ref = rng.standard_normal((6, 3)), rng.standard_normal((6, 2, 3))
        E = quat_error_matrix(mat_to_quat_batch(R_ref))
        rot, pos, errors, f_rot, f_pos = tip_errors(mat_to_quat_batch(R_tip), p_tip, E, p_ref)
        for i in range(6):
            for k, (angle, dist) in enumerate(((rot, pos), (f_rot, f_pos))):
                rotvec = log_map(R_ref[i, k] @ R_tip[i].T)
                np.testing.assert_allclose(np.linalg.norm(rotvec), angle[i], rtol=1e-9, atol=1e-12)
                assert dist[i] == pytest.approx(np.linalg.norm(p_ref[i, k] - p_tip[i]), rel=1e-15)
            np.testing.assert_allclose(errors[i, :3], log_map(R_ref[i, 0] @ R_tip[i].T), rtol=1e-9, atol=1e-12)
            np.testing.assert_array_equal(errors[i, 3:], p_ref[i, 0] - p_tip[i])
