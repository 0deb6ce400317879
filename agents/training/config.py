"""Training configs: `TrainConfig` (one run, as in a configs/train/*.yaml file keyed by env id) and its
checks, a config's `base:` (another config whose settings it changes), dotted overrides (`--set`), and
where configs are found (a path, or a shipped config's name: configs/train/ of a checkout, the same files in
a wheel).
"""

from __future__ import annotations

import copy
import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

import ultra_spine_env
from ultra_spine_env.config import did_you_mean, from_mapping, load_yaml, spec, type_error
from ultra_spine_env.env_config import EnvConfig, deep_merge, load_env_config
from ultra_spine_env.errors import CheckpointError, ConfigError
from ultra_spine_env.observation import ObservationStructure
from ultra_spine_env.tasks import task_class

from ..algorithms import ALGOS, HYPER_EXCLUDED, HYPER_NONE, HYPER_RANGES, SBX_ALGOS, hyperparameter_names
from ..controllers.action_modes import ACTION_MODES, MAX_OFFSET


def _train_config_dir() -> Path:
    """The shipped training configs: configs/train/ of the repository (like rl-baselines3-zoo's hyperparams/).
    A wheel installs that folder as the package data ultra_spine_agents/configs/train/ (pyproject.toml maps
    the package `ultra_spine_agents.configs` to configs/), which is found first; a checkout has only its own."""
    installed = Path(__file__).resolve().parents[1] / "configs" / "train"
    return installed if installed.is_dir() else Path(__file__).resolve().parents[2] / "configs" / "train"


#: The shipped training configs, found by name (`resolve_train_config`).
TRAIN_CONFIG_DIR = _train_config_dir()

#: The vectorised envs a config can train on (`vec_env`).
VEC_ENVS = ("native", "warp", "dummy", "subproc")
DEFAULT_CONFIG = TRAIN_CONFIG_DIR / "ppo_bend_anneal.yaml"


#: The policy keyword arguments a config may set.
POLICY_KWARGS = ("log_std_init", "net_arch")


@dataclass(frozen=True)
class DistillConfig:
    """Distillation before RL (`ultra_spine_agents.training.distill`): DAgger from an expert, whose actions on
    the states the student visits the student's actor regresses to, while its critic fits the returns."""

    teacher: str = spec(
        "the expert: a privileged controller (oracle_feedback: it reads the drawn hardware), a baseline "
        "(ik_feedback, ...) or a policy (model zip, run folder or shipped name) whose observation entries the env has"
    )
    n_timesteps: int = spec(
        "env steps of the distillation, before PPO's (they count in the run's n_timesteps, and stop at it)",
        lo=1,
        hi=1e9,
    )
    expert_share: float = spec(
        "the share of episodes the expert drives at the start (the student drives the rest)",
        lo=0.0,
        hi=1.0,
        default=1.0,
    )
    expert_share_steps: int = spec(
        "env steps over which that share falls linearly to 0 (the student then drives every episode)",
        lo=1,
        hi=1e9,
        default=200000,
    )
    gradient_steps: int = spec("gradient steps after each rollout of 250 steps per env", lo=1, hi=100000, default=200)
    batch_size: int = spec("samples per gradient step", lo=1, hi=1e6, default=1024)
    learning_rate: float = spec("Adam's learning rate of the regression", lo=0.0, lo_open=True, hi=1.0, default=5e-4)
    buffer_size: int = spec(
        "samples kept (DAgger's aggregate, the oldest dropped first)", lo=1000, hi=1e8, default=300000
    )
    log_std: float = spec("the policy's log std after the distillation (PPO's exploration)", lo=-10, hi=2, default=-2.0)


