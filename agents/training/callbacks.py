"""The SB3 callbacks of a training run: the held-out evaluation rounds (the run's learning curve), checkpoints
that keep only the newest replay buffers, the time box, and the progress shown while it trains."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from ..runs import RunFolder
from .config import TrainConfig
from .vec import make_vec_env

#: Seeds of the held-out evaluations during training: apart from the training seeds (small) and from the
#: final evaluation's (`evaluation.paired.EVAL_SEED` and up).
VALIDATION_SEED = 990_000


def held_out_eval_callback(
    cfg: TrainConfig, run: RunFolder, report: Callable[[dict], None] | None = None
) -> tuple[EvalCallback, VecEnv]:
    """An SB3 `EvalCallback` on the same `eval_episodes` held-out episodes every round (seeds from
    `VALIDATION_SEED`, one episode per env of a native vector env), that also records the final tip errors
    and writes each round to the run's eval/curve.jsonl (`RunFolder.curve`): env steps, wall-clock seconds
    since the run started (evaluations included), success rate, mean final orientation and position errors,
    mean return. `report(point)` is called with each round (e.g. a sweep's reporter)."""
    eval_env = make_vec_env(cfg, cfg.eval_episodes, VALIDATION_SEED, kind="native")
    if cfg.normalize:
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, clip_obs=10.0, training=False)
    previous = run.curve()
    wall_offset = previous[-1]["wall_s"] if previous else 0.0

    class HeldOutEval(EvalCallback):
        def _init_callback(self) -> None:
            super()._init_callback()
            self._start = time.perf_counter()
            self._errors: list[tuple[float, float]] = []

        def _log_success_callback(self, locals_, globals_) -> None:
            super()._log_success_callback(locals_, globals_)
            if locals_["done"]:
                info = locals_["info"]
                self._errors.append((info.get("tip_orientation_error", np.nan), info.get("tip_position_error", np.nan)))

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if due:
                self.eval_env.seed(VALIDATION_SEED)  # the same episodes every round
                self._errors = []
                rounds = len(self.evaluations_timesteps)
                best = self.best_mean_reward
            keep_going = super()._on_step()
            if due and self.best_model_save_path is not None and self.best_mean_reward > best:
                # The best model's observation normalisation beside it (best/best_model_vecnormalize.pkl, where
                # `runs.model_files` looks): without it the best model cannot be loaded as it was validated.
                stats = self.model.get_vec_normalize_env()
                if stats is not None:
                    stats.save(str(Path(self.best_model_save_path) / "best_model_vecnormalize.pkl"))
            if due and len(self.evaluations_timesteps) > rounds:
                errors = np.array(self._errors, dtype=float)
                point = {
                    "timesteps": int(self.num_timesteps),
                    "wall_s": wall_offset + time.perf_counter() - self._start,
                    "episodes": len(self._errors),
                    "success_rate": float(np.mean(self._is_success_buffer)) if self._is_success_buffer else 0.0,
                    "orientation_error_mean": float(np.nanmean(errors[:, 0])),
                    "position_error_mean": float(np.nanmean(errors[:, 1])),
                    "return_mean": float(np.mean(self.evaluations_results[-1])),
                }
                run.append_curve_point(point)
                self.logger.record("eval/orientation_error_mean", point["orientation_error_mean"])
                if report is not None:
                    report(point)
            return keep_going

    callback = HeldOutEval(
        eval_env,
        n_eval_episodes=cfg.eval_episodes,
        eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
        log_path=str(run.eval_dir),
        best_model_save_path=str(run.best_dir),
        verbose=0,
    )
    return callback, eval_env


#: Replay buffers kept beside the newest checkpoints (one is hundreds of MB; --resume needs the newest, and the
#: one before it if the newest checkpoint is unreadable).
KEEP_REPLAY_BUFFERS = 2


def pruning_checkpoint_callback(run: RunFolder) -> type[CheckpointCallback]:
    """SB3's CheckpointCallback class, deleting all but the newest `KEEP_REPLAY_BUFFERS` replay buffers
    after each save (the model zips and normalisation stats stay)."""

    class PruningCheckpoint(CheckpointCallback):
        def _on_step(self) -> bool:
            keep_going = super()._on_step()
            if self.save_replay_buffer and self.n_calls % self.save_freq == 0:
                buffers = [run.checkpoint_paths(steps)[2] for steps, _ in run.checkpoints()]
                for old in [b for b in buffers if b.is_file()][:-KEEP_REPLAY_BUFFERS]:
                    old.unlink()
            return keep_going

    return PruningCheckpoint


