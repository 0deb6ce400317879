"""Training benchmark: env steps per second of SB3 training, on the native vector env and on SubprocVecEnv.

For each config (the PPO and SAC configs of `CONFIGS`), the model and its vectorised env come from
`ultra_spine_agents.training.trainer.build_model`, as `train.py` builds them (VecNormalize, the config's n_envs,
torch threads), once with the config's `vec_env` and once for each kind of `compare` (same n_envs).
SAC first fills its `learning_starts` steps off the clock (until then it does no gradient steps);
then `model.learn` runs in chunks (SAC: 500 steps, each with its gradient step; PPO: one rollout of
n_steps x n_envs and its update epochs), the kinds interleaved with each other and with the
baseline: the config's vectorised env stepped with random actions. Wall clock (worker processes and
threads). No callbacks: evaluations and checkpoints of a real run come on top.

- train_steps_per_s: env steps per second while training, per vec_env kind;
- native_over_subproc: the native env's training rate over SubprocVecEnv's;
- env_steps_per_s, train_over_env: the env alone, and the share of training time spent stepping it;
- sbx_over_sb3 (SAC, when SBX is installed): SBX's SAC (`algo: sbx_sac`) on the same config, env and vec
  env, over SB3's with its update on every CPU (`torch_threads: 0`), since JAX's update takes every CPU
  the process may use; interleaved with both SB3 models (`train_steps_per_s_by_algo`; the config's own
  thread count gives sbx_over_sb3_config_threads).

Run: `python -m ultra_spine_agents.benchmarks.bench_train [--seconds S] [--json FILE]`
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ultra_spine_env.errors import ConfigError

from ..training.config import TRAIN_CONFIG_DIR
from ._common import interleave, script_main

#: PPO first: its SubprocVecEnv workers fork before SBX's JAX starts threads (after, they are spawned).
CONFIGS = {"ppo": TRAIN_CONFIG_DIR / "ppo_bend.yaml", "sac": TRAIN_CONFIG_DIR / "sac_bend.yaml"}
#: The kinds each config is compared with (same n_envs).
COMPARE = {"ppo": ("subproc",), "sac": ()}
#: The algorithms each config's SB3 algorithm is compared with (same config otherwise), when installed.
COMPARE_ALGOS = {"sac": ("sbx_sac",)}
SAC_CHUNK = 500


def bench_config(
    path: Path,
    seconds: float,
    overrides: Sequence[tuple[str, Any]] = (),
    seed: int = 0,
    sac_chunk: int = SAC_CHUNK,
    compare: Sequence[str] = (),
    compare_algos: Sequence[str] = (),
) -> dict:
    from stable_baselines3.common.vec_env import VecNormalize

    from ..training.config import load_train_config
    from ..training.trainer import build_model
    from ..training.vec import make_vec_env

    cfg = load_train_config(path, overrides)
    kinds = [cfg.vec_env, *[k for k in compare if k != cfg.vec_env]]
    models = {}
    for kind in kinds:
        c = load_train_config(path, [*overrides, ("vec_env", kind)])
        models[kind] = build_model(c, seed=seed)
    algos = [a for a in compare_algos if _installed(a)]
    for algo in algos:  # keyed by algo: the vec env kinds are the config's own
        models[algo] = build_model(load_train_config(path, [*overrides, ("algo", algo)]), seed=seed)
    all_cpus = f"{cfg.algo}_torch_threads_0"
    if algos:  # SB3 on the CPUs JAX takes
        models[all_cpus] = build_model(load_train_config(path, [*overrides, ("torch_threads", 0)]), seed=seed)
    base = make_vec_env(cfg, cfg.n_envs, seed + 1000)
    if cfg.normalize:
        base = VecNormalize(base, norm_obs=True, norm_reward=False, clip_obs=10.0)
    try:
        off_policy = cfg.algo in ("sac", "td3")
        warm = int(cfg.hyperparams.get("learning_starts", 100)) + 1 if off_policy else 0
        if warm:
            for model, _ in models.values():
                model.learn(warm, reset_num_timesteps=False)
        first = next(iter(models.values()))[0]
        chunk = sac_chunk if off_policy else first.n_steps * cfg.n_envs
        base.reset()
        rng = np.random.default_rng(0)
        n_spindles = base.action_space.shape[0]
        actions = rng.uniform(-1, 1, (chunk // cfg.n_envs + 1, cfg.n_envs, n_spindles)).astype(np.float32)

        def train_block(model):
            def block() -> int:
                before = model.num_timesteps
                model.learn(chunk, reset_num_timesteps=False)
                return model.num_timesteps - before

            return block

        def env_block() -> int:
            for a in actions[: chunk // cfg.n_envs]:
                base.step(a)
            return (chunk // cfg.n_envs) * cfg.n_envs

        blocks = {f"train_{kind}": train_block(model) for kind, (model, _) in models.items()}
        blocks["env"] = env_block
        r = interleave(blocks, seconds, min_rounds=1)
    finally:
        for _, venv in models.values():
            venv.close()
        base.close()
    train = {kind: r[f"train_{kind}"]["wall_rate"] for kind in kinds}
    extra = [*algos, all_cpus] if algos else []
    by_algo = {cfg.algo: train[cfg.vec_env], **{a: r[f"train_{a}"]["wall_rate"] for a in extra}}
    env_rate = r["env"]["wall_rate"]
    out = {
        "config": path.stem,
        "algo": cfg.algo,
        "n_envs": cfg.n_envs,
        "vec_env": cfg.vec_env,
        "overrides": [f"{k}={v}" for k, v in overrides],
        "warmup_steps": warm,
        "timed_steps": r[f"train_{cfg.vec_env}"]["units"],
        "train_steps_per_s": train[cfg.vec_env],
        "train_steps_per_s_by_vec_env": train,
        "env_steps_per_s": env_rate,
        "train_over_env": train[cfg.vec_env] / env_rate,
    }
    if "native" in train and "subproc" in train:
        out["native_over_subproc"] = train["native"] / train["subproc"]
    if algos:
        out["train_steps_per_s_by_algo"] = by_algo
        out["sbx_over_sb3"] = by_algo[algos[0]] / by_algo[all_cpus]
        out["sbx_over_sb3_config_threads"] = by_algo[algos[0]] / by_algo[cfg.algo]
    return out


def _installed(algo: str) -> bool:
    """Whether `algo`'s library imports here (SBX's are an extra): the import that training makes."""
    from ..algorithms import SBX_ALGOS, sbx_class

    if algo not in SBX_ALGOS:
        return True
    try:
        sbx_class(SBX_ALGOS[algo])
    except ConfigError:
        return False
    return True


def run(
    seconds: float = 2.0,
    configs: dict[str, Path] | None = None,
    overrides: dict[str, Sequence[tuple[str, Any]]] | None = None,
    sac_chunk: int = SAC_CHUNK,
) -> dict:
    """Figures per algorithm; `overrides` per algorithm are dotted config overrides (for tiny test runs)."""
    configs = configs or CONFIGS
    overrides = overrides or {}
    return {
        algo: bench_config(
            Path(path),
            seconds,
            overrides.get(algo, ()),
            sac_chunk=sac_chunk,
            compare=COMPARE.get(algo, ()),
            compare_algos=COMPARE_ALGOS.get(algo, ()),
        )
        for algo, path in configs.items()
    }


def main() -> None:
    script_main(run, __doc__, "time budget per algorithm [s] (at least a chunk)")


if __name__ == "__main__":
    main()
