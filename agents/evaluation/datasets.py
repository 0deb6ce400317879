"""Rollouts of a controller as Minari datasets (`ultra-spine dataset`): for offline RL and imitation.

A dataset holds, per episode, the observations (the reset's and every step's), actions, rewards,
terminations, truncations and infos: every key of the env's info (`ultra_spine_env.core.INFO_KEYS`, the
reward terms' `reward_<term>`) and the episode's drawn hardware (`HardwareInfo`: the drums' gear ratios
and their errors, every cable's stiffness, damping and rest-length offset, the vertebrae's mass scales, the
actuation delay, the eyelets' friction where modelled), the same in every step of an episode. Episode i is
reset with seed + i, as `ultra-spine evaluate` resets it, so a dataset's episode is the evaluation's episode of
the same seed, and Minari's episode metadata keeps the seed: `dataset.recover_environment()` reset with it gives
the episode's first observation again.

Dataset ids (`dataset_id`): `ultra-spine/<env>-<controller>-v<N>`, `<env>` the env id's name in snake case
with its version (`UltraSpine/Bend-v3` -> `bend-v3`), `<controller>` the controller's label (a baseline's or
privileged controller's name, a policy's folder name), N the dataset's own version (0 first), e.g.
`ultra-spine/bend-v3-ik_feedback-v0`. Minari keeps datasets under `MINARI_DATASETS_PATH` (default
~/.minari/datasets).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import ultra_spine_env
from ultra_spine_env.entries import gear_ratio_error_of
from ultra_spine_env.errors import ConfigError

from .paired import ControllerSpec

#: The namespace of the project's datasets.
NAMESPACE = "ultra-spine"
#: Minari's storage formats: Arrow needs pyarrow (a dependency of this package), HDF5 h5py.
DATA_FORMATS = ("arrow", "hdf5")


def dataset_id(env_id: str, controller: str, version: int = 0) -> str:
    """The dataset id of `controller`'s rollouts on `env_id` (module docstring), e.g.
    ``dataset_id("UltraSpine/Bend-v3", "ik_feedback")`` -> ``"ultra-spine/bend-v3-ik_feedback-v0"``.

    Raises:
        ValueError: an env id that is not `Namespace/Name-vN`, or a negative version.
    """
    m = re.fullmatch(r"(?:[\w.-]+/)?([A-Za-z0-9]+)-v(\d+)", env_id)
    if m is None:
        raise ValueError(f"env id {env_id!r} is not of the form Namespace/Name-vN")
    if version < 0:
        raise ValueError(f"dataset version must be >= 0, got {version}")
    env = re.sub(r"(?<!^)(?=[A-Z])", "_", m.group(1)).lower()
    label = re.sub(r"[^-_\w]", "_", controller).strip("_") or "controller"
    return f"{NAMESPACE}/{env}-v{m.group(2)}-{label}-v{version}"


class HardwareInfo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds the episode's drawn hardware to the info of every reset and step (arrays, the same in every step
    of an episode): `hardware_gear_ratios` (n_cables, n_spindles) [-], `hardware_gear_ratio_error` (each
    wound drum's G_hw / G - 1) [-], `hardware_stiffness` (n_cables,) [N/m], `hardware_damping` (n_cables,)
    [N s/m], `hardware_mass_scale` (n_moving,) [-], `hardware_rest_offset` (n_cables,) [m] (each rest length
    minus the nominal one), `hardware_actuation_delay` [s] (rounded to MuJoCo timesteps) and, where eyelet
    friction is modelled, `hardware_friction` (n_eyelets,) [-]. Every info value becomes a numpy array or scalar
    of a fixed type (Minari stacks them). Recorded in the env spec, so `MinariDataset.recover_environment()` has
    it too."""

    def __init__(self, env: gym.Env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self._hw: dict[str, np.ndarray] = {}

    def _hardware(self) -> dict[str, np.ndarray]:
        u = self.env.unwrapped
        hw = u.hardware
        out = {
            "hardware_gear_ratios": np.array(hw.G, dtype=np.float64),
            "hardware_gear_ratio_error": gear_ratio_error_of(np.asarray(hw.G), u.design.actuation.G),
            "hardware_stiffness": np.array(hw.stiffness, dtype=np.float64),
            "hardware_damping": np.array(hw.damping, dtype=np.float64),
            "hardware_mass_scale": np.array(hw.mass_scale, dtype=np.float64),
        }
        if hw.friction is not None and np.size(hw.friction):
            out["hardware_friction"] = np.array(hw.friction, dtype=np.float64)
        out["hardware_rest_offset"] = np.array(hw.rest_offset, dtype=np.float64)
        out["hardware_actuation_delay"] = np.float64(float(hw.delay))
        return out

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._hw = self._hardware()
        return obs, {**_info_arrays(info), **self._hw}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**_info_arrays(info), **self._hw}