@dataclass(frozen=True)
class TrainConfig:
    """One training run, as in a configs/train/*.yaml file (keyed by env id)."""

    env_id: str = spec("registered env id")
    algo: str = spec("algorithm (sbx_*: SBX's JAX version, with the sbx extra)", choices=ALGOS)
    policy: str = spec("SB3 policy class name", choices=("MlpPolicy",))
    n_timesteps: int = spec("total env steps", lo=1, hi=1e9)
    n_envs: int = spec("parallel envs (over 256: vec_env warp)", lo=1, hi=65536)
    normalize: bool = spec("normalise observations with VecNormalize (saved with the model)")
    vec_env: str = spec(
        "vectorised env: native (UltraSpineVectorEnv, a batch on MuJoCo's threads), warp (UltraSpineVectorEnv's "
        "MuJoCo Warp backend on `device`; the warp extra), or SB3's dummy or subproc",
        choices=VEC_ENVS,
        default="native",
    )
    device: str = spec(
        "the device of vec_env warp's worlds and of the policy's update: cpu (Warp's CPU device), cuda or cuda:<index>",
        default="cpu",
    )
    env_threads: int = spec(
        "threads of the native vector env (0: the CPUs this process may use)", lo=0, hi=256, default=0
    )
    env_kwargs: dict = spec("keyword overrides of the env config (validated by the env)", default={})
    policy_kwargs: dict = spec("policy keyword arguments, e.g. net_arch", default={})
    critic_only: tuple[str, ...] = spec(
        "observation entries only the critic sees, e.g. [gear_ratio_error] (PPO: an asymmetric actor-critic, "
        "ultra_spine_agents.training.policies; the actor's input has them zeroed)",
        default=(),
    )
    hyperparams: dict = spec("algorithm keyword arguments", default={})
    action_noise_std: float = spec("Gaussian action noise std (TD3)", lo=0.0, hi=1.0, default=0.0)
    eval_freq: int = spec("env steps between evaluations", lo=1, hi=1e9, default=10000)
    eval_episodes: int = spec("episodes per evaluation", lo=1, hi=10000, default=10)
    checkpoint_freq: int = spec("env steps between checkpoints", lo=1, hi=1e9, default=10000)
    final_eval_episodes: int = spec("episodes of the final paired evaluation (0: none)", lo=0, hi=100000, default=50)
    action_mode: str = spec(
        "what the policy's action is: the env's spindle speeds, a spindle angle offset around the target's "
        "nominal angles, or a residual on ik_feedback's (feedback_offset) or ik_filtered's (filtered_offset) "
        "command (ultra_spine_agents.controllers.action_modes)",
        choices=ACTION_MODES,
        default="speed",
    )
    max_offset: float = spec(
        "largest spindle angle offset of action_mode offset [rad]", lo=0.0, lo_open=True, hi=3.0, default=MAX_OFFSET
    )
    lr_schedule: str = spec(
        "learning rate over the run: constant, or linear from hyperparams.learning_rate to lr_final of it",
        choices=("constant", "linear"),
        default="constant",
    )
    lr_final: float = spec(
        "the linear schedule's last learning rate, as a share of the first", lo=0.0, hi=1.0, default=0.1
    )
    max_minutes: float = spec(
        "time box: stop training after this many wall-clock minutes of the run (resumed parts included; 0: none)",
        lo=0.0,
        hi=1e6,
        default=0.0,
    )
    seed: int = spec("random seed", lo=0, hi=2**31 - 1, default=0)
    distill: DistillConfig | None = spec(
        "DAgger from an expert before PPO (PPO only: `DistillConfig`; none: from scratch)", default=None
    )
    torch_threads: int = spec(
        "torch threads of the policy update (the gradient steps; 0: the CPUs this process may use); the "
        "rollouts' forward passes take one, so they do not contend with the env's threads (an SBX algo's JAX "
        "takes every CPU the process may use)",
        lo=0,
        hi=64,
        default=1,
    )

    def validate(self) -> None:
        """Check what the field specs cannot: the env id, the algorithm's hyperparameters and their ranges,
        the policy kwargs, the env kwargs (through the env's config), critic_only and the action mode.

        Raises:
            ConfigError: naming the key at fault.
        """
        problem = ultra_spine_env.env_id_error(self.env_id)
        if problem:
            raise ConfigError(problem)
        self._validate_device()
        self._validate_hyperparams()
        self._validate_policy_kwargs()
        env_cfg = load_env_config(ultra_spine_env.ENV_IDS[self.env_id], **self.env_kwargs)  # raises ConfigError
        self._validate_env(env_cfg)
        if self.distill is not None:
            self._validate_distill()
        if self.action_mode != "speed" and env_cfg.action_curve != "linear":
            raise ConfigError(
                f"action_mode {self.action_mode!r} drives the env's linear speed action; the env's action_curve is "
                f"{env_cfg.action_curve!r} (expected 'linear', or action_mode 'speed')",
                key="env_kwargs.action_curve",
            )

    def _validate_hyperparams(self) -> None:
        """The algorithm takes the learning-rate schedule, and each hyperparameter is its own and in range."""
        if self.algo in SBX_ALGOS and self.lr_schedule != "constant":
            raise ConfigError(
                f"algo {self.algo!r} takes a constant learning rate (SBX builds its optimisers with one), got "
                f"lr_schedule {self.lr_schedule!r}",
                key="lr_schedule",
            )
        allowed = hyperparameter_names(self.algo)
        for key, value in self.hyperparams.items():
            if key not in allowed:
                raise ConfigError(
                    f"unknown {self.algo} hyperparameter {key!r}{did_you_mean(key, allowed)}; expected one of "
                    f"{sorted(allowed)}",
                    key=f"hyperparams.{key}",
                )
            if value is None and key in HYPER_NONE:
                continue
            if key in HYPER_EXCLUDED and value == HYPER_EXCLUDED[key][0] and not isinstance(value, bool):
                raise ConfigError(f"value {value!r}: {HYPER_EXCLUDED[key][1]}", key=f"hyperparams.{key}")
            if key in HYPER_RANGES:
                _check_hyper_range(key, value)

    def _validate_policy_kwargs(self) -> None:
        """`policy_kwargs` holds only `POLICY_KWARGS`: net_arch a list of layer sizes, log_std_init in [-10, 2]."""
        net_arch = self.policy_kwargs.get("net_arch")
        if net_arch is not None and (
            not isinstance(net_arch, list) or not all(isinstance(n, int) and 0 < n <= 4096 for n in net_arch)
        ):
            raise ConfigError(
                f"net_arch must be a list of layer sizes (1..4096), got {net_arch!r}", key="policy_kwargs.net_arch"
            )
        unknown = set(self.policy_kwargs) - set(POLICY_KWARGS)
        if unknown:
            raise ConfigError(
                f"unsupported policy_kwargs {sorted(unknown)}{did_you_mean(sorted(unknown)[0], POLICY_KWARGS)}; "
                f"supported: {list(POLICY_KWARGS)}",
                key="policy_kwargs",
            )
        log_std = self.policy_kwargs.get("log_std_init", 0.0)
        if isinstance(log_std, bool) or not isinstance(log_std, (int, float)) or not -10 <= log_std <= 2:
            raise ConfigError(
                f"log_std_init must be a number in [-10, 2], got {log_std!r}", key="policy_kwargs.log_std_init"
            )

    def _validate_env(self, env_cfg: EnvConfig) -> None:
        """The env config's reward terms are its task's, and its privileged entries go to the critic only."""
        terms = task_class(env_cfg.task).reward_terms
        for name in env_cfg.reward:  # what the env checks when it is made, before a run folder exists
            if name not in terms:
                raise ConfigError(
                    f"unknown reward term {name!r}{did_you_mean(name, terms)}; task {env_cfg.task!r} has "
                    f"{sorted(terms)}",
                    key=f"env_kwargs.reward.{name}",
                )
        if self.critic_only:
            self._validate_critic_only(env_cfg)
        for name in env_cfg.privileged_entries:
            if name not in self.critic_only:
                raise ConfigError(
                    f"the env publishes the privileged {name} entry, which no sensor of the spine measures; list it "
                    f"in critic_only (PPO's critic alone sees it) or leave observe_{name} off",
                    key=f"env_kwargs.observe_{name}",
                )

    def _validate_distill(self) -> None:
        """A distillation runs with PPO on the env's speed action, from a teacher that exists, on envs it reads."""
        if self.algo != "ppo":
            raise ConfigError(
                f"distill trains an actor-critic's actor and critic before PPO: algo 'ppo', got {self.algo!r}",
                key="distill",
            )
        if self.action_mode != "speed":
            raise ConfigError(
                f"distill regresses the env's own action (spindle speeds): action_mode 'speed', got "
                f"{self.action_mode!r}",
                key="action_mode",
            )
        _check_teacher(self.distill.teacher)
        if self.vec_env == "subproc":
            raise ConfigError(
                "distill reads the training envs (the teacher's observations and hardware): vec_env native or "
                "dummy, not subproc",
                key="vec_env",
            )

    def _validate_device(self) -> None:
        """`device` names a device, is set only for vec_env warp, and n_envs over 256 come with vec_env warp."""
        if not re.fullmatch(r"cpu|cuda(:\d+)?", str(self.device)):
            raise ConfigError(f"device {self.device!r}: expected cpu, cuda or cuda:<index>", key="device")
        if self.vec_env != "warp" and self.device != "cpu":
            raise ConfigError(
                f"device {self.device!r} is vec_env warp's (the MuJoCo Warp backend); vec_env is {self.vec_env!r}",
                key="device",
            )
        if self.n_envs > 256 and self.vec_env != "warp":
            raise ConfigError(
                f"n_envs {self.n_envs} over 256 needs vec_env warp (a GPU batch); vec_env is {self.vec_env!r}",
                key="n_envs",
            )

    @property
    def policy_device(self) -> str:
        """Where SB3 puts the policy: the warp backend's CUDA device, else the CPU."""
        return self.device if self.vec_env == "warp" else "cpu"

    def observation_structure(self, env_cfg: EnvConfig | None = None) -> ObservationStructure:
        """The observation layout of this run's env (`ObservationStructure`; no MuJoCo model is built)."""
        from ultra_spine_env.core import design_of, observation_structure_of

        env_cfg = env_cfg or load_env_config(ultra_spine_env.ENV_IDS[self.env_id], **self.env_kwargs)
        return observation_structure_of(design_of(env_cfg), env_cfg)

    def _validate_critic_only(self, env_cfg: EnvConfig) -> None:
        if self.algo != "ppo":
            raise ConfigError(
                f"critic_only needs an actor-critic with one critic over the observation: algo 'ppo', got "
                f"{self.algo!r}",
                key="critic_only",
            )
        structure = self.observation_structure(env_cfg)
        missing = [name for name in self.critic_only if name not in structure]
        if missing:
            raise ConfigError(
                f"critic_only names {missing}, not entries of this env's observation {list(structure.sizes())} "
                "(an optional entry needs its observe_* switch in env_kwargs, e.g. observe_gear_ratio_error: true)",
                key="critic_only",
            )

    def to_file_dict(self) -> dict:
        """The YAML form: `{env_id: {...}}`."""
        body = dataclasses.asdict(self)
        body["critic_only"] = list(body["critic_only"])
        env_id = body.pop("env_id")
        return {env_id: body}


