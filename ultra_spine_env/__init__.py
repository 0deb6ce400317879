"""ultra_spine_env: MuJoCo model, statics and Gymnasium environments of the ULTRA Spine.

Importing the package registers `UltraSpine/Bend-v0`, `UltraSpine/BendTwist-v0` (set-points) and
`UltraSpine/Track-v0`, `UltraSpine/TrackTwist-v0` (references to follow), each with a native
vector env (`gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")`).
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
    "is_tracking_id",
]

#: Registered ids and their env configs (configs/env/<name>.yaml).
ENV_IDS = {
    "UltraSpine/Bend-v0": "bend",
    "UltraSpine/BendTwist-v0": "bend_twist",
    "UltraSpine/Track-v0": "track",
    "UltraSpine/TrackTwist-v0": "track_twist",
}
#: 5 s of simulated time at the 20 ms control period.
MAX_EPISODE_STEPS = 250

for _id, _config in ENV_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="ultra_spine_env.env:UltraSpineEnv",
            vector_entry_point="ultra_spine_env.vector:UltraSpineVectorEnv",
            kwargs={"config": _config},
            max_episode_steps=MAX_EPISODE_STEPS,
        )


def is_tracking_id(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> bool:
    """True when the registered `env_id`'s env config (`ENV_IDS`), with `env_kwargs` (gym.make's overrides)
    merged in, follows a reference (`EnvConfig.is_tracking`)."""
    from .env_config import load_env_config

    return load_env_config(ENV_IDS[env_id], **dict(env_kwargs or {})).is_tracking
