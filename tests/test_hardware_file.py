"""The hardware file: a robot's drawn or identified hardware, saved and loaded for its own layout only."""

import json

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.hardware_file import FORMAT, HardwareSpec, from_dict, load, save

RANDOM = {"gear_ratio_error": 0.15, "stiffness_spread": 0.1, "mass_spread": 0.1, "damping_spread": 0.2}


@pytest.fixture(scope="module")
def drawn():
    env = gym.make("UltraSpine/Bend-v3", randomization=RANDOM)
    env.reset(seed=3)
    u = env.unwrapped
    offset = np.linspace(-1e-3, 1e-3, len(u.design.cable_names))
    return u.design, HardwareSpec.from_hardware(u.hardware, u.design, rest_offset=offset, delay=0.012, source="s3")


def test_a_drawn_hardware_survives_the_file(drawn, tmp_path):
    design, spec = drawn
    path = save(spec, tmp_path / "robot.json", design)
    back = load(path, design)
    for name in ("G", "stiffness", "damping", "rest_offset", "mass_scale"):
        np.testing.assert_allclose(getattr(back, name), getattr(spec, name), rtol=1e-15, atol=0)
    assert back.delay == 0.012 and back.source == "s3"
    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["robot"]["layout"] == "columns" and len(doc["drums"]) == 16
    assert doc["vertebrae"][0]["mass_kg"] == pytest.approx(1.6 * spec.mass_scale[0])


def test_a_file_of_another_layout_is_refused_naming_both(drawn, tmp_path):
    design, spec = drawn
    path = save(spec, tmp_path / "robot.json", design)
    other = gym.make("UltraSpine/BendTwist-v3").unwrapped.design
    with pytest.raises(ConfigError, match=r"layout 'columns'.*layout 'bend_twist'"):
        load(path, other)


def test_a_file_by_hand_needs_only_the_robot_and_what_differs(drawn):
    design, _ = drawn
    doc = {
        "format": FORMAT,
        "robot": HardwareSpec.nominal(design).robot,
        "drums": [{"cable": "vert_A_0_4", "spindle": "column_A", "ratio": 4.2}],
        "vertebrae": [{"vertebra": 2, "mass_kg": 1.7}],
    }
    spec = from_dict(doc, design)
    assert spec.G[3, 0] == 4.2 and np.count_nonzero(spec.G != design.actuation.G) == 1
    assert spec.masses(design)[1] == pytest.approx(1.7) and spec.mass_scale[0] == 1.0
    assert np.all(spec.stiffness == design.spine_cfg.stiffness) and np.all(spec.rest_offset == 0)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"drumz": []}, r"unknown key 'drumz' \(did you mean 'drums'\?\)"),
        ({"drums": [{"cable": "saddle_DA_0_1", "spindle": "column_A", "ratio": 1.0}]}, "winds no drum"),
        ({"drums": [{"cable": "vert_A_0_1", "spindle": "column_A", "ratio": -1.0}]}, "keeps its sign"),
        ({"cables": [{"name": "vert_Z_0_1", "stiffness_N_per_m": 1000}]}, "vert_Z_0_1"),
        ({"cables": [{"name": "vert_A_0_1", "stiffness_N_per_m": -5}]}, "expected > 0"),
        ({"cables": [{"name": "vert_A_0_1", "rest_offset_m": 2.0}]}, "metres expected"),
        ({"vertebrae": [{"vertebra": 1, "mass_kg": 1.6, "mass_scale": 2.0}]}, "give one of them"),
        ({"actuation_delay_s": float("nan")}, "finite number"),
        ({"format": "other/1"}, "format"),
    ],
)
def test_bad_files_are_named(drawn, change, message):
    design, _ = drawn
    doc = {"format": FORMAT, "robot": HardwareSpec.nominal(design).robot, **change}
    with pytest.raises(ConfigError, match=message):
        from_dict(doc, design)


def test_nothing_is_written_half(drawn, tmp_path):
    design, spec = drawn
    with pytest.raises(ConfigError, match="does not exist"):
        save(spec, tmp_path / "missing" / "robot.json", design)
    bad = spec.with_changes(stiffness=-spec.stiffness)
    with pytest.raises(ConfigError):
        save(bad, tmp_path / "robot.json", design)
    assert list(tmp_path.iterdir()) == []