def _check_hyper_range(key: str, value: Any) -> None:
    """A hyperparameter of `HYPER_RANGES` is a number (a whole one where its low end is) in its range.

    Raises:
        ConfigError: not a number, or out of range (key hyperparams.<key>).
    """
    lo, hi, lo_open = HYPER_RANGES[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        expected = "a whole number (int)" if isinstance(lo, int) else "a number (float)"
        raise ConfigError(type_error(value, expected), key=f"hyperparams.{key}")
    if not ((value > lo if lo_open else value >= lo) and value <= hi):
        left = "(" if lo_open else "["
        raise ConfigError(
            f"value {value!r} is out of range, expected a number in {left}{lo}, {hi}]",
            key=f"hyperparams.{key}",
        )


def _check_teacher(teacher: str) -> None:
    """A distillation teacher must be a privileged controller, a baseline, or a policy that exists.

    Raises:
        ConfigError: none of these (key distill.teacher).
    """
    from ..controllers.privileged import PRIVILEGED
    from ..controllers.registry import BASELINES
    from ..runs import resolve_policy

    if teacher in PRIVILEGED or teacher in BASELINES:
        return
    try:
        resolve_policy(teacher)
    except CheckpointError as err:
        raise ConfigError(
            f"teacher {teacher!r} is neither a privileged controller {sorted(PRIVILEGED)}, nor a baseline "
            f"{sorted(BASELINES)}, nor a policy ({err})",
            key="distill.teacher",
        ) from None


def _set_dotted(data: dict, dotted: str, value: Any, source: str) -> None:
    keys = dotted.split(".")
    node = data
    for k in keys[:-1]:
        child = node.get(k)
        if child is None:
            child = node[k] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"--set {dotted}: '{k}' is not a mapping", source=source, key=dotted)
        node = child
    node[keys[-1]] = value


