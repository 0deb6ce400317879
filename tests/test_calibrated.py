"""The model-based controllers on a hardware file: a calibrated design, and one robot pinned across episodes."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.controllers.calibrated import CalibratedDesign
from ultra_spine_agents.controllers.registry import make_baseline
from ultra_spine_agents.identify.fit import equilibrium_tip
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.hardware_file import HardwareSpec, pinned_kwargs, save
from ultra_spine_env.rotations import log_map

RANDOM = {"gear_ratio_error": 0.15, "stiffness_spread": 0.1, "mass_spread": 0.1}


@pytest.fixture(scope="module")
def drawn():
    env = gym.make("UltraSpine/Bend-v3", randomization=RANDOM)
    obs, info = env.reset(seed=2)
    u = env.unwrapped
    return u.design, HardwareSpec.from_hardware(u.hardware, u.design), obs


def test_the_nominal_file_changes_nothing(drawn):
    design, _, _ = drawn
    calibrated = CalibratedDesign(design, HardwareSpec.nominal(design))
    target = np.array([0.1, -0.05, 0.0])
    phi, pose = calibrated.reachable_pose(target)
    phi0, pose0 = design.reachable_pose(target)
    np.testing.assert_allclose(phi, phi0, atol=1e-6)
    np.testing.assert_allclose(pose[1], pose0[1], atol=1e-7)
    J, J0 = calibrated.tip_jacobian(phi0, pose0), design.tip_jacobian(phi0, pose0)
    np.testing.assert_allclose(J, J0, rtol=1e-9, atol=1e-12)


def test_the_calibrated_angles_put_that_robot_at_the_target(drawn):
    design, spec, _ = drawn
    calibrated = CalibratedDesign(design, spec)
    for target in ([0.1, -0.05, 0.0], [-0.08, 0.12, 0.0]):
        target = np.array(target)
        phi, _ = calibrated.reachable_pose(target)
        _, goal = design.reachable_pose(target)
        errors = {}
        for name, angles in (("calibrated", phi), ("nominal", design.reachable_pose(target)[0])):
            R, p = equilibrium_tip(design, spec, angles)
            # each error over its success threshold (20 mrad, 5 mm)
            errors[name] = np.hypot(
                np.linalg.norm(p - goal[1][-1]) / 0.005, np.linalg.norm(log_map(goal[0][-1] @ R.T)) / 0.02
            )
        assert errors["calibrated"] < 0.5 * errors["nominal"], errors


def test_pinning_a_drawn_robot_reproduces_its_episode_and_keeps_it(drawn, tmp_path):
    design, spec, obs_drawn = drawn
    path = save(spec, tmp_path / "robot.json", design)
    for hardware in (str(path), spec, spec.to_hardware()):  # a file, a HardwareSpec, a Hardware value
        env = gym.make("UltraSpine/Bend-v3", hardware=hardware)
        obs, _ = env.reset(seed=2)  # the seed that drew it: the same episode
        np.testing.assert_allclose(obs, obs_drawn, rtol=0, atol=1e-9)
        env.reset(seed=99)
        np.testing.assert_array_equal(env.unwrapped.hardware.G, spec.G)
        np.testing.assert_array_equal(env.unwrapped.physics.cable_stiffness(), spec.stiffness)


def test_pinned_offsets_and_delay_take_effect(drawn):
    design, spec, _ = drawn
    shifted = spec.with_changes(rest_offset=np.full(len(spec.stiffness), 1e-3), delay=0.02)
    env = gym.make("UltraSpine/Bend-v3", **pinned_kwargs(shifted, design))
    env.reset(seed=0)
    ph = env.unwrapped.physics
    np.testing.assert_allclose(ph.rest_lengths(), shifted.rest_lengths(design, np.zeros(4)), atol=1e-12)
    R, p = ph.vertebra_poses()
    _, p_eq = equilibrium_tip(design, shifted, np.zeros(4))
    np.testing.assert_allclose(p[-1], p_eq, atol=1e-9)
    assert env.unwrapped.plant.delay[0] == 5  # 20 ms at 4 ms timesteps
    vector = gym.make_vec("UltraSpine/Bend-v3", num_envs=2, vectorization_mode="vector_entry_point",
                          **pinned_kwargs(shifted, design))  # fmt: skip
    vector.reset(seed=0)
    np.testing.assert_array_equal(vector.unwrapped.plant.hardware.rest_offset, np.full((2, 32), 1e-3))


def test_a_hardware_file_of_friction_needs_an_env_with_eyelets(drawn):
    design, spec, _ = drawn
    with pytest.raises(ConfigError, match="eyelet_friction > 0"):
        gym.make("UltraSpine/Bend-v3", hardware=spec.with_changes(friction=np.full(3, 0.1)))


def test_a_baseline_takes_a_hardware_file_and_refuses_another_robots(drawn, tmp_path):
    design, spec, _ = drawn
    path = save(spec, tmp_path / "robot.json", design)
    env = gym.make("UltraSpine/Bend-v3")
    controller = make_baseline("ik_feedback", env, str(path))
    assert isinstance(controller.design, CalibratedDesign)
    assert make_baseline("ik_open_loop", env).design is env.unwrapped.design
    with pytest.raises(ConfigError, match="layout 'columns'.*layout 'bend_twist'"):
        make_baseline("ik_open_loop", gym.make("UltraSpine/BendTwist-v3"), str(path))


def test_the_oracle_sees_a_pinned_robots_rest_offsets(drawn):
    from ultra_spine_agents.controllers.oracle import episode_oracle

    design, spec, _ = drawn
    plain = gym.make("UltraSpine/Bend-v3", hardware=spec)
    plain.reset(seed=5)
    shifted = gym.make("UltraSpine/Bend-v3", hardware=spec.with_changes(rest_offset=np.full(len(spec.stiffness), 2e-3)))
    shifted.reset(seed=5)
    a, b = episode_oracle(plain), episode_oracle(shifted)
    assert np.max(np.abs(np.subtract(a.phi, b.phi))) > 1e-3  # 2 mm longer cables: other best angles
