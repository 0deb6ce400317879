"""The plant protocol: the C engine's and MuJoCo Warp's plants both implement `plant.Plant` and give the same
readings (names, shapes, dtypes, host types); no module of the env library reads another object's private
attributes."""

import ast
from pathlib import Path

import numpy as np
import pytest

import ultra_spine_env
from ultra_spine_env.core import SpineStep
from ultra_spine_env.env_config import load_env_config
from ultra_spine_env.plant import MujocoPlant, Plant, PlantReading

SHAPES = {  # per reading field, its shape after the leading N: 4 moving vertebrae, 32 cables, 4 spindles
    "qpos": (4, 7),
    "qvel": (4, 6),
    "tensions": (32,),
    "motor_torque": (4,),
    "spindle_angles": (4,),
    "spindle_at_limit": (4,),
    "motor_stalled": (4,),
    "diverged": (),
    "rods_touch": (),
}


def _plants():
    config = load_env_config("bend", randomization={"gear_ratio_error": 0.15})
    yield "mujoco", SpineStep(config, 3, threads=2)
    pytest.importorskip("mujoco_warp")
    yield "warp", SpineStep(config, 3, backend="warp", device="cpu")


def test_both_plants_implement_the_protocol_and_read_alike():
    readings = {}
    for name, core in _plants():
        plant, xp = core.plant, core.xp
        assert isinstance(plant, Plant), name
        for attr in ("design", "randomization", "n", "n_spindles", "n_moving", "n_substeps", "dt", "hardware"):
            assert hasattr(plant, attr), (name, attr)
        core.rngs = [np.random.default_rng(i) for i in range(3)]
        core.reset(np.arange(3))
        reading = plant.advance(xp.asarray(np.full((3, 4), 0.5)))
        assert isinstance(reading, PlantReading)
        for field, shape in SHAPES.items():
            value = getattr(reading, field)
            assert tuple(value.shape) == (3, *shape), (name, field, tuple(value.shape))
        assert not xp.any(reading.diverged)
        readings[name] = {f: xp.to_numpy(getattr(reading, f)) for f in SHAPES}
        core.close()
    if "warp" in readings:  # the same seeds, the same hardware and drive: the same spindle angles
        np.testing.assert_allclose(
            readings["warp"]["spindle_angles"], readings["mujoco"]["spindle_angles"], rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(readings["warp"]["qpos"], readings["mujoco"]["qpos"], rtol=0, atol=1e-5)


def test_the_c_engines_plant_is_the_one_the_envs_step():
    import gymnasium as gym

    env = gym.make("UltraSpine/Bend-v3")
    assert isinstance(env.unwrapped.plant, MujocoPlant) and isinstance(env.unwrapped.plant, Plant)


def test_no_module_reads_another_objects_private_attributes():
    """`x._name` only on `self` or `cls`: a backend offers what others need as a public name (the warp plant used to
    read the host plant's privates)."""
    root = Path(ultra_spine_env.__file__).parent
    reads = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                owner = node.value
                if not (isinstance(owner, ast.Name) and owner.id in ("self", "cls")):
                    reads.append(f"{path.relative_to(root)}:{node.lineno} {ast.unparse(node)}")
    assert not reads, reads