def parse_value(raw: str) -> Any:
    """A command-line value in YAML, with numbers like `1e-3` read as numbers (YAML 1.1 reads them as text).

    Raises:
        yaml.YAMLError: not valid YAML.
    """
    value = yaml.safe_load(raw)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def parse_overrides(pairs: Sequence[str]) -> list[tuple[str, Any]]:
    """`key=value` strings (values in YAML) -> [(dotted key, value)]."""
    out = []
    for pair in pairs:
        if "=" not in pair:
            raise ConfigError(f"--set expects key=value, got {pair!r}", key=pair)
        key, raw = pair.split("=", 1)
        try:
            value = parse_value(raw)
        except yaml.YAMLError as err:
            raise ConfigError(f"--set {key}: value {raw!r} is not valid YAML: {err}", key=key) from None
        out.append((key.strip(), value))
    return out


def train_config_names() -> list[str]:
    """The names of the shipped configs (configs/train/, in a checkout or a wheel)."""
    return sorted(q.stem for q in TRAIN_CONFIG_DIR.glob("*.yaml")) if TRAIN_CONFIG_DIR.is_dir() else []


def resolve_train_config(path_or_name: str | Path) -> Path:
    """A training config's path: the file itself, or a shipped config's (`configs/train/<name>.yaml`).

    Raises:
        ConfigError: neither exists.
    """
    p = Path(path_or_name)
    if p.is_file():
        return p
    candidate = TRAIN_CONFIG_DIR / (p.name if p.suffix else f"{p.name}.yaml")
    if p.parent == Path(".") and candidate.is_file():
        return candidate
    names = train_config_names()
    raise ConfigError(
        f"training config {str(path_or_name)!r} not found (a YAML file, or one of the names in "
        f"{TRAIN_CONFIG_DIR}: {names or 'none'}){did_you_mean(p.stem, names)}",
        source=str(path_or_name),
    )


