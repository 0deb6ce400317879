"""Identification: the statics fit's derivatives, what it recovers from exact holds, from the top vertebra alone,
the actuation delay from commands, and end to end on a simulated robot with a motion capture's noise."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.identify.excite import excitation, run_excitation
from ultra_spine_agents.identify.fit import Holds, Parameters, Priors, StaticsModel, estimate_delay, identify
from ultra_spine_agents.identify.mocap import LAB_MOCAP, MocapLog
from ultra_spine_env.core import design_of
from ultra_spine_env.env_config import load_env_config
from ultra_spine_env.hardware_file import HardwareSpec, pinned_kwargs

RANDOM = {"gear_ratio_error": 0.15, "stiffness_spread": 0.1, "mass_spread": 0.1}


@pytest.fixture(scope="module")
def design():
    return design_of(load_env_config("bend"))


@pytest.fixture(scope="module")
def robot(design):
    env = gym.make("UltraSpine/Bend-v3", randomization=RANDOM)
    env.reset(seed=2)
    return HardwareSpec.from_hardware(env.unwrapped.hardware, design)


def exact_holds(design, spec, phis, vertebrae=(1, 2, 3, 4)):
    """The holds' exact equilibria of `spec` at `phis` (no sway, no noise), as a log would give them."""
    ps, Rs = [], []
    for phi in phis:
        R, p, _ = design.forward.solve(
            spec.rest_lengths(design, phi), stiffness=spec.stiffness, mass=spec.masses(design)
        )
        rows = [v for v in vertebrae]
        ps.append(p[rows])
        Rs.append(R[rows])
    n = len(phis)
    return Holds(
        np.array(phis), np.array(ps), np.array(Rs), np.full(n, 50.0), np.zeros(n), np.zeros(n), vertebrae, (5e-4, 2e-3)
    )


def test_the_jacobian_is_the_residuals_derivative(design, robot):
    params = Parameters(design)
    phis = excitation(design).holds[:3]
    model = StaticsModel(design, exact_holds(design, robot, phis), params)
    theta = 0.5 * params.truth(robot)
    poses = model.poses(theta, robust=True)
    model.accept(poses)
    J = model.jacobian(theta, poses)
    for i in (0, 5, 20, 40, 60, 83):
        h = 1e-7 if params.kinds[i] == "rest_offset" else 1e-6
        e = np.zeros(params.n)
        e[i] = h
        fd = (model.residual(theta + e) - model.residual(theta - e)) / (2 * h)
        # to first order in the rotation residual (a few mrad here)
        assert np.max(np.abs(J[:, i] - fd)) <= 0.02 * np.max(np.abs(fd)) + 1e-9, params.names[i]


def log_of(holds: Holds) -> MocapLog:
    """A stand-in log for `identify(..., holds=)` (its checks read the spindle angles)."""
    T = len(holds)
    poses = np.concatenate([holds.p, np.tile([1.0, 0, 0, 0], (T, len(holds.vertebrae), 1))], axis=2)
    return MocapLog(np.arange(T, dtype=float), holds.phi, holds.vertebrae, poses, source="exact holds")


def test_exact_holds_give_the_drum_ratios_back(design, robot):
    holds = exact_holds(design, robot, excitation(design).holds)
    ident = identify(log_of(holds), design, holds=holds, truth=robot)
    gear = [p for p in ident.parameters if p.kind == "gear"]
    assert all(p.determined for p in gear)
    errors = [abs((1 + p.estimate) / (1 + p.truth) - 1) for p in gear]
    assert np.median(errors) < 0.002
    spec = ident.spec
    assert spec.identification["kinds"]["gear"]["determined"] == 16
    np.testing.assert_allclose(spec.G[design.actuation.G != 0], robot.G[design.actuation.G != 0], rtol=0.03)


def test_the_top_vertebra_alone_determines_less(design, robot):
    """The posterior sd at the truth (the information the holds carry), all vertebrae against the top one."""
    params = Parameters(design)
    phis = excitation(design).holds
    theta = params.truth(robot)
    sd = params.prior_sd(Priors())
    counts = {}
    for vertebrae in ((1, 2, 3, 4), (4,)):
        model = StaticsModel(design, exact_holds(design, robot, phis, vertebrae), params)
        J = model.jacobian(theta, model.poses(theta, robust=True))
        post = np.sqrt(np.diag(np.linalg.inv(J.T @ J + np.diag(1.0 / sd**2))))
        counts[vertebrae] = {k: int(np.sum(post[params.slices[k]] * 3 <= sd[params.slices[k]])) for k in params.KINDS}
    full, tip = counts[(1, 2, 3, 4)], counts[(4,)]
    assert sum(tip.values()) < sum(full.values()) and tip["rest_offset"] < full["rest_offset"]
    assert tip["gear"] >= 4  # some drum ratios still show in the tip alone (8 of 16 here, against 16)


def test_the_delay_shows_in_the_angles_lag_behind_the_commands():
    t = np.arange(0.0, 4.0, 0.02)
    w = np.where((t % 1.0) < 0.5, 0.8, -0.8)[:, None] * np.ones((1, 4))
    h = 0.001
    fine = np.arange(0.0, 4.0, h)
    delayed = np.where(fine >= 0.03, w[np.minimum(((fine - 0.03) / 0.02).astype(int), len(t) - 1)][:, 0], 0.0)
    phi_fine = np.concatenate([[0.0], np.cumsum(delayed) * h])
    phi = np.interp(t, np.concatenate([fine, [4.0]]), phi_fine)[:, None] * np.ones((1, 4))
    log = MocapLog(t, phi, (4,), np.tile([0, 0, 0.3, 1, 0, 0, 0], (len(t), 1, 1)).astype(float), commands=w)
    estimate, half = estimate_delay(log, 0.004)
    assert abs(estimate - 0.03) <= 0.004 and half < 0.01
    assert estimate_delay(MocapLog(t, phi, (4,), log.poses), 0.004) is None


def test_a_simulated_robot_is_identified_within_its_intervals(design, robot):
    env = gym.make("UltraSpine/Bend-v3", episode_duration=600.0, **pinned_kwargs(robot, design))
    log, _ = run_excitation(env, excitation(design), LAB_MOCAP, seed=1, noise_seed=5)
    assert log.duration <= 30.0
    ident = identify(log, design, truth=robot)
    gear = [p for p in ident.parameters if p.kind == "gear"]
    assert np.median([abs((1 + p.estimate) / (1 + p.truth) - 1) for p in gear]) < 0.01
    determined = [p for p in ident.parameters if p.determined]
    assert len(determined) >= 40
    assert np.mean([abs(p.estimate - p.truth) <= p.half_width for p in determined]) >= 0.85
    assert ident.seconds < 120
