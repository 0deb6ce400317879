"""Distillation before RL: DAgger from an expert into a PPO model's actor (and its critic), then PPO fine-tunes.

A config's `distill:` (`DistillConfig`) names the teacher: a privileged controller that reads the episode's
drawn hardware (`oracle_feedback`, `ultra_spine_agents.controllers.privileged`), a baseline (`ik_feedback`,
...) or a trained policy (its observation entries are taken by name from the env's observation, so a
teacher trained on other entries, e.g. with `gear_ratio_error` in its actor's input, teaches a student that
sees a history instead: RMA's teacher and student).

Each iteration runs 250 steps of every env of the training vector env. An episode is driven by the expert
with a probability that starts at `expert_share` and falls linearly to 0 over `expert_share_steps` env
steps, by the student otherwise (its deterministic action); every visited state is labelled with the
expert's action there (the expert follows each episode whoever drives it: its integrator and its oracle
are those of the episode). The samples join an aggregate of the last `buffer_size`, and `gradient_steps`
Adam steps of `batch_size` samples regress the actor's mean action on the expert's (squared error) and the
critic on the discounted returns of the iteration (bootstrapped at time limits and at the iteration's end,
as SB3's PPO does). Observations are normalised by the run's VecNormalize, which keeps learning its
statistics on the visited states. Every `eval_freq` env steps, and at the end, the held-out validation round
of the run's curve (the episodes of `callbacks.VALIDATION_SEED`, as PPO's rounds). At the end the policy's
log std is set to `log_std` (PPO's exploration from there) and a checkpoint is written: PPO continues from
it (`--resume` too; a run stopped during the distillation starts again).
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

import ultra_spine_env
from ultra_spine_env.errors import ConfigError
from ultra_spine_env.observation import ObservationStructure

from ..controllers.privileged import PRIVILEGED, make_privileged
from ..controllers.registry import BASELINES, make_baseline
from ..runs import RunFolder
from .callbacks import VALIDATION_SEED
from .config import TrainConfig, load_train_config
from .vec import make_vec_env

#: Steps per env of one DAgger iteration: one episode of the registered ids.
ROLLOUT_STEPS = 250


class Teacher:
    """The expert of a distillation: `act(raw_obs (n, d), episode_start (n,))` -> actions (n, n_spindles) in
    [-1, 1], from the env's raw (unnormalised) observations.

    Args:
        name: a privileged controller, a baseline, or a policy (zip, run folder, shipped name).
        envs: the native vector env (`UltraSpineVectorEnv`) whose spines the episodes run on, or the list of
            single envs of SB3's `DummyVecEnv` (a privileged or baseline teacher per env then).
    """

    def __init__(self, name: str, envs):
        self.name = name
        self.columns: np.ndarray | None = None
        self.per_env: list | None = None
        if name in PRIVILEGED or name in BASELINES:
            make = make_privileged if name in PRIVILEGED else make_baseline
            if isinstance(envs, list):
                self.per_env = [make(name, e) for e in envs]
            else:
                self.controller = make(name, envs)
        else:
            from ..controllers.policy import load_policy
            from ..runs import model_files

            self.controller = load_policy(name)
            config = model_files(name).config
            if config is None:
                raise ConfigError(f"teacher {name!r} has no run config.yml to read its observation from")
            teacher_cfg = load_train_config(config)
            structure = (envs[0] if isinstance(envs, list) else envs).unwrapped.observation_structure
            self.columns = entry_columns(teacher_cfg.observation_structure(), structure, name)

    def act(self, raw_obs: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
        obs = raw_obs if self.columns is None else raw_obs[:, self.columns]
        if self.per_env is not None:
            actions = [
                c.predict(o, None, episode_start[i : i + 1], True)[0] for i, (c, o) in enumerate(zip(self.per_env, obs))
            ]
        else:
            actions, _ = self.controller.predict(obs, None, episode_start, True)
        return np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)


def entry_columns(teacher: ObservationStructure, student: ObservationStructure, name: str = "teacher") -> np.ndarray:
    """The columns of the student's observation that make the teacher's, entry by entry by name.

    Raises:
        ConfigError: an entry of the teacher's that the student's observation lacks, or of another size.
    """
    columns = []
    for e in teacher.entries:
        if e.name not in student or student.sizes()[e.name] != e.size:
            raise ConfigError(
                f"teacher {name!r} observes {e.name!r} ({e.size} entries), which this env's observation "
                f"{student.sizes()} lacks (set its observe_* switch in env_kwargs)",
                key="distill.teacher",
            )
        sl = student[e.name]
        columns.extend(range(sl.start, sl.stop))
    return np.asarray(columns, dtype=np.int64)


class _Buffer:
    """The aggregate of (raw observation, expert action, return) samples, the oldest overwritten first."""

    def __init__(self, size: int, obs_dim: int, act_dim: int):
        self.obs = np.zeros((size, obs_dim), np.float32)
        self.act = np.zeros((size, act_dim), np.float32)
        self.ret = np.zeros(size, np.float32)
        self.size, self.n, self.pos = size, 0, 0

    def add(self, obs: np.ndarray, act: np.ndarray, ret: np.ndarray) -> None:
        for k in range(0, len(obs), self.size):
            o, a, r = obs[k : k + self.size], act[k : k + self.size], ret[k : k + self.size]
            idx = (self.pos + np.arange(len(o))) % self.size
            self.obs[idx], self.act[idx], self.ret[idx] = o, a, r
            self.pos = int((self.pos + len(o)) % self.size)
            self.n = min(self.size, self.n + len(o))


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, last_values: np.ndarray, gamma: float) -> np.ndarray:
    """Returns-to-go (T, n) of rewards (T, n) (time-limit bootstraps already added), ending episodes where
    `dones` (T, n) and bootstrapping the segment's end with `last_values` (n,)."""
    out = np.zeros_like(rewards)
    running = np.asarray(last_values, dtype=rewards.dtype).copy()
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running * (1.0 - dones[t])
        out[t] = running
    return out