def _base_path(path: Path, base: str) -> Path:
    """Where the config at `path` finds its `base`: a path (with a folder or a suffix) relative to the
    config's folder; a bare name beside the config, then under configs/train/.

    Raises:
        ConfigError: no such file.
    """
    as_path = Path(base)
    if as_path.is_absolute() or as_path.parent != Path(".") or as_path.suffix:
        tried = [path.parent / as_path]
    else:
        tried = list(dict.fromkeys([path.parent / f"{base}.yaml", TRAIN_CONFIG_DIR / f"{base}.yaml"]))  # may be one
    for candidate in tried:
        if candidate.is_file():
            return candidate
    names = train_config_names()
    raise ConfigError(
        f"base {base!r}: no such training config (looked for {', '.join(map(str, tried))}; "
        f"the names in {TRAIN_CONFIG_DIR}: {names or 'none'})",
        source=str(path),
        key="base",
    )


def _read_with_bases(path: Path, chain: tuple[Path, ...] = ()) -> tuple[Any, list[Path]]:
    """(a config file's contents with its `base:` resolved, the bases it went through, nearest first)."""
    data = load_yaml(path)
    if not (isinstance(data, Mapping) and len(data) == 1):
        return data, []  # train_config_from_data says what is wrong
    ((env_id, body),) = data.items()
    if not (isinstance(body, Mapping) and "base" in body):
        return data, []
    base = body["base"]
    if not isinstance(base, str) or not base:
        raise ConfigError(f"base {base!r}: expected a training config's name or path", source=str(path), key="base")
    chain = (*chain, path.resolve())
    base_path = _base_path(path, base)
    if base_path.resolve() in chain:
        names = " -> ".join(p.stem for p in (*chain, base_path))
        raise ConfigError(f"base {base!r}: the configs' bases form a cycle ({names})", source=str(path), key="base")
    base_data, bases = _read_with_bases(base_path, chain)
    if not (
        isinstance(base_data, Mapping) and len(base_data) == 1 and isinstance(next(iter(base_data.values())), Mapping)
    ):
        raise ConfigError(f"base {base!r} ({base_path}) is not a training config", source=str(path), key="base")
    ((base_id, base_body),) = base_data.items()
    if base_id != env_id:
        raise ConfigError(f"base {base!r} is a config of {base_id!r}, not of {env_id!r}", source=str(path), key="base")
    merged = {env_id: deep_merge(base_body, {k: v for k, v in body.items() if k != "base"})}
    return merged, [base_path, *bases]


