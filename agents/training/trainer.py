"""Training with Stable-Baselines3: the model of a config, a run from scratch or from its newest checkpoint,
and the final paired evaluation against both baselines.

A run folder (`ultra_spine_agents.runs.RunFolder`) holds config.yml (the resolved config), command.txt,
model.zip, vecnormalize.pkl, checkpoints/, tb/ (TensorBoard), monitor/, eval/ (held-out evaluations:
curve.jsonl, evaluations.npz), status.json and evaluation.json (the final paired evaluation).

Ctrl-C (SIGINT) and SIGTERM (what a cluster's scheduler sends before it kills a job) stop a run alike: the model
and a checkpoint are saved, status.json says "interrupted", and `KeyboardInterrupt` (for SIGTERM its subclass
`Terminated`) is raised on to the caller. SIGTERM is taken where `train` runs in the main thread (train.py,
`ultra-spine train`; Python delivers signals to the main thread only); a Ray Tune trial runs in a worker thread,
where Ray's own stop applies and the trial's checkpoints are what `ultra-spine sweep --resume` continues.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from tqdm import tqdm

import ultra_spine_env
from ultra_spine_env.errors import CheckpointError

from ..algorithms import algo_class, update_threads
from ..controllers.policy import load_policy
from ..controllers.registry import make_baseline
from ..evaluation.paired import evaluate
from ..evaluation.reports import oracle_summary
from ..evaluation.significance import paired_successes
from ..runs import RunFolder
from .callbacks import Progress, held_out_eval_callback, pruning_checkpoint_callback, time_box_callback
from .config import TrainConfig
from .policies import AsymmetricActorCriticPolicy, critic_only_indices
from .vec import make_vec_env


class Terminated(KeyboardInterrupt):
    """SIGTERM during training, handled as Ctrl-C (a `KeyboardInterrupt`): the run is saved first."""


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM raises `Terminated` in the main thread (once: a second SIGTERM during the save that
    follows is ignored); elsewhere (a worker thread, where Python takes no signal handler) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def handler(signum: int, frame) -> None:
        nonlocal raised
        if not raised:
            raised = True
            raise Terminated(f"signal {signal.Signals(signum).name}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class LinearSchedule:
    """SB3 learning-rate schedule: from `start` at the run's beginning to `start * final` at its end
    (SB3 passes the remaining progress, 1 -> 0). A class, so that checkpoints pickle it."""

    def __init__(self, start: float, final: float):
        self.start, self.final = start, final

    def __call__(self, progress_remaining: float) -> float:
        return self.start * (self.final + (1.0 - self.final) * progress_remaining)


def learning_rate(cfg: TrainConfig) -> float | LinearSchedule:
    """The learning rate SB3 gets: `hyperparams.learning_rate` (SB3's 3e-4 where unset), as a `LinearSchedule`
    to `lr_final` of it with `lr_schedule: linear`."""
    lr0 = cfg.hyperparams.get("learning_rate", 3e-4)
    return LinearSchedule(float(lr0), cfg.lr_final) if cfg.lr_schedule == "linear" else lr0


# --- building ---
def build_model(
    cfg: TrainConfig, n_envs: int | None = None, seed: int | None = None, run: RunFolder | None = None
) -> tuple[BaseAlgorithm, VecEnv]:
    """The SB3 model and its (normalised) vectorised env for `cfg`. Returns (model, vec_env)."""
    torch.set_num_threads(1)  # rollouts and evaluations; the update takes cfg.torch_threads
    n_envs = n_envs or cfg.n_envs
    seed = cfg.seed if seed is None else seed
    venv = make_vec_env(cfg, n_envs, seed, None if run is None else run.monitor_dir)
    if cfg.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0)
    kwargs = dict(cfg.hyperparams)
    if cfg.lr_schedule == "linear":
        kwargs["learning_rate"] = learning_rate(cfg)
    if cfg.action_noise_std > 0:
        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), cfg.action_noise_std * np.ones(n))
    policy_kwargs = dict(cfg.policy_kwargs)
    policy = cfg.policy
    if cfg.critic_only:
        policy = AsymmetricActorCriticPolicy
        policy_kwargs["critic_only"] = critic_only_indices(cfg.observation_structure(), cfg.critic_only)
    model = algo_class(cfg.algo, update_threads(cfg.torch_threads))(
        policy,
        venv,
        seed=seed,
        verbose=0,
        device=cfg.policy_device,
        policy_kwargs=policy_kwargs or None,
        tensorboard_log=None if run is None else str(run.tb_dir),
        **kwargs,
    )
    if run is None:  # no run folder, no logs (SB3's own logger would make a folder under /tmp for nothing)
        model.set_logger(Logger(folder=None, output_formats=[]))
    return model, venv


# --- checkpoints ---
def checkpoints(run_dir: str | Path) -> list[tuple[int, Path]]:
    """The run's checkpoint zips, oldest first, as (timesteps, path)."""
    return RunFolder(run_dir).checkpoints()


def load_checkpoint(cfg: TrainConfig, run_dir: str | Path, n_envs: int) -> tuple[BaseAlgorithm, VecEnv, int]:
    """The newest readable checkpoint of `run_dir` as (model, venv, timesteps).

    A truncated or corrupt newest checkpoint is reported and the previous one is used. A linear learning-rate
    schedule is `cfg`'s (`learning_rate`), not the one the checkpoint pickled with a reference to the module
    that trained it: a run made by an older layout of this package resumes too.

    Raises:
        CheckpointError: no checkpoint, or none of them readable.
    """
    torch.set_num_threads(1)  # rollouts and evaluations, as build_model
    run = RunFolder(run_dir)
    found = run.checkpoints()
    if not found:
        raise CheckpointError(f"no checkpoint to resume from in {run.checkpoint_dir} (model_<steps>_steps.zip)")
    schedule = {"learning_rate": learning_rate(cfg), "lr_schedule": None} if cfg.lr_schedule == "linear" else None
    problems = []
    for steps, path in reversed(found):
        _, vecnorm, replay = run.checkpoint_paths(steps)
        try:
            venv = make_vec_env(cfg, n_envs, cfg.seed + steps, run.resume_monitor_dir(steps))
            if cfg.normalize:
                if not vecnorm.is_file():
                    raise CheckpointError(f"normalisation stats {vecnorm.name} are missing")
                venv = VecNormalize.load(str(vecnorm), venv)
            cls = algo_class(cfg.algo, update_threads(cfg.torch_threads))
            model = cls.load(
                path, env=venv, device=cfg.policy_device, tensorboard_log=str(run.tb_dir), custom_objects=schedule
            )
            if replay.is_file() and hasattr(model, "load_replay_buffer"):
                model.load_replay_buffer(replay)
            if problems:
                print(
                    f"resume: using checkpoint {path.name} ({steps} steps); skipped: {'; '.join(problems)}",
                    file=sys.stderr,
                )
            return model, venv, model.num_timesteps
        except Exception as err:  # noqa: BLE001 - any unreadable file: report it, try the previous one
            problems.append(f"{path.name}: {type(err).__name__}: {str(err)[:200]}")
    raise CheckpointError(f"no readable checkpoint in {run.checkpoint_dir}: {'; '.join(problems)}")


# --- running ---
def _save_all(model: BaseAlgorithm, run: RunFolder, checkpoint: bool = False) -> None:
    """model.zip + vecnormalize.pkl in the run folder, and (with `checkpoint`) a checkpoint for --resume."""
    model.save(run.model_path)
    venv = model.get_env()
    if isinstance(venv, VecNormalize):
        venv.save(str(run.vecnormalize_path))
    if checkpoint:
        run.checkpoint_dir.mkdir(exist_ok=True)
        zip_path, vecnorm, replay = run.checkpoint_paths(model.num_timesteps)
        model.save(zip_path)
        if isinstance(venv, VecNormalize):
            venv.save(str(vecnorm))
        if hasattr(model, "save_replay_buffer"):
            model.save_replay_buffer(replay)


def final_evaluation(cfg: TrainConfig, run_dir: str | Path, episodes: int) -> dict:
    """The trained policy and both baselines on the same `episodes` held-out targets."""
    run = RunFolder(run_dir)
    env = gym.make(cfg.env_id, **cfg.env_kwargs)
    controllers = {
        "policy": load_policy(run.model_path),
        "ik_open_loop": make_baseline("ik_open_loop", env),
        "ik_feedback": make_baseline("ik_feedback", env),
    }
    results, successes = {}, {}
    tty = sys.stderr.isatty()
    if not tty:
        print(f"final evaluation: {episodes} held-out episodes of {', '.join(controllers)}", file=sys.stderr)
    with tqdm(total=episodes * len(controllers), desc="final evaluation", unit="episode", disable=not tty) as bar:
        for name, ctrl in controllers.items():
            results[name], per_episode = evaluate(
                ctrl, cfg.env_id, episodes, env_kwargs=cfg.env_kwargs, progress=bar.update
            )
            successes[name] = [r.success for r in per_episode]
    out = {"env_id": cfg.env_id, "env_kwargs": cfg.env_kwargs, "episodes": episodes, "controllers": results}
    oracle = oracle_summary(per_episode)
    if oracle is not None:  # the set-point tasks: the best static angles of each episode's hardware
        out["oracle"] = oracle
    # The policy against each baseline on the same episodes: the discordant ones and the exact McNemar test.
    out["paired"] = {b: paired_successes(successes["policy"], successes[b]) for b in controllers if b != "policy"}
    out["successes"] = successes
    run.write_evaluation(out)
    return out


def format_final_table(evaluation: dict) -> str:
    """Success [%] and final errors [mrad], [mm] per controller (and the RMS errors along the run of a tracking
    task): the units of `ultra-spine evaluate`'s tables."""
    tracking = ultra_spine_env.is_tracking_id(evaluation["env_id"], evaluation.get("env_kwargs"))
    extra = f"{'RMS rot [mrad]':>16}{'RMS pos [mm]':>14}" if tracking else ""
    head = (
        f"{'controller':<14}{'success [%]':>12}{'rot mean [mrad]':>17}{'rot p95':>9}{'pos mean [mm]':>15}{'pos p95':>9}"
    )
    lines = [f"final evaluation: {evaluation['episodes']} held-out episodes on {evaluation['env_id']}", head + extra]
    for name, s in evaluation["controllers"].items():
        rot, pos = s["orientation_error_rad"], s["position_error_m"]
        line = (
            f"{name:<14}{s['success_rate'] * 100:>12.0f}{rot['mean'] * 1e3:>17.1f}{rot['p95'] * 1e3:>9.1f}"
            f"{pos['mean'] * 1e3:>15.2f}{pos['p95'] * 1e3:>9.2f}"
        )
        if tracking:
            rms_rot, rms_pos = s["rms_orientation_error_rad"]["mean"], s["rms_position_error_m"]["mean"]
            line += f"{rms_rot * 1e3:>16.1f}{rms_pos * 1e3:>14.2f}"
        lines.append(line)
    return "\n".join(lines)


def print_table(evaluation: dict) -> None:
    """Print `format_final_table`."""
    print(format_final_table(evaluation))


def train(
    cfg: TrainConfig,
    run_dir: str | Path,
    resume: bool = False,
    command: str | None = None,
    report: Callable[[dict], None] | None = None,
    progress_bar: bool = True,
) -> dict | None:
    """Train `cfg` into `run_dir` (continuing its newest checkpoint with `resume`); `report` gets each
    held-out evaluation round (`held_out_eval_callback`); `progress_bar` shows the progress on stderr
    (`callbacks.Progress`: a line rewritten on a terminal, a line a minute in a log; off for a sweep's trials).

    Raises:
        KeyboardInterrupt: Ctrl-C, or `Terminated` for SIGTERM (module docstring), after the model and a
            checkpoint were saved and status.json set to "interrupted".
    """
    run = RunFolder(run_dir)
    run.create()
    if command is not None:
        run.append_command(command)
    model, venv, done = _start(cfg, run, resume)
    if cfg.distill is not None and done < min(cfg.distill.n_timesteps, cfg.n_timesteps):  # DAgger first (a resumed
        # run stopped during it starts it again: it writes no checkpoint before its end)
        done = _distill_first(cfg, model, venv, run, report)
    callbacks, time_box, eval_env = _callbacks(cfg, run, model, report, progress_bar)
    run.write_status("running", model.num_timesteps)
    _learn(model, run, callbacks, cfg.n_timesteps - done, done, (venv, eval_env))
    _save_all(model, run, checkpoint=True)
    if time_box.hit:
        print(f"time box: stopped after {cfg.max_minutes:g} min at {model.num_timesteps} steps", file=sys.stderr)
        run.write_status("finished", model.num_timesteps, reason=f"time box of {cfg.max_minutes:g} min")
    else:
        run.write_status("finished", model.num_timesteps)
    if cfg.final_eval_episodes:
        evaluation = final_evaluation(cfg, run.path, cfg.final_eval_episodes)
        print_table(evaluation)
        return evaluation
    return None


def _start(cfg: TrainConfig, run: RunFolder, resume: bool) -> tuple[BaseAlgorithm, VecEnv, int]:
    """The run's model and env: its newest checkpoint's with `resume`, else new ones (config.yml written).
    Returns (model, venv, env steps already done)."""
    if resume:
        model, venv, done = load_checkpoint(cfg, run.path, cfg.n_envs)
        print(f"resuming {run.path} at {done} steps")
    else:
        run.write_config(cfg.to_file_dict())
        model, venv = build_model(cfg, run=run)
        done = 0
    return model, venv, done


def _distill_first(
    cfg: TrainConfig, model: BaseAlgorithm, venv: VecEnv, run: RunFolder, report: Callable[[dict], None] | None
) -> int:
    """The config's distillation (`distill.distill`), then new episodes and a checkpoint for PPO to go on from;
    a failure or interrupt sets status.json and closes `venv` first. Returns the env steps done."""
    from .distill import distill

    try:
        done = distill(cfg, model, venv, run, report)
    except BaseException as err:
        run.write_status("interrupted" if _caused_by_ctrl_c(err) else "failed", 0)
        venv.close()
        raise
    venv.seed(cfg.seed + done)  # PPO's episodes are new ones
    _save_all(model, run, checkpoint=True)
    return done


def _callbacks(
    cfg: TrainConfig,
    run: RunFolder,
    model: BaseAlgorithm,
    report: Callable[[dict], None] | None,
    progress_bar: bool,
) -> tuple[CallbackList, BaseCallback, VecEnv]:
    """The run's callbacks: its time box (the earlier parts' wall time counted), the progress line (with
    `progress_bar`), checkpoints every `checkpoint_freq` env steps and the held-out evaluation. Returns (the
    callbacks, the time box, the evaluation's env)."""
    per_env = max(cfg.checkpoint_freq // cfg.n_envs, 1)
    evaluator, eval_env = held_out_eval_callback(cfg, run, report)
    previous = run.curve()
    already_s = previous[-1]["wall_s"] if previous else 0.0
    time_box = time_box_callback(cfg.max_minutes or math.inf, already_s)
    shown = [Progress(cfg.n_timesteps, cfg.max_minutes, already_s)] if progress_bar else []
    callbacks = CallbackList(
        [
            time_box,
            *shown,
            pruning_checkpoint_callback(run)(
                per_env,
                str(run.checkpoint_dir),
                name_prefix="model",
                save_replay_buffer=hasattr(model, "replay_buffer"),
                save_vecnormalize=cfg.normalize,
            ),
            evaluator,
        ]
    )
    return callbacks, time_box, eval_env


def _learn(
    model: BaseAlgorithm, run: RunFolder, callbacks: CallbackList, remaining: int, done: int, envs: tuple[VecEnv, ...]
) -> None:
    """`remaining` env steps of the algorithm (`done` before), SIGTERM taken as Ctrl-C; an interrupt saves the
    model and a checkpoint first (module docstring), a failure sets status.json; `envs` are closed after."""
    with sigterm_as_interrupt():
        try:
            if remaining > 0:
                model.learn(
                    remaining,
                    callback=callbacks,
                    progress_bar=False,
                    reset_num_timesteps=done == 0,
                    tb_log_name="run",
                )
        except BaseException as err:
            interrupt = _ctrl_c_of(err)
            if interrupt is None:
                run.write_status("failed", model.num_timesteps)
                raise
            _save_all(model, run, checkpoint=True)
            how = "SIGTERM" if isinstance(interrupt, Terminated) else "Ctrl-C"
            run.write_status("interrupted", model.num_timesteps, reason=how)
            print(
                f"\ninterrupted ({how}): saved the model at {model.num_timesteps} steps to {run.path} "
                f"(continue with --resume {run.path})",
                file=sys.stderr,
            )
            if err is interrupt:
                raise
            raise type(interrupt)(*interrupt.args) from err
        finally:
            for env in envs:
                env.close()


def _ctrl_c_of(err: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (Ctrl-C, or `Terminated`) that `err` is or was raised while handling, None if
    none: Ctrl-C during a checkpoint's write makes torch's zip writer fail on exit with a RuntimeError instead
    (the half-written checkpoint is then skipped by --resume)."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return err
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return None


def _caused_by_ctrl_c(err: BaseException) -> bool:
    """Whether `err` is a KeyboardInterrupt or was raised while handling one (`_ctrl_c_of`)."""
    return _ctrl_c_of(err) is not None
