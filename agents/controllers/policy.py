"""Trained policies as controllers: an SB3 (or SBX) model with the observation normalisation it was
trained with and, for a run trained with another `action_mode`, the controller that turns its actions
into the env's. What a policy needs from its run is read from the run's config.yml (`RunFolder`), the env it
was trained on too (`policy_env`):

    import gymnasium as gym
    from ultra_spine_agents.controllers.policy import load_policy

    policy = load_policy("bend")                     # a shipped name, a run folder or a model zip
    env = policy.env.make()                          # its env id and env kwargs, from its config.yml
    obs, info = env.reset(seed=1_000_000)
    action, _ = policy.predict(obs)                  # normalised as in training; raw observations in

An SB3 model zip alone (`PPO.load("model.zip")`) has no observation normalisation: its actions on the env's raw
observations are off (the shipped `bend` so: 3 of the first 5 held-out episodes, 5 of 5 through `load_policy`;
the earlier shipped bend 0 of 5). `load_policy` applies it; `ultra_spine_agents.training.loading.load_sb3` gives
SB3's own pair, the model and a `VecNormalize` env.
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ultra_spine_env
from ultra_spine_env.env_config import EnvConfig, deep_merge, load_env_config
from ultra_spine_env.errors import CheckpointError, ConfigError

from ..algorithms import SBX_ALGOS, sbx_class
from ..runs import RunFolder, model_files
from .action_modes import (
    ACTION_MODES,
    MAX_OFFSET,
    FeedbackOffsetController,
    OffsetController,
)

#: What loading for inference replaces: the learning-rate schedule, pickled with a reference to the module
#: that trained the model (so a model trained by an older layout of this package still loads).
INFERENCE_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0}


#: Env config keys a policy's env need not share with the env it meets: the reward weights shape its training
#: only (an evaluation reports success and errors, not returns).
TRAINING_ONLY_ENV_KEYS = ("reward",)


@dataclass(frozen=True)
class PolicyEnv:
    """The env a policy was trained on, as its run's config.yml says.

    Attributes:
        env_id: the registered id it runs on: the run's own, or the current version of an older one
            (`ultra_spine_env.current_env_id`: a policy trained on -v1 runs on -v2; its results there may differ).
        env_kwargs: the run's env kwargs without the training-only keys (`TRAINING_ONLY_ENV_KEYS`).
        trained_env_id: the id as the run's config.yml names it.
        config: that config.yml.
    """

    env_id: str
    env_kwargs: dict
    trained_env_id: str
    config: Path

    def make(self, **overrides: Any) -> gym.Env:
        """`gym.make(env_id, **env_kwargs)`, with `overrides` merged over the kwargs (e.g. render_mode)."""
        return gym.make(self.env_id, **deep_merge(self.env_kwargs, overrides))

    def env_config(self) -> EnvConfig:
        """The env config of `env_id` with `env_kwargs`."""
        return load_env_config(ultra_spine_env.ENV_IDS[self.env_id], **self.env_kwargs)

    def describe(self) -> str:
        """How a message names it: the id it was trained on (and the current one, where that is newer) and the
        env kwargs."""
        now = f" (now {self.env_id})" if self.trained_env_id != self.env_id else ""
        return f"{self.trained_env_id}{now} with env kwargs {json.dumps(self.env_kwargs, sort_keys=True)}"


def policy_env(path_or_name: str | Path) -> PolicyEnv | None:
    """The env a policy was trained on (its run's config.yml), None for a model zip without a run config.

    Raises:
        CheckpointError: no such policy, an unreadable config, or an id of no registered family.
    """
    config = model_files(path_or_name).config
    if config is None:
        return None
    env_id, body = RunFolder(config.parent).read_config()
    kwargs = body.get("env_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise CheckpointError(f"{config}: env_kwargs must be a mapping, got {kwargs!r}")
    kwargs = {k: v for k, v in kwargs.items() if k not in TRAINING_ONLY_ENV_KEYS}
    return PolicyEnv(_current(env_id, config), kwargs, env_id, config)


def env_config_differences(a: EnvConfig, b: EnvConfig, ignore: tuple[str, ...] = TRAINING_ONLY_ENV_KEYS) -> list:
    """The fields where two env configs differ, as (dotted key, a's value, b's value), nested configs key by
    key; keys in `ignore` (and below them) are left out."""

    def flat(value: Any, prefix: str = "") -> dict[str, Any]:
        if isinstance(value, dict):
            out = {}
            for k, v in value.items():
                out.update(flat(v, f"{prefix}{k}."))
            return out
        return {prefix.rstrip("."): value}

    fa, fb = flat(dataclasses.asdict(a)), flat(dataclasses.asdict(b))
    keys = [k for k in dict.fromkeys([*fa, *fb]) if k.split(".")[0] not in ignore]
    missing = object()
    return [(k, fa.get(k, missing), fb.get(k, missing)) for k in keys if fa.get(k, missing) != fb.get(k, missing)]


def check_policy_env(policy_label: str, trained: PolicyEnv, env_id: str, env_kwargs: dict | None = None) -> None:
    """Refuse an env that contradicts the one the policy was trained on: another id (an older version of the
    policy's id is the same), or env kwargs that change its env config beyond the training-only keys.

    Raises:
        CheckpointError: naming both (the policy's id and kwargs from its config.yml, and the ones given).
    """
    try:
        asked_id = ultra_spine_env.current_env_id(env_id)
    except ValueError as err:
        raise CheckpointError(str(err)) from None
    if asked_id != trained.env_id:
        raise CheckpointError(
            f"env {env_id} contradicts policy {policy_label}, trained on {trained.describe()} ({trained.config})"
        )
    asked = load_env_config(ultra_spine_env.ENV_IDS[asked_id], **deep_merge(trained.env_kwargs, env_kwargs or {}))
    diff = env_config_differences(trained.env_config(), asked)
    if diff:
        changes = ", ".join(f"{k}={b!r} (the policy's: {a!r})" for k, a, b in diff)
        raise CheckpointError(
            f"env kwargs {json.dumps(env_kwargs, sort_keys=True)} contradict policy {policy_label}, trained on "
            f"{trained.describe()} ({trained.config}): {changes}"
        )


class SB3Policy:
    """An SB3 model with the observation normalisation it was trained with.

    Attributes:
        model: the SB3 (or SBX) model.
        env: the env it was trained on (`PolicyEnv`), None for a model zip without a run config.
    """

    def __init__(self, model, obs_rms=None, clip_obs: float = 10.0, epsilon: float = 1e-8):
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.name = "policy"
        self.env: PolicyEnv | None = None

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_rms is None:
            return obs
        return np.clip(
            (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon), -self.clip_obs, self.clip_obs
        ).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.model.predict(self.normalize(np.asarray(observation)), state, episode_start, deterministic)

    def reset(self) -> None:
        pass


def load_policy(
    path: str | Path, env_id: str | None = None, env_kwargs: dict | None = None
) -> SB3Policy | OffsetController | FeedbackOffsetController:
    """Load an SB3 policy: a model zip, a run folder, or a shipped policy's name (see `runs.model_files`),
    with its observation normalisation and, for a run trained with another `action_mode`, the
    controller that turns its actions into the env's (`ultra_spine_agents.controllers.action_modes`). A run
    of an SBX algo (its config.yml's `algo`; without a config, the policy class that the zip's `data` names)
    loads with SBX. Its `env` attribute is the env it was trained on (`policy_env`; None without a run
    config): `policy.env.make()` makes it.

    Args:
        env_id, env_kwargs: the env it is meant for, if given: checked against the policy's own
            (`check_policy_env`); leave them out to take the policy's.

    Returns:
        an `SB3Policy`, or the action mode's controller around one.

    Raises:
        CheckpointError: no such policy, not a readable SB3 model, a run trained with normalised
            observations whose statistics (vecnormalize.pkl) are missing, a run config that names an unknown
            env id or action mode, an SBX run without SBX installed, or an env that contradicts the policy's.
    """
    from stable_baselines3 import PPO, SAC, TD3

    files = model_files(path)
    trained_env = policy_env(path)
    if env_id is not None or env_kwargs:
        if trained_env is None:
            raise CheckpointError(f"{files.model} has no run config (config.yml) to check env {env_id} against")
        check_policy_env(policy_label(files.model), trained_env, env_id or trained_env.env_id, env_kwargs)
    if files.vecnormalize is None and files.config is not None and _run_normalizes(files.config):
        raise CheckpointError(
            f"{files.model} was trained on normalised observations ({files.config}: normalize: true), and its "
            "statistics are missing (vecnormalize.pkl beside it, or model_vecnormalize_<steps>_steps.pkl beside a "
            "checkpoint): without them its actions would be wrong"
        )
    algo = _run_algo(files.config) if files.config is not None else None
    if algo is None:
        algo = _zip_sbx_algo(files.model)
    if algo in SBX_ALGOS:
        try:
            classes = [sbx_class(SBX_ALGOS[algo])]
        except ConfigError as err:
            raise CheckpointError(f"{files.model} was trained with {algo}: {err}") from None
    else:
        classes = [SAC, PPO, TD3]
    model = None
    errors = []
    for cls in classes:
        try:
            model = cls.load(files.model, device="cpu", custom_objects=INFERENCE_OBJECTS)
            break
        except Exception as err:  # noqa: BLE001 - try the next algorithm, report all below
            errors.append(f"{cls.__name__}: {type(err).__name__}: {err}")
    if model is None:
        raise CheckpointError(f"{files.model} is not a readable SB3 model ({'; '.join(errors)[:500]})")
    obs_rms, clip_obs, eps = None, 10.0, 1e-8
    if files.vecnormalize is not None:
        try:
            with files.vecnormalize.open("rb") as fh:
                vn = pickle.load(fh)
        except Exception as err:  # noqa: BLE001
            raise CheckpointError(f"normalisation stats {files.vecnormalize} are unreadable: {err}") from None
        obs_rms, clip_obs, eps = vn.obs_rms, vn.clip_obs, vn.epsilon
    policy = SB3Policy(model, obs_rms, clip_obs, eps)
    policy.name = policy_label(files.model)
    policy.env = trained_env
    controller = _wrap_action_mode(policy, files.config)
    controller.env = trained_env
    return controller


def _run_normalizes(config: Path) -> bool:
    """Whether the run of `config` trained on normalised observations (its `normalize`)."""
    try:
        return bool(RunFolder(config.parent).read_config()[1].get("normalize", False))
    except CheckpointError:
        return False


def _run_algo(config: Path) -> str | None:
    """The `algo` of a run's config.yml, None when it has none (the model's class is then found by trying)."""
    try:
        return RunFolder(config.parent).read_config()[1].get("algo")
    except Exception:  # noqa: BLE001 - an unreadable config is reported where the action mode is read
        return None


def _zip_sbx_algo(model: Path) -> str | None:
    """The SBX algo (`SBX_ALGOS`' key) of a model zip whose saved policy class is SBX's (its `data` names the
    class's module, e.g. `sbx.sac.policies`), None for any other file."""
    try:
        with zipfile.ZipFile(model) as z:
            policy_class = json.loads(z.read("data")).get("policy_class")
    except Exception:  # noqa: BLE001 - not a model zip: the loaders below say what is wrong with it
        return None
    module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
    parts = module.split(".")
    algo = f"sbx_{parts[1]}" if len(parts) > 1 and parts[0] == "sbx" else None
    return algo if algo in SBX_ALGOS else None


def _wrap_action_mode(
    policy: SB3Policy, config: Path | None
) -> SB3Policy | OffsetController | FeedbackOffsetController:
    """Policies trained with another `action_mode` (their run's config.yml says) act through its controller,
    built for the run's env config (its id's, with its `env_kwargs`)."""
    if config is None:
        return policy
    env_id, body = RunFolder(config.parent).read_config()
    mode = body.get("action_mode", "speed")
    if mode not in ACTION_MODES:
        raise CheckpointError(f"{config}: unknown action_mode {mode!r}; expected one of {list(ACTION_MODES)}")
    env_id = _current(env_id, config)
    if mode == "speed":
        return policy
    env_config = load_env_config(ultra_spine_env.ENV_IDS[env_id], **(body.get("env_kwargs") or {}))
    if mode == "offset":
        return OffsetController(policy, env_config, body.get("max_offset", MAX_OFFSET))
    return FeedbackOffsetController(policy, env_config, body.get("max_offset", MAX_OFFSET), mode=mode)


def trained_action_curve(source: str | Path) -> str | None:
    """The env `action_curve` a policy was trained on (its run's config.yml; the id's env config where the run
    did not set it), None for a model without a run config."""
    config = model_files(source).config
    if config is None:
        return None
    env_id, body = RunFolder(config.parent).read_config()
    curve = (body.get("env_kwargs") or {}).get("action_curve")
    if curve is not None:
        return curve
    return load_env_config(ultra_spine_env.ENV_IDS[_current(env_id, config)]).action_curve


def _current(env_id: str, config: Path) -> str:
    """The registered id a policy trained on `env_id` runs on: itself, or the current version of an older one."""
    try:
        return ultra_spine_env.current_env_id(env_id)
    except ValueError as err:
        raise CheckpointError(f"{config}: {err}") from None


def policy_label(path: str | Path) -> str:
    """Name of a policy file in results: `<folder>` for `<folder>/model.zip`, else the file's stem."""
    p = Path(path)
    if p.is_dir() or p.suffix == "":
        return p.name
    return p.parent.name if p.stem == "model" and p.parent.name else p.stem