def validation_round(model: BaseAlgorithm, eval_env: VecEnv, train_env: VecEnv) -> dict:
    """One validation round as PPO's (`callbacks.held_out_eval_callback`): every env of `eval_env` (one per
    validation episode) runs one episode of the deterministic policy from `VALIDATION_SEED`. Returns the
    round's success rate, mean final orientation and position errors [rad, m], mean return and episodes."""
    if isinstance(eval_env, VecNormalize) and isinstance(train_env, VecNormalize):
        eval_env.obs_rms = copy.deepcopy(train_env.obs_rms)
    eval_env.seed(VALIDATION_SEED)
    obs = eval_env.reset()
    n = eval_env.num_envs
    finished = np.zeros(n, bool)
    returns = np.zeros(n)
    success = np.zeros(n, bool)
    errors = np.full((n, 2), np.nan)
    while not finished.all():
        actions, _ = model.predict(obs, deterministic=True)
        obs, rewards, dones, infos = eval_env.step(actions)
        returns += np.where(finished, 0.0, rewards)
        for i in np.flatnonzero(dones & ~finished):
            info = infos[i]
            success[i] = bool(info.get("is_success", False))
            errors[i] = (info.get("tip_orientation_error", np.nan), info.get("tip_position_error", np.nan))
        finished |= dones
    return {
        "episodes": int(n),
        "success_rate": float(success.mean()),
        "orientation_error_mean": float(np.nanmean(errors[:, 0])),
        "position_error_mean": float(np.nanmean(errors[:, 1])),
        "return_mean": float(returns.mean()),
    }


