"""The spindle drive: its speed-torque line and current limit, which holds at every timestep (no command winds past
it), the actuation delay, eyelet friction by the capstan equation, and spindles mounted on the vertebrae (the
prototype)."""

import math

import gymnasium as gym
import numpy as np
import pytest
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_env.config import CONFIG_DIR
from ultra_spine_env.design import SpineDesign
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.motor import Drive, Motor

ENV = "UltraSpine/Bend-v3"
MOTOR = Motor(max_torque=2.0, max_speed=1.0, no_load_speed=20.0, stall_torque=4.0)


@pytest.mark.parametrize(
    "command, load, speed, stalled",
    [
        (1.0, 0.0, 1.0, False),  # the commanded speed, well under the line
        (15.0, 1.0, 15.0, False),  # under the line: 20 (1 - 1/4) = 15
        (18.0, 1.0, 15.0, False),  # the line caps it
        (-18.0, -1.0, -15.0, False),  # the same against a load of the other sign
        (18.0, -1.0, 18.0, False),  # with the load: the command, up to the no-load speed
        (25.0, -1.0, 20.0, False),
        (1.0, 2.0, 0.0, True),  # at the current limit: it stalls
        (1.0, 3.5, 0.0, True),
        (-1.0, 3.5, -1.0, False),  # unwinding is always possible
        (0.0, 3.5, 0.0, False),  # holding: the gearbox holds
    ],
)
def test_speed_torque_line_and_current_limit(command, load, speed, stalled):
    assert MOTOR.speed(command, load) == (pytest.approx(speed), stalled)


def test_motor_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="max_speed"):
        Motor(max_torque=2.0, max_speed=30.0, no_load_speed=20.0, stall_torque=4.0).validate()
    with pytest.raises(ConfigError, match="max_torque"):
        Motor(max_torque=5.0, max_speed=1.0, no_load_speed=20.0, stall_torque=4.0).validate()


@pytest.fixture
def weak_motor(tmp_path):
    """The columns layout with a drive limited to 1.2 N m, so that a spindle winding into the spine meets a load
    beyond it well inside its travel."""
    layout = yaml.safe_load((CONFIG_DIR / "actuation" / "columns.yaml").read_text())
    layout["motor"]["max_torque"] = 1.2
    path = tmp_path / "weak.yaml"
    path.write_text(yaml.safe_dump(layout))
    return str(path)


def _record_timesteps(monkeypatch):
    """Every timestep's load torque [N m] and spindle motion of the drive, as (tau (n, s), dphi (n, s))."""
    seen = []
    call = Drive.__call__

    def recorded(self, k):
        tau = self.X * np.matmul(self.T[:, None, :], self.G)[:, 0]
        before = self.phi.copy()
        call(self, k)
        seen.append((tau, self.phi - before))

    monkeypatch.setattr(Drive, "__call__", recorded)
    return seen


def test_no_command_nor_timestep_winds_against_a_torque_beyond_the_limit(weak_motor, monkeypatch):
    """Column A's spindle wound at full speed (the others hold) against a drive limited to 1.2 N m: it stops at the
    limit within its travel (reported in info["motor_stalled"]) and stays there under the same command; no timestep
    winds against more than the limit, though the load exceeds it; unwinding still works."""
    env = gym.make(ENV, layout=weak_motor)
    limit = env.unwrapped.design.layout.motor.max_torque
    assert limit == 1.2
    env.reset(seed=0)
    seen = _record_timesteps(monkeypatch)
    wind = np.array([1.0, 0.0, 0.0, 0.0], np.float32)
    stalled_at, phi_then = None, None
    for k in range(120):
        _, _, terminated, _, info = env.step(wind)
        assert not terminated
        if info["motor_stalled"][0] and stalled_at is None:
            stalled_at, phi_then = k, info["spindle_angles"][0]
    assert stalled_at is not None and 0 < phi_then < 1.5  # stopped before its travel
    assert info["spindle_angles"][0] <= phi_then + 0.02  # no further (one period's motion at most)
    assert abs(info["motor_torque"][0]) < limit + 0.1
    tau = np.array([t[0, 0] for t, _ in seen])
    moved = np.array([d[0, 0] for _, d in seen]) > 0.0
    assert tau.max() > limit  # the load did exceed the limit (the spindle is held there) ...
    assert tau[moved].max() < limit  # ... and no timestep wound against more than the limit
    assert tau[moved].max() > 0.95 * limit  # it wound up to it, timestep by timestep
    before = info["spindle_angles"][0]
    _, _, _, _, info = env.step(-wind)
    assert info["spindle_angles"][0] == pytest.approx(before - 0.02) and not info["motor_stalled"][0]


def test_an_actuation_delay_shifts_the_spindles_by_whole_timesteps():
    plain, late = gym.make(ENV), gym.make(ENV, actuation_delay=0.032)  # 8 timesteps of 4 ms: 1.6 periods
    plain.reset(seed=1)
    late.reset(seed=1)
    plant = late.unwrapped.plant
    assert plant.delay.tolist() == [8] and plant.n_substeps == 5
    a = np.array([1.0, -0.5, 0.25, 0.0], np.float32)
    _, _, _, _, first = late.step(a)
    np.testing.assert_array_equal(first["spindle_angles"], 0.0)  # nothing yet
    _, _, _, _, second = late.step(a)
    h = plant.h
    np.testing.assert_allclose(second["spindle_angles"], a.astype(float) * 2 * h, rtol=1e-12)  # 2 of 5 timesteps
    _, _, _, _, ref = plain.step(a)
    np.testing.assert_allclose(ref["spindle_angles"], a.astype(float) * 5 * h, rtol=1e-12)