def _info_arrays(info: dict[str, Any]) -> dict[str, Any]:
    """An env info with every value as a numpy array or scalar of a fixed type."""
    out = {}
    for k, v in info.items():
        if isinstance(v, (bool, np.bool_)):
            out[k] = np.bool_(v)
        elif isinstance(v, (int, float, np.integer, np.floating)):
            out[k] = np.float64(v)
        else:
            out[k] = np.asarray(v)
    return out


@dataclass(frozen=True)
class DatasetSummary:
    """What `write_dataset` made: the id, its episodes and steps, the share of successful episodes (at their
    last step) and the mean return."""

    dataset_id: str
    episodes: int
    steps: int
    success_rate: float
    mean_return: float


def import_minari():
    """The `minari` module.

    Raises:
        ConfigError: Minari is not installed (the `datasets` extra).
    """
    try:
        import minari
    except ImportError as err:
        raise ConfigError(f"Minari is not installed ({err}); pip install 'ultra-spine-env[datasets]'") from None
    return minari


def write_dataset(
    controller: ControllerSpec,
    env_id: str,
    episodes: int,
    seed: int = 0,
    env_kwargs: dict | None = None,
    *,
    name: str | None = None,
    data_format: str = "arrow",
    overwrite: bool = False,
    author: str | None = None,
    code_permalink: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> DatasetSummary:
    """Run `episodes` episodes of `controller` (episode i reset with seed + i) and write them as a Minari dataset
    under `MINARI_DATASETS_PATH`.

    Args:
        controller: a `ControllerSpec`: a baseline by name, a policy file, or a privileged controller
            (`evaluation.paired.PrivilegedSpec`, which reads the env's drawn hardware).
        env_id, env_kwargs: the env (`gym.make(env_id, **env_kwargs)`).
        name: the dataset id (default: `dataset_id(env_id, label)`).
        data_format: Minari's storage, "arrow" or "hdf5" (which needs h5py).
        overwrite: delete a local dataset of the same id first (else it is an error).
        author, code_permalink: Minari's metadata.
        progress: called with 1 after each episode.

    Raises:
        ValueError: `episodes` < 1, an unknown data format, or a dataset of that id exists and not `overwrite`.
        ConfigError: Minari is not installed.
    """
    minari = import_minari()
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if data_format not in DATA_FORMATS:
        raise ValueError(f"data_format must be one of {DATA_FORMATS}, got {data_format!r}")
    label = controller.label
    name = name or dataset_id(env_id, label)
    if name in minari.list_local_datasets():
        if not overwrite:
            raise ValueError(
                f"dataset {name!r} exists under {minari.storage.get_dataset_path()} (overwrite: --overwrite)"
            )
        minari.delete_dataset(name)
    kwargs = dict(env_kwargs or {})
    env = gym.make(env_id, **kwargs)
    collector = minari.DataCollector(HardwareInfo(env), record_infos=True, data_format=data_format)
    ctrl = controller.build(env)
    steps, successes, returns = 0, 0, []
    try:
        for i in range(episodes):
            if hasattr(ctrl, "reset"):
                ctrl.reset()
            obs, _ = collector.reset(seed=seed + i)
            start, total = np.array([True]), 0.0
            while True:
                action, _ = ctrl.predict(obs, None, start, True)
                start = np.array([False])
                obs, reward, terminated, truncated, info = collector.step(np.asarray(action, dtype=np.float32))
                steps += 1
                total += float(reward)
                if terminated or truncated:
                    break
            successes += bool(info["is_success"])
            returns.append(total)
            if progress is not None:
                progress(1)
        source = controller.reported_source
        with warnings.catch_warnings():  # Minari's advice to give an author, an email and a code link (optional)
            for key in ("author", "author_email", "code_permalink"):
                warnings.filterwarnings("ignore", message=f"`{key}` is set to None", category=UserWarning)
            collector.create_dataset(
                dataset_id=name,
                eval_env=env.spec,
                algorithm_name=f"ultra-spine controller {label} ({source})",
                author=author,
                code_permalink=code_permalink,
                description=(
                    f"{episodes} episodes of {label} on {env_id} with env kwargs {kwargs}, episode i reset with "
                    f"seed {seed} + i; infos hold every env info key and the episode's drawn hardware (hardware_*)"
                ),
                requirements=[f"ultra-spine-env=={ultra_spine_env.__version__}"],
            )
    finally:
        collector.close()
    return DatasetSummary(name, episodes, steps, successes / episodes, float(np.mean(returns)))
