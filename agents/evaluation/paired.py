"""Paired, seeded evaluation of controllers (baselines or SB3 policies) on an env id.

Every controller meets the same targets and start states: episode i is reset with seed + i, and
each episode depends only on its seed, so results are the same whichever process runs it
(`workers`) and are merged in seed order. `paired_report` is what `ultra-spine evaluate` runs: the
evaluation and its JSON document.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

import ultra_spine_env  # noqa: F401  (registers the ids)
from ultra_spine_env.env_config import EnvConfig, deep_merge, load_env_config
from ultra_spine_env.errors import CheckpointError

from ..controllers.policy import (
    PolicyEnv,
    check_policy_env,
    env_config_differences,
    load_policy,
    policy_env,
    policy_label,
    trained_action_curve,
)
from ..controllers.privileged import PRIVILEGED, make_privileged
from ..controllers.registry import make_baseline
from ..runs import RunFolder, model_files, portable_policy_path
from .episodes import EpisodeResult, Evaluations, run_episode, summarize
from .reports import evaluation_report

#: Seeds of held-out evaluation episodes start here (training uses small seeds).
EVAL_SEED = 1_000_000

#: Env keys that shape the observation (EnvConfig's `observe_*`) or the action's meaning (`action_curve`): a
#: policy's run config sets them for the env it is evaluated in.
POLICY_ENV_KEYS = (
    *(f.name for f in dataclasses.fields(EnvConfig) if f.name.startswith("observe_")),
    "action_curve",
)


@dataclass(frozen=True)
class ControllerSpec:
    """A controller that any process can build: a baseline by name or an SB3 policy file.

    Attributes:
        kind: "baseline" or "policy".
        source: the baseline's name (`controllers.registry.BASELINES`) or the policy zip's path.
        label: the name results are reported under (default: the baseline's name, with `@<file stem>` of its
            `model`, or the policy's folder name for `<folder>/model.zip`, else the file's stem).
        model: a baseline's internal model, a hardware file's path (docs/lab.md; None: the nominal design).
    """

    kind: str
    source: str
    label: str = ""
    model: str | None = None

    def __post_init__(self):
        if self.kind not in ("baseline", "policy"):
            raise ValueError(f"ControllerSpec kind must be 'baseline' or 'policy', got {self.kind!r}")
        if self.model is not None and self.kind != "baseline":
            raise ValueError(f"a hardware file as internal model is for a baseline, not a {self.kind}")
        if not self.label:
            if self.kind == "baseline":
                label = self.source if self.model is None else f"{self.source}@{Path(self.model).stem}"
            else:
                label = policy_label(self.source)
            object.__setattr__(self, "label", label)

    @property
    def reported_source(self) -> str:
        """The source as reports and recordings record it: a baseline's name (and its model's path), a shipped
        policy's zip relative to the package (`portable_policy_path`), any other policy's path as given."""
        if self.kind == "policy":
            return portable_policy_path(self.source)
        return self.source if self.model is None else f"{self.source} (model {self.model})"

    def build(self, env: gym.Env):
        """The controller for `env` (a baseline for its config, or the loaded policy).

        Raises:
            ValueError: unknown baseline name.
            CheckpointError: the policy file is missing, unreadable, or its observation space does not
                match `env`'s.
        """
        if self.kind == "baseline":
            return make_baseline(self.source, env, self.model)
        policy = load_policy(self.source)
        model = getattr(getattr(policy, "policy", policy), "model", None)  # inside an action-mode wrapper
        expected = env.observation_space.shape
        got = getattr(getattr(model, "observation_space", None), "shape", None)
        if got != expected:
            raise CheckpointError(
                f"policy {self.source} observes shape {got}, the env {env.spec.id if env.spec else ''} gives {expected}"
            )
        trained, curve = trained_action_curve(self.source), env.unwrapped.config.action_curve
        if trained is not None and trained != curve:
            raise CheckpointError(
                f"policy {self.source} was trained with action_curve={trained}, the env has action_curve={curve}: "
                "its actions would mean other speeds (set action_curve in --env-kwargs, or evaluate it apart)"
            )
        policy.name = self.label
        return policy


class PrivilegedSpec(ControllerSpec):
    """A `ControllerSpec` of a privileged controller (`PRIVILEGED`), for the paired evaluation (`evaluate_many`,
    any number of workers): it builds the controller on the env it is given, whose hardware it reads."""

    def __post_init__(self):
        if self.source not in PRIVILEGED:
            raise ValueError(f"unknown privileged controller {self.source!r}; expected one of {sorted(PRIVILEGED)}")
        object.__setattr__(self, "kind", "privileged")
        if not self.label:
            object.__setattr__(self, "label", self.source)

    @property
    def reported_source(self) -> str:
        return self.source

    def build(self, env: gym.Env):
        return make_privileged(self.source, env)


def make_env(env_id: str, env_kwargs: dict | None = None, hardware: str | None = None) -> gym.Env:
    """`gym.make(env_id, **env_kwargs)`, every episode on the robot of the hardware file `hardware` where given
    (the env's `hardware=`, `hardware_file.pinned_kwargs`)."""
    kwargs = dict(env_kwargs or {})
    if hardware is None:
        return gym.make(env_id, **kwargs)
    from ultra_spine_env.core import design_of
    from ultra_spine_env.env_config import load_env_config
    from ultra_spine_env.hardware_file import load, pinned_kwargs

    design = design_of(load_env_config(ultra_spine_env.ENV_IDS[env_id], **kwargs))
    return gym.make(env_id, **kwargs, **pinned_kwargs(load(hardware, design), design))


def evaluate(
    controller,
    env_id: str,
    episodes: int,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    workers: int = 1,
    record_path: str | Path | None = None,
    record_every: int = 1,
    hardware: str | None = None,
) -> tuple[dict[str, Any], list[EpisodeResult]]:
    """Run `episodes` paired episodes (seeds seed, seed+1, ...) and summarise them.

    Args:
        controller: anything with SB3's `predict` (a baseline, an `SB3Policy`, an SB3 model), or a
            `ControllerSpec`; `workers` > 1 needs a `ControllerSpec` (each process builds its own).
        env_id: a registered env id; `env_kwargs` are passed to `gym.make`.
        progress: called with 1 after each episode (e.g. a tqdm bar's `update`).
        workers: processes to split the episodes over; results are the same for any number.
        record_path: write every `record_every`-th episode (from the first) to this rerun `.rrd`
            file (see `ultra_spine_env.recording.RecordRerun`); only with `workers` = 1.
        hardware: a hardware file: every episode on that robot (`make_env`).

    Returns:
        (the `summarize` dict, the episodes' results in seed order).
    """
    if record_path is not None and workers > 1:
        raise ValueError("record_path needs workers=1 (the recording is written by this process)")
    if workers > 1:
        if not isinstance(controller, ControllerSpec):
            raise ValueError("workers > 1 needs a ControllerSpec (a controller object cannot be rebuilt elsewhere)")
        out = evaluate_many(
            [controller], env_id, episodes, seed, env_kwargs, progress, workers=workers, hardware=hardware
        )
        return out[controller.label]
    env = make_env(env_id, env_kwargs, hardware)
    if record_path is not None:
        from ultra_spine_env.recording import RecordRerun

        label = controller.label if isinstance(controller, ControllerSpec) else getattr(controller, "name", "")
        env = RecordRerun(
            env, record_path, every=record_every, properties={"env_id": env_id, "controller": label, "seed": seed}
        )
    results = []
    try:
        ctrl = controller.build(env) if isinstance(controller, ControllerSpec) else controller
        for i in range(episodes):
            results.append(run_episode(env, ctrl, seed + i))
            if progress is not None:
                progress(1)
    finally:
        env.close()
    return summarize(results), results


def evaluate_many(
    specs: Sequence[ControllerSpec],
    env_id: str,
    episodes: int,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    workers: int = 1,
    hardware: str | None = None,
) -> dict[str, tuple[dict[str, Any], list[EpisodeResult]]]:
    """`evaluate` every controller of `specs` on the same `episodes` seeds, over `workers` processes (every
    episode on the hardware file `hardware` where given).

    Returns:
        {label: (summary, results in seed order)}, in the order of `specs`.

    Raises:
        ValueError: repeated labels, or `episodes` or `workers` below 1.
    """
    labels = [s.label for s in specs]
    if len(set(labels)) != len(labels):
        raise ValueError(f"controller labels must be unique, got {labels}")
    if episodes < 1 or workers < 1:
        raise ValueError(f"episodes and workers must be >= 1, got {episodes} and {workers}")
    kwargs = dict(env_kwargs or {})
    tasks = [(i, seed + k) for i in range(len(specs)) for k in range(episodes)]
    done: dict[tuple[int, int], EpisodeResult] = {}
    if workers == 1:
        env = make_env(env_id, kwargs, hardware)
        try:
            for i, spec in enumerate(specs):
                ctrl = spec.build(env)
                for k in range(episodes):
                    done[i, seed + k] = run_episode(env, ctrl, seed + k)
                    if progress is not None:
                        progress(1)
        finally:
            env.close()
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn: a fresh interpreter per worker (fork would copy torch's and MuJoCo's thread state).
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(tasks)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
            initargs=(env_id, kwargs, tuple(specs), hardware),
        )
        try:
            futures = {pool.submit(_worker_episode, i, s): (i, s) for i, s in tasks}
            for future in as_completed(futures):
                done[futures[future]] = future.result()
                if progress is not None:
                    progress(1)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    out = {}
    for i, spec in enumerate(specs):
        results = [done[i, seed + k] for k in range(episodes)]
        out[spec.label] = (summarize(results), results)
    return out


