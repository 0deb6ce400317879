import mujoco
import numpy as np
import pytest

from ultra_spine_env.checks import hold_drift
from ultra_spine_env.model import vertebra_inertia
from ultra_spine_env.physics import SpinePhysics
from ultra_spine_env.statics import InverseStatics

POSES = [(0.0, 0.0, 0.0), (0.2, -0.1, 0.0), (-0.15, 0.2, 0.2), (0.0, 0.0, -0.2)]


@pytest.fixture(scope="module", params=["segmented", "routed"])
def setup(request, paper_cfg):
    return SpinePhysics.from_config(paper_cfg, request.param), InverseStatics(paper_cfg, request.param)


def test_every_element_is_named_and_each_actuator_drives_its_own_tendon(setup):
    physics, _ = setup
    m = physics.model
    for name, tid, aid in zip(physics.cable_names, physics.tendon_ids, physics.actuator_ids):
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, tid) == name
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, aid) == f"spring_{name}"
        assert m.actuator_trnid[aid, 0] == tid
    assert m.nbody == 1 + physics.cfg.n_vertebrae
    assert m.njnt == physics.cfg.n_vertebrae - 1  # the base is welded
    for i in range(m.nsite):
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i)


def test_tendon_paths_follow_the_cable_paths(setup):
    physics, _ = setup
    m = physics.model
    for cable, tid in zip(physics.spine.cables, physics.tendon_ids):
        adr, num = m.tendon_adr[tid], m.tendon_num[tid]
        sites = [m.wrap_objid[adr + k] for k in range(num)]
        assert sites == [physics.site_ids[v, j] for v, j in cable.path]


def test_centre_of_mass_at_the_node_centroid(setup):
    physics, _ = setup
    m = physics.model
    np.testing.assert_allclose(m.body_ipos[physics.body_ids], 0.0)
    np.testing.assert_allclose(m.body_mass[physics.body_ids], physics.cfg.mass)
    np.testing.assert_allclose(m.body_inertia[physics.body_ids[1]], vertebra_inertia(physics.cfg))
    physics.forward()
    nodes = physics.node_positions()
    _, p = physics.vertebra_poses()
    np.testing.assert_allclose(nodes.mean(axis=1), p, atol=1e-15)


@pytest.mark.parametrize("pose", POSES)
def test_mujoco_holds_the_ik_pose(setup, pose):
    physics, ik = setup
    sol = ik.solve(*pose)
    out = hold_drift(physics, sol, seconds=2.0)
    assert out["tension_error_N"] < 1e-6
    assert out["hold_drift_m"] < 1e-4
    assert not out["diverged"]


def test_slack_cable_pushes_nothing_even_while_shortening(setup):
    physics, ik = setup
    sol = ik.solve(0, 0, 0)
    rest = sol.rest_lengths.copy()
    rest[0] = sol.lengths[0] + 0.01  # 1 cm slack
    physics.set_rest_lengths(rest)
    physics.set_vertebra_poses(sol.R, sol.p)
    physics.data.qvel[physics.qvel_adr[0] + 2] = -0.5  # vertebra 1 moves down: cable 0 shortens
    physics.forward()
    assert physics.cable_velocities()[0] < 0
    assert physics.cable_tensions()[0] == 0.0
    assert np.all(physics.cable_tensions() >= 0.0)


def test_taut_cable_tension_includes_damping(setup):
    physics, ik = setup
    sol = ik.solve(0, 0, 0)
    physics.set_rest_lengths(sol.rest_lengths)
    physics.set_vertebra_poses(sol.R, sol.p)
    physics.data.qvel[physics.qvel_adr[0] + 2] = 0.01  # vertebra 1 rises: its verticals lengthen
    physics.forward()
    k, b = physics.cfg.stiffness, physics.cfg.damping
    expected = k * (physics.cable_lengths() - sol.rest_lengths) + b * physics.cable_velocities()
    np.testing.assert_allclose(physics.cable_tensions(), np.maximum(expected, 0.0), atol=1e-9)