def test_the_actuation_delay_is_drawn_per_episode():
    env = gym.make(ENV, randomization={"actuation_delay": 0.04})
    delays = set()
    for seed in range(8):
        env.reset(seed=seed)
        delays.add(int(env.unwrapped.plant.delay[0]))
    assert len(delays) > 3 and min(delays) >= 0 and max(delays) <= 10  # 40 ms: 10 timesteps


def test_friction_and_delay_of_zero_leave_the_physics_bit_for_bit():
    plain, zero = gym.make(ENV), gym.make(ENV, eyelet_friction=0.0, actuation_delay=0.0)
    rng = np.random.default_rng(5)
    for env in (plain, zero):
        env.reset(seed=3)
    for _ in range(40):
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        o1, r1, *_ = plain.step(a)
        o2, r2, *_ = zero.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def _eyelets(env):
    """Per eyelet of the routed cables: (the pieces' tensions on its spring side and its spindle side [N], the wrap
    angle [rad] from the node positions, its friction coefficient)."""
    u = env.unwrapped
    b = u.plant.batches[0]
    pieces = b.spine.pieces
    X = u.physics.node_positions()  # (n, 4, 3)
    out = []
    for e, (a, c) in enumerate(zip(b._eyelet_a, b._eyelet_b)):
        pa, pc = pieces[a], pieces[c]
        d1 = X[pa.b] - X[pa.a]
        d2 = X[pc.b] - X[pc.a]
        theta = math.acos(float(np.dot(d1, d2) / np.linalg.norm(d1) / np.linalg.norm(d2)))
        out.append((b.ctrl[0, a], b.ctrl[0, c], theta, b.mu[0, e], pa.name))
    return out


@pytest.mark.parametrize("direction", [1.0, -1.0], ids=["winding", "unwinding"])
def test_eyelet_friction_follows_the_capstan_equation_while_the_cable_slides(direction):
    """Column A's spindle turns slowly (0.1 rad/s), the others hold: its cables slide through their eyelets toward the
    spindle (winding) or away (unwinding), and over every eyelet the tension ratio is exp(+-mu theta)."""
    mu = 0.25
    env = gym.make(ENV, eyelet_friction=mu)
    env.reset(seed=0, options={"start": "ik"})  # a bent spine: the cables wrap their eyelets by 0.14-0.3 rad
    for _ in range(30):
        env.step(np.array([0.1 * direction, 0.0, 0.0, 0.0], np.float32))
    checked = 0
    for spring_side, spindle_side, theta, m, name in _eyelets(env):
        if not name.startswith("vert_A"):
            continue
        assert m == mu and theta > 0.1 and spring_side > 1.0
        ratio = spindle_side / spring_side
        assert ratio == pytest.approx(math.exp(direction * mu * theta), rel=2e-3), name
        checked += 1
    assert checked == 6  # column A's cables to vertebrae 2, 3, 4 pass 1 + 2 + 3 eyelets
    # The held columns' cables barely slide: their tensions stay within the capstan bounds, near 1
    for spring_side, spindle_side, theta, m, _ in _eyelets(env):
        if spring_side == 0.0:
            continue  # a slack cable
        ratio = spindle_side / spring_side
        assert math.exp(-m * theta) * (1 - 1e-9) <= ratio <= math.exp(m * theta) * (1 + 1e-9)


def test_a_spindle_holds_the_tension_at_its_own_end():
    """With friction, a cable's tension at its spindle's drum differs from its spring's, and the motor's torque is
    the drum end's: X sum_c G[c, s] T_drum,c."""
    env = gym.make(ENV, eyelet_friction=0.3)
    env.reset(seed=0, options={"start": "ik"})
    for _ in range(40):
        _, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0, 0.0], np.float32))
    u = env.unwrapped
    b, hw, X = u.plant.batches[0], u.hardware, u.design.actuation.X
    through = [i for i, name in enumerate(u.design.cable_names) if name in ("vert_A_0_2", "vert_A_0_3", "vert_A_0_4")]
    assert (np.abs(b.T_drum[0, through] / b.T[0, through] - 1.0) > 0.01).all()
    np.testing.assert_allclose(info["motor_torque"], X * (b.T_drum[0] @ hw.G), rtol=1e-12)
    assert abs(info["motor_torque"][0] - X * (b.T[0] @ hw.G)[0]) > 0.01


def test_the_prototype_layout_mounts_its_spindles_on_vertebrae_1_and_3():
    d = SpineDesign("paper", "routed", "prototype")
    masses = d.spine_cfg.vertebra_masses()
    layout = d.layout
    assert [s.vertebra for s in layout.spindles] == [1, 1, 3, 3]
    np.testing.assert_allclose(masses - d.spine_cfg.mass, [0.3, 0.0, 0.3, 0.0])  # two spindles on each
    spans = {c.name: c.span for c in d.inverse.geometry.cables if c.kind == "vertical"}
    assert max(hi - lo for lo, hi in spans.values()) == 3  # no actuated cable spans more than three links
    assert "vert_A_1_4" in spans and "vert_A_0_4" not in spans and "vert_C_0_3" in spans
    ratios = sorted(abs(w.ratio) for w in layout.spindles[0].windings)
    assert ratios == [1, 1, 2, 3]  # the paper's 1:1:2:3 drums
    # Statics at the workspace's corners: the spindle angles hold the family pose's fit, within the travel
    for tx in (-0.15, 0.15):
        for ty in (-0.15, 0.15):
            phi, (R, p) = d.reachable_pose(np.array([tx, ty, 0.0]))
            assert np.all(np.abs(phi) < 1.5) and np.isfinite(p).all()
    env = gym.make(ENV, layout="prototype", randomization={"gear_ratio_error": 0.1})
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, _, terminated, _, info = env.step(env.action_space.sample())
        assert not terminated and np.isfinite(obs).all()