_WORKER: dict[str, Any] = {}


def _worker_init(env_id: str, env_kwargs: dict, specs: tuple[ControllerSpec, ...], hardware: str | None = None) -> None:
    """Build the env once per worker process; controllers are built on first use."""
    if any(s.kind == "policy" for s in specs):
        import torch

        torch.set_num_threads(1)  # one core per worker
    _WORKER.update(env=make_env(env_id, env_kwargs, hardware), specs=specs, controllers={})


def _worker_episode(index: int, seed: int) -> EpisodeResult:
    env, controllers = _WORKER["env"], _WORKER["controllers"]
    if index not in controllers:
        controllers[index] = _WORKER["specs"][index].build(env)
    return run_episode(env, controllers[index], seed)


def with_policy_observation(env_kwargs: Mapping[str, Any], specs: Sequence[ControllerSpec]) -> dict[str, Any]:
    """`env_kwargs` plus the observation and action keys (`POLICY_ENV_KEYS`) of the policies' run configs
    that `env_kwargs` does not set, so a policy trained on an extra observation entry (or a cubic action
    curve) is evaluated on it.

    Raises:
        ValueError: two policies trained with different values of such a key that `env_kwargs` leaves open.
    """
    out, origin = dict(env_kwargs), {}
    for s in specs:
        if s.kind != "policy" or (config := model_files(s.source).config) is None:
            continue
        _, body = RunFolder(config.parent).read_config()
        for key, value in (body.get("env_kwargs") or {}).items():
            if key not in POLICY_ENV_KEYS or key in env_kwargs:
                continue
            if key in out and out[key] != value:
                raise ValueError(
                    f"policies {origin[key]} and {s.label} were trained with {key}={out[key]} and {value}: "
                    f"evaluate them apart, or set {key} in --env-kwargs"
                )
            out[key], origin[key] = value, s.label
    return out


