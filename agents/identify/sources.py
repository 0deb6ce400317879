"""Where a log comes from: a plain table (`mocap.read_table`, the format a motion-capture log becomes) or a Minari
dataset of this project (`ultra-spine excite --dataset`, or any `ultra-spine dataset`), and the design it was
recorded on.

A Minari dataset's episode gives the spindle angles (`infos["spindle_angles"]`), the commands (the actions times
the top speed) and the vertebrae's poses: the motion capture's (`infos["mocap_pose"]`, with its noise) where the
excitation recorded one, else the observation's `vertebra_<k>` entries (exact, or with the env's observation
noise); one sample per control period, the reset's first. `excite.record_dataset` writes such a dataset.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ultra_spine_env.core import design_of
from ultra_spine_env.env_config import load_env_config
from ultra_spine_env.hardware_file import robot_identity

from .mocap import LogError, MocapLog, check_robot, read_table


def design_for(env_id: str, env_kwargs: dict[str, Any] | None = None):
    """The nominal design (`plant.SpineDesign`) of an env id with its kwargs (no MuJoCo model is built)."""
    import ultra_spine_env

    if env_id not in ultra_spine_env.ENV_IDS:
        raise LogError(f"env id {env_id!r} is not one of {', '.join(ultra_spine_env.ENV_IDS)}")
    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k not in ("hardware", "render_mode", "max_episode_steps")}
    name = kwargs.pop("config", ultra_spine_env.ENV_IDS[env_id])  # an env spec's kwargs hold its config's name
    config = load_env_config(name, **kwargs)
    return design_of(config), config


def drop_nan_rows(path: str | Path) -> tuple[Path, int]:
    """A copy of the table at `path` without its rows holding an empty, NaN or infinite value (a motion capture's
    dropouts), next to it (`<name>.clean.csv`), and how many rows were dropped."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log {path}: no such file")
    out, dropped, header_seen = [], 0, False
    for line in path.read_text().splitlines(keepends=True):
        if line.startswith("#") or not line.strip():
            out.append(line)
            continue
        if not header_seen:
            header_seen = True
            out.append(line)
            continue
        values = [v.strip() for v in line.split(",")]
        bad = False
        for v in values:
            try:
                bad |= (not v) or not math.isfinite(float(v))
            except ValueError:
                bad = False  # an unparsable value: read_table names it
        if bad:
            dropped += 1
            continue
        out.append(line)
    clean = path.with_name(path.stem + ".clean.csv")
    clean.write_text("".join(out))
    return clean, dropped


def peek_robot(path: str | Path) -> dict[str, str]:
    """The robot a table's first line names (`# robot: spine=... cable_model=... layout=...`), or {}."""
    with Path(path).open() as f:
        first = f.readline()
    if not first.startswith("# robot:"):
        return {}
    return dict(item.split("=", 1) for item in first[len("# robot:") :].split() if "=" in item)


def read_log(
    data: str,
    env_id: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    episode: int = 0,
) -> tuple[MocapLog, Any, str, dict[str, Any]]:
    """The log named by `data` and the design it was recorded on: (log, design, env id, env kwargs).

    `data` is a table's path (a file), or a Minari dataset id or folder of this project. A table is read for
    the env `env_id` (default Bend-v3) with `env_kwargs`; a dataset names its own env (its env spec), and an
    `env_id` that contradicts it is refused.

    Raises:
        LogError: no such file or dataset, a dataset without the needed infos, or any problem of the log itself.
    """
    path = Path(data)
    if path.is_file():
        env_id = env_id or "UltraSpine/Bend-v3"
        design, _ = design_for(env_id, env_kwargs)
        named = MocapLog(
            np.zeros(0), np.zeros((0, 0)), (), np.zeros((0, 0, 7)), robot=peek_robot(path), source=str(path)
        )
        check_robot(named, robot_identity(design))  # another robot's log: named before its columns are
        log = read_table(
            path, tuple(design.layout.spindle_names), design.spine_cfg.n_vertebrae, design.actuation.travel
        )
        return log, design, env_id, dict(env_kwargs or {})
    return _read_minari(data, env_id, env_kwargs, episode)


def _read_minari(data: str, env_id: str | None, env_kwargs: dict[str, Any] | None, episode: int):
    from ..evaluation.datasets import import_minari

    minari = import_minari()
    try:
        if Path(data).is_dir():
            import os

            folder = Path(data).resolve()
            os.environ["MINARI_DATASETS_PATH"] = str(folder.parents[1] if (folder / "data").is_dir() else folder)
            dataset = minari.load_dataset(f"{folder.parent.name}/{folder.name}")
        else:
            dataset = minari.load_dataset(data)
    except Exception as err:  # noqa: BLE001 - Minari's errors (FileNotFoundError, ValueError, its own)
        raise LogError(
            f"{data!r} is neither a log table (a file) nor a Minari dataset ({type(err).__name__}: {err})"
        ) from None
    spec = dataset.spec.env_spec
    if spec is None:
        raise LogError(f"dataset {data!r} records no env spec: identify its episodes from a table instead")
    ds_env, ds_kwargs = spec.id, dict(spec.kwargs or {})
    if env_id is not None and env_id != ds_env:
        raise LogError(f"dataset {data!r} was recorded on {ds_env}, not on --env {env_id}")
    ds_kwargs.pop("render_mode", None)
    if env_kwargs:
        ds_kwargs.update(env_kwargs)
    design, config = design_for(ds_env, ds_kwargs)
    if not 0 <= episode < dataset.total_episodes:
        raise LogError(f"dataset {data!r} has {dataset.total_episodes} episode(s), not an episode {episode}")
    ep = dataset[episode]
    infos = ep.infos
    if "spindle_angles" not in infos:
        raise LogError(f"dataset {data!r} records no infos['spindle_angles'] (a dataset of this project has them)")
    phi = np.asarray(infos["spindle_angles"], dtype=float)
    n_m = design.spine_cfg.n_vertebrae - 1
    if "mocap_pose" in infos:
        poses = np.asarray(infos["mocap_pose"], dtype=float)
    else:
        env = gym.make(ds_env, **ds_kwargs)
        structure = env.unwrapped.observation_structure
        env.close()
        obs = np.asarray(ep.observations, dtype=float)
        poses = np.stack([obs[:, structure[f"vertebra_{k}"]][:, :7] for k in range(1, n_m + 1)], axis=1)
    dt = _control_period(config, design)
    T = len(phi)
    curve = config.action_curve
    a = np.asarray(ep.actions, dtype=float)
    w = (a**3 if curve == "cubic" else a) * design.max_speed
    commands = np.vstack([w, np.zeros((1, w.shape[1]))])[:T]
    log = MocapLog(
        time=np.arange(T) * dt,
        phi=phi,
        vertebrae=tuple(range(1, n_m + 1)),
        poses=poses,
        commands=commands,
        spindles=tuple(design.layout.spindle_names),
        robot={k: v for k, v in robot_identity(design).items() if k in ("spine", "cable_model", "layout")},
        source=f"{data} episode {episode}",
    )
    log.check(design.spine_cfg.n_vertebrae, design.actuation.travel)
    return log, design, ds_env, ds_kwargs


def _control_period(config, design) -> float:
    from ultra_spine_env.plant import substeps

    return substeps(config.control_dt, design.timestep)[1]
