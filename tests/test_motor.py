"""The spindle drive: its speed-torque line, the current limit, and that no command winds past it."""

import gymnasium as gym
import numpy as np
import pytest
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_env.config import CONFIG_DIR
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.motor import Motor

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


def test_no_command_winds_past_what_the_motor_holds(tmp_path):
    """A column spindle wound at full speed against a drive limited to 1.2 N m: it stops at the limit (reported
    in info["motor_stalled"]) and stays there under the same command; unwinding still works."""
    layout = yaml.safe_load((CONFIG_DIR / "actuation" / "columns.yaml").read_text())
    layout["motor"]["max_torque"] = 1.2
    path = tmp_path / "weak.yaml"
    path.write_text(yaml.safe_dump(layout))
    env = gym.make("UltraSpine/Bend-v3", layout=str(path))
    env.reset(seed=0)
    wind = np.array([1.0, 0.0, 0.0, 0.0], np.float32)
    stalled_at, phi_then = None, None
    for k in range(120):
        _, _, terminated, _, info = env.step(wind)
        assert not terminated
        if info["motor_stalled"][0] and stalled_at is None:
            stalled_at, phi_then = k, info["spindle_angles"][0]
    assert stalled_at is not None and 0 < phi_then < 1.5  # stopped before its travel
    assert info["spindle_angles"][0] <= phi_then + 0.02  # no further (one period's motion at most)
    assert abs(info["motor_torque"][0]) < 1.2 + 0.1
    before = info["spindle_angles"][0]
    _, _, _, _, info = env.step(-wind)
    assert info["spindle_angles"][0] == pytest.approx(before - 0.02) and not info["motor_stalled"][0]