def read_train_config_data(path: str | Path) -> Any:
    """A training config file's contents (`{env_id: {...}}`) with its `base:` resolved: a config that names
    another of the same env id (`base: ppo_bend_worst`) holds only what differs; its settings are laid over
    the base's (mappings merge key by key, other values replace). A bare name is looked for beside the
    file, then under configs/train/; a path (`base: ../other.yaml`) is relative to the file's folder.

    Raises:
        ConfigError: a base that is not found, is not a name, has another env id, or leads back to the file.
    """
    return _read_with_bases(resolve_train_config(path))[0]


def load_train_config(
    path: str | Path = DEFAULT_CONFIG, overrides: Sequence[tuple[str, Any]] = (), **fields: Any
) -> TrainConfig:
    """Load a training config file (`{env_id: {...}}`, a path or a name under configs/train/, its `base:`
    resolved), apply dotted overrides and field values."""
    path = resolve_train_config(path)
    data, bases = _read_with_bases(path)
    source = f"{path} (base: {' -> '.join(b.name for b in bases)})" if bases else str(path)
    return train_config_from_data(data, overrides, source=source, **fields)


def train_config_from_data(
    data: Any, overrides: Sequence[tuple[str, Any]] = (), source: str | None = None, **fields: Any
) -> TrainConfig:
    """A training config from its file's contents (`{env_id: {...}}`), with dotted overrides and field values
    applied; `source` names it in errors."""
    if not isinstance(data, Mapping) or len(data) != 1:
        raise ConfigError("a training config holds exactly one env id as its top-level key", source=source)
    ((env_id, body),) = data.items()
    if not isinstance(body, Mapping):
        raise ConfigError(f"the settings under {env_id!r} must be a mapping", source=source, key=str(env_id))
    body = copy.deepcopy(dict(body))
    for key, value in overrides:
        _set_dotted(body, key, value, str(source))
    body.update({k: v for k, v in fields.items() if v is not None})
    body["env_id"] = env_id
    return from_mapping(TrainConfig, body, source=source)