def time_box_callback(minutes: float, already_s: float) -> BaseCallback:
    """An SB3 callback that ends training once the run's wall-clock time (`already_s` [s] of earlier
    parts, plus this one) reaches `minutes`; its `hit` says whether it did."""

    class TimeBox(BaseCallback):
        hit = False

        def _on_training_start(self) -> None:
            self._start = time.perf_counter()

        def _on_step(self) -> bool:
            self.hit = already_s + time.perf_counter() - self._start >= 60.0 * minutes
            return not self.hit

    return TimeBox()


def eta_seconds(steps_done: int, steps_left: int, elapsed_s: float, box_left_s: float = math.inf) -> float:
    """The time [s] left of a training session: the steps left at the rate so far (`steps_done` in `elapsed_s`),
    or the time box's remaining `box_left_s` where that comes first (a time box ends the run). inf before any
    step, unless the time box bounds it."""
    rate = steps_done / elapsed_s if steps_done > 0 and elapsed_s > 0 else 0.0
    by_steps = steps_left / rate if rate > 0 else (0.0 if steps_left <= 0 else math.inf)
    return max(0.0, min(by_steps, box_left_s))


def _duration(seconds: float) -> str:
    """A duration for a progress line: 45 s, 12.5 min, 2.3 h."""
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


class Progress(BaseCallback):
    """The progress of a training session, on `stream` (default stderr): on a terminal one line rewritten
    about every second; elsewhere (a log file, a pipe, a batch job's output) a line at the start and a new
    line every `interval_s` (default 30 s), so that a log shows the run going. Each line has the env steps
    done of the run's total, the wall time, the steps per second and the ETA: the steps left at the rate so
    far or, where the time box ends first, its remaining time (`eta_seconds`).

    Args:
        total: the run's total env steps (n_timesteps).
        max_minutes: the run's time box [min] (0: none); `already_s` [s] of it spent by earlier sessions.
    """

    def __init__(
        self,
        total: int,
        max_minutes: float = 0.0,
        already_s: float = 0.0,
        stream: TextIO | None = None,
        interval_s: float | None = None,
    ):
        super().__init__()
        self.total, self.already_s = int(total), float(already_s)
        self.box_s = 60.0 * max_minutes if max_minutes else math.inf
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s if interval_s is not None else (1.0 if self.tty else 30.0)
        self.lines: list[str] = []  # every line shown, for tests and callers

    def _on_training_start(self) -> None:
        self._start = self._last = time.perf_counter()
        self._start_steps = self.num_timesteps
        self._show(self.line(self._start))

    def line(self, now: float | None = None) -> str:
        """The progress line at `now` (perf_counter seconds; default: now)."""
        now = time.perf_counter() if now is None else now
        elapsed = now - self._start
        done = self.num_timesteps - self._start_steps
        box_left = self.box_s - self.already_s - elapsed
        eta = eta_seconds(done, self.total - self.num_timesteps, elapsed, box_left)
        share = self.num_timesteps / self.total if self.total else 1.0
        rate = done / elapsed if elapsed > 0 else 0.0
        bound = " (time box)" if box_left <= eta + 1e-9 and math.isfinite(box_left) else ""
        return (
            f"train: {share:4.0%} {self.num_timesteps:,}/{self.total:,} steps, {_duration(self.already_s + elapsed)}, "
            f"{rate:,.0f} steps/s, ETA {_duration(eta)}{bound}"
        )

    def _show(self, text: str, final: bool = False) -> None:
        self.lines.append(text)
        if self.tty:
            self.stream.write("\r" + text.ljust(100) + ("\n" if final else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def _on_step(self) -> bool:
        now = time.perf_counter()
        if now - self._last >= self.interval_s:
            self._last = now
            self._show(self.line(now))
        return True

    def _on_training_end(self) -> None:
        self._show(self.line(), final=True)