#: The env of an evaluation without a policy, or of policies without a run config.
DEFAULT_ENV_ID = "UltraSpine/Bend-v3"


def env_for_policies(
    specs: Sequence[ControllerSpec],
    env_id: str | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    force: bool = False,
) -> tuple[str, dict[str, Any]]:
    """The env id and env kwargs to evaluate `specs` on: the env the policies were trained on (their run
    configs, `policy_env`), unless told otherwise.

    - `env_id` None: the policies' id (an older version maps to the current one), else `DEFAULT_ENV_ID`.
    - `env_kwargs`: laid over the policies' kwargs (`deep_merge`); what they leave open stays the policies'.
    - An `env_id` or `env_kwargs` that contradicts a policy's env (another id, or a changed env config beyond
      the reward weights) is refused naming both, unless `force` (a policy on other hardware on purpose).
    - Policies trained on different envs are refused (one paired evaluation has one env), unless `force`:
      then `env_id` (else the first policy's) with `env_kwargs` laid over the first policy's kwargs.

    Raises:
        ValueError: naming the policies and the envs at odds (with how to proceed).
    """
    trained: list[tuple[str, PolicyEnv]] = []
    for s in specs:
        if s.kind == "policy":
            try:
                env = policy_env(s.source)
            except CheckpointError as err:
                raise ValueError(f"policy {s.label}: {err}") from None
            if env is not None:
                trained.append((s.label, env))
    if not trained:
        return env_id or DEFAULT_ENV_ID, dict(env_kwargs or {})
    (first_label, first), *others = trained
    if force:  # on purpose: env_id (else the first policy's) with env_kwargs laid over the first policy's
        return env_id or first.env_id, deep_merge(first.env_kwargs, env_kwargs or {})
    for label, env in others:
        if env.env_id != first.env_id or env_config_differences(first.env_config(), env.env_config()):
            raise ValueError(
                f"policies {first_label} and {label} were trained on different envs ({first.describe()}; "
                f"{env.describe()}): evaluate them apart, or add --force-env to run both on one env"
            )
    for label, env in trained:
        try:
            check_policy_env(label, env, env_id or env.env_id, dict(env_kwargs or {}))
        except CheckpointError as err:
            raise ValueError(
                f"{err}; leave --env and --env-kwargs out to use the policy's, or add --force-env to run it on "
                "this env on purpose"
            ) from None
    return env_id or first.env_id, deep_merge(first.env_kwargs, env_kwargs or {})


def paired_report(
    specs: Sequence[ControllerSpec],
    env_id: str,
    episodes: int,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    workers: int = 1,
    hardware: str | None = None,
) -> tuple[dict[str, Any], Evaluations]:
    """`evaluate_many` and its JSON document (`evaluation_report`, with each controller's reported source and
    the env's success thresholds, and the pinned `hardware` file where given).

    Returns:
        (the report, the evaluations {label: (summary, results in seed order)}).
    """
    kwargs = dict(env_kwargs or {})
    evaluations = evaluate_many(specs, env_id, episodes, seed, kwargs, progress, workers=workers, hardware=hardware)
    config = load_env_config(ultra_spine_env.ENV_IDS[env_id], **kwargs)
    sources = {s.label: s.reported_source for s in specs}
    thresholds = (config.success_orientation, config.success_position)
    report = evaluation_report(evaluations, env_id, seed, kwargs, sources, thresholds)
    if hardware is not None:
        report["hardware"] = str(hardware)
    return report, evaluations
