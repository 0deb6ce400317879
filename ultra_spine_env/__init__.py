"""ultra_spine_env: MuJoCo model, statics and Gymnasium environments of the ULTRA Spine.

Importing the package registers `UltraSpine/Bend-v3`, `UltraSpine/BendTwist-v3` (set-points) and
`UltraSpine/Track-v3`, `UltraSpine/TrackTwist-v3` (references to follow), each with a native
vector env (`gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")`). An id's version
moves with anything that moves its results (docs/design.md, "Versions"); an older version raises
Gymnasium's `DeprecatedEnv`, naming the current one.
"""

from collections.abc import Mapping
from typing import Any

from gymnasium.envs.registration import register, registry

from .config import SpineConfig, load_spine_config
from .errors import ConfigError, ForwardStaticsError, InfeasibleStatics, UltraSpineError

__all__ = [
    "ConfigError",
    "ForwardStaticsError",
    "InfeasibleStatics",
    "SpineConfig",
    "UltraSpineError",
    "load_spine_config",
    "ENV_IDS",
    "ENV_VERSION",
    "current_env_id",
    "env_id_error",
    "is_tracking_id",
]

#: The version of every registered id (docs/versions.md's table says what each changed).
ENV_VERSION = 3
#: Registered ids and their env configs (configs/env/<name>.yaml).
ENV_IDS = {
    f"UltraSpine/{name}-v{ENV_VERSION}": config
    for name, config in (
        ("Bend", "bend"),
        ("BendPrototype", "bend_prototype"),
        ("BendTwist", "bend_twist"),
        ("Track", "track"),
        ("TrackTwist", "track_twist"),
    )
}
# No max_episode_steps: the task truncates its episodes itself (the env config's episode_duration, 5 s).
for _id, _config in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="ultra_spine_env.env:UltraSpineEnv",
            vector_entry_point="ultra_spine_env.vector:UltraSpineVectorEnv",
            kwargs={"config": _config},
        )


def env_id_error(env_id: str) -> str | None:
    """Why `env_id` is not a registered id of this package (None when it is): an older version names the
    current one, anything else the ids there are."""
    if env_id in ENV_IDS:
        return None
    name, _, version = env_id.rpartition("-v")
    current = f"{name}-v{ENV_VERSION}"
    if current in ENV_IDS and version.isdigit():
        return (
            f"env id {env_id!r} is deprecated: use {current!r} (a version names one set of physics, observation and "
            "reward; docs/versions.md's table says what each changed)"
        )
    from .config import did_you_mean

    return f"unknown env id {env_id!r}{did_you_mean(env_id, ENV_IDS)}; expected one of {list(ENV_IDS)}"


def current_env_id(env_id: str) -> str:
    """`env_id`, or for an older version of a registered id the current one (e.g. a policy trained on v1 runs on
    the current version of its task; its results there may differ). ValueError for an id of no registered family."""
    if env_id in ENV_IDS:
        return env_id
    current = f"{env_id.rpartition('-v')[0]}-v{ENV_VERSION}"
    if current in ENV_IDS and env_id.rpartition("-v")[2].isdigit():
        return current
    raise ValueError(env_id_error(env_id))


def is_tracking_id(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> bool:
    """True when the registered `env_id`'s task, with `env_kwargs` (gym.make's overrides) merged into its env
    config, follows a moving reference (`Task.tracks`)."""
    from .env_config import load_env_config
    from .tasks import task_class

    return task_class(load_env_config(ENV_IDS[env_id], **dict(env_kwargs or {})).task).tracks


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("ultra-spine-env")
        except PackageNotFoundError:  # a checkout on the path, not installed
            return "unknown"
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