def distill(
    cfg: TrainConfig,
    model: BaseAlgorithm,
    venv: VecEnv,
    run: RunFolder,
    report: Callable[[dict], None] | None = None,
    log: Callable[[str], None] | None = print,
) -> int:
    """DAgger from `cfg.distill.teacher` into `model` (module docstring) on its training env `venv` (the run's,
    VecNormalize'd); validation rounds go to the run's curve. Returns the env steps taken (the model's
    `num_timesteps` from there)."""
    d = cfg.distill
    if d is None:
        raise ValueError("the config has no distill section")
    dagger = _Dagger(cfg, model, venv)
    n_envs = venv.num_envs
    eval_env = make_vec_env(cfg, cfg.eval_episodes, VALIDATION_SEED, kind="native")
    if cfg.normalize:
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, clip_obs=10.0, training=False)
    from stable_baselines3.common.logger import configure

    logger = configure(str(run.tb_dir / "distill"), ["tensorboard"])  # the losses and rounds, by env step
    previous = run.curve()
    wall0 = previous[-1]["wall_s"] if previous else 0.0
    start = time.perf_counter()

    def wall_s() -> float:
        """The run's wall-clock time [s], its earlier parts included (the curve's `wall_s`)."""
        return wall0 + time.perf_counter() - start

    steps, next_eval = 0, cfg.eval_freq
    total = min(d.n_timesteps, cfg.n_timesteps)
    try:
        obs = venv.reset()
        raw = venv.get_original_obs() if isinstance(venv, VecNormalize) else obs
        starts = np.ones(n_envs, bool)
        expert_drives = dagger.rng.random(n_envs) < dagger.share(0)
        box_s = 60.0 * cfg.max_minutes if cfg.max_minutes else np.inf
        while steps < total and wall_s() < box_s:
            T = min(ROLLOUT_STEPS, -(-(total - steps) // n_envs))
            segment, raw, starts = dagger.rollout(raw, starts, expert_drives, steps, T)
            steps += T * n_envs
            actor_loss, critic_loss = dagger.update(segment, raw)
            logger.record("distill/actor_loss", actor_loss)
            logger.record("distill/critic_loss", critic_loss)
            logger.record("distill/expert_share", dagger.share(steps))
            logger.dump(steps)
            last = steps >= total or wall_s() >= box_s
            if steps >= next_eval or last:
                _validation_point(model, eval_env, venv, run, logger, steps, wall_s, report, log)
                next_eval = (steps // cfg.eval_freq + 1) * cfg.eval_freq
    finally:
        eval_env.close()
        logger.close()
    with torch.no_grad():
        dagger.policy.log_std.fill_(d.log_std)
    model.num_timesteps = steps
    return steps


class _Dagger:
    """A distillation's learning side: the teacher, the student's policy and its two optimisers (actor,
    critic), the aggregate of samples and the random draws (who drives an episode, the batches)."""

    def __init__(self, cfg: TrainConfig, model: BaseAlgorithm, venv: VecEnv):
        d = cfg.distill
        self.d, self.venv = d, venv
        self.teacher = Teacher(d.teacher, _spine_envs(venv))
        self.policy = policy = model.policy
        self.gamma = float(getattr(model, "gamma", 0.99))
        self.n_envs = venv.num_envs
        self.obs_dim = venv.observation_space.shape[0]
        self.act_dim = venv.action_space.shape[0]
        self.buffer = _Buffer(d.buffer_size, self.obs_dim, self.act_dim)
        critic = [p for n, p in policy.named_parameters() if n.startswith(("mlp_extractor.value_net", "value_net"))]
        actor = [p for n, p in policy.named_parameters() if n != "log_std" and all(p is not q for q in critic)]
        self.optimizers = (torch.optim.Adam(actor, lr=d.learning_rate), torch.optim.Adam(critic, lr=d.learning_rate))
        self.rng = np.random.default_rng(cfg.seed)

    def share(self, steps: int) -> float:
        """The share of episodes the expert drives after `steps` env steps (linear from `expert_share` to 0)."""
        return self.d.expert_share * max(0.0, 1.0 - steps / self.d.expert_share_steps)

    def rollout(
        self, raw: np.ndarray, starts: np.ndarray, expert_drives: np.ndarray, steps: int, T: int
    ) -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray]:
        """`T` steps of every env from raw observations `raw` (`starts`: an episode begins there), each
        driven by the expert where `expert_drives` (redrawn in place as episodes end; `steps` taken before)
        and by the student elsewhere, every state labelled with the expert's action. Returns ((observations,
        expert actions, rewards with time-limit bootstraps, dones), each (T, n, ...), the last raw
        observations, their episode starts)."""
        venv, n_envs = self.venv, self.n_envs
        seg_obs = np.zeros((T, n_envs, self.obs_dim), np.float32)
        seg_act = np.zeros((T, n_envs, self.act_dim), np.float32)
        seg_rew = np.zeros((T, n_envs), np.float32)
        seg_done = np.zeros((T, n_envs), np.float32)
        for t in range(T):
            expert = self.teacher.act(raw, starts)
            with torch.no_grad():
                student, _ = self.policy.predict(_normalize(venv, raw), deterministic=True)
            actions = np.where(expert_drives[:, None], expert, student)
            seg_obs[t], seg_act[t] = raw, expert
            obs, rewards, dones, infos = venv.step(actions)
            rewards = np.asarray(rewards, np.float32).copy()
            for i in np.flatnonzero(dones):
                if infos[i].get("TimeLimit.truncated") and "terminal_observation" in infos[i]:
                    rewards[i] += self.gamma * _value(self.policy, infos[i]["terminal_observation"][None])[0]
            seg_rew[t], seg_done[t] = rewards, dones
            raw = venv.get_original_obs() if isinstance(venv, VecNormalize) else obs
            starts = np.asarray(dones, bool)
            if starts.any():
                expert_drives[starts] = self.rng.random(int(starts.sum())) < self.share(steps + (t + 1) * n_envs)
        return (seg_obs, seg_act, seg_rew, seg_done), raw, starts

    def update(self, segment: tuple[np.ndarray, ...], raw: np.ndarray) -> tuple[float, float]:
        """Add a rollout's `segment` to the aggregate, with its discounted returns bootstrapped at the last raw
        observations `raw`, and regress on it (`_regress`). Returns the mean actor and critic losses."""
        seg_obs, seg_act, seg_rew, seg_done = segment
        returns = discounted_returns(seg_rew, seg_done, _value(self.policy, _normalize(self.venv, raw)), self.gamma)
        self.buffer.add(seg_obs.reshape(-1, self.obs_dim), seg_act.reshape(-1, self.act_dim), returns.reshape(-1))
        d = self.d
        return _regress(self.policy, self.optimizers, self.venv, self.buffer, d.gradient_steps, d.batch_size, self.rng)


def _validation_point(
    model: BaseAlgorithm,
    eval_env: VecEnv,
    venv: VecEnv,
    run: RunFolder,
    logger,
    steps: int,
    wall_s: Callable[[], float],
    report: Callable[[dict], None] | None,
    log: Callable[[str], None] | None,
) -> None:
    """A validation round after `steps` env steps (`wall_s()` [s] of the run when it ends): appended to the
    run's curve, logged to TensorBoard, given to `report` and a line to `log`."""
    point = validation_round(model, eval_env, venv)
    point = {"timesteps": int(steps), "wall_s": wall_s(), **point, "phase": "distill"}
    run.append_curve_point(point)
    for key in ("success_rate", "orientation_error_mean", "position_error_mean", "return_mean"):
        logger.record(f"eval/{key}", point[key])
    logger.dump(steps)
    if report is not None:
        report(point)
    if log is not None:
        log(
            f"distill {steps} steps, {point['wall_s'] / 60:.1f} min: validation success "
            f"{point['success_rate']:.2f}, "
            f"{point['orientation_error_mean'] * 1e3:.1f} mrad"
        )


def _spine_envs(venv: VecEnv):
    """What a teacher reads under the wrappers of the training env: the native vector env
    (`UltraSpineVectorEnv`), or the single envs of SB3's `DummyVecEnv`.

    Raises:
        ConfigError: SB3's `SubprocVecEnv` (its envs live in other processes).
    """
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = venv
    while True:
        if isinstance(env, ultra_spine_env.vector.UltraSpineVectorEnv):
            return env
        if isinstance(env, DummyVecEnv):
            return list(env.envs)
        if not hasattr(env, "venv"):
            raise ConfigError("distill reads the training envs: vec_env native or dummy, not subproc", key="vec_env")
        env = env.venv


def _normalize(venv: VecEnv, raw: np.ndarray) -> np.ndarray:
    return venv.normalize_obs(raw) if isinstance(venv, VecNormalize) else raw


def _value(policy, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return policy.predict_values(torch.as_tensor(obs, dtype=torch.float32)).numpy().reshape(-1)


def _regress(policy, optimizers, venv: VecEnv, buffer: _Buffer, steps: int, batch: int, rng) -> tuple[float, float]:
    """`steps` Adam steps on random batches: the actor's mean action to the expert's (squared error), the critic
    to the returns; each with its own optimiser and gradient clipping (the returns' scale is not the actions').
    Returns the mean actor and critic losses of the steps."""
    policy.set_training_mode(True)
    total = np.zeros(2)
    for _ in range(steps):
        idx = rng.integers(0, buffer.n, size=min(batch, buffer.n))
        obs = torch.as_tensor(_normalize(venv, buffer.obs[idx]), dtype=torch.float32)
        target = torch.as_tensor(buffer.act[idx])
        ret = torch.as_tensor(buffer.ret[idx])
        mean = policy.get_distribution(obs).distribution.mean
        value = policy.predict_values(obs).reshape(-1)
        losses = (torch.mean((mean - target) ** 2), torch.mean((value - ret) ** 2))
        for optimizer in optimizers:
            optimizer.zero_grad()
        sum(losses).backward()
        for optimizer in optimizers:
            torch.nn.utils.clip_grad_norm_(optimizer.param_groups[0]["params"], 1.0)
            optimizer.step()
        total += [x.item() for x in losses]
    policy.set_training_mode(False)
    return float(total[0] / steps), float(total[1] / steps)
