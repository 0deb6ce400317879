"""SBX (SB3's JAX version, the `sbx` extra): `sbx_sac` trains, checkpoints, resumes, evaluates and repeats
its seeded runs like SB3's SAC; without SBX the errors say how to install it."""

import shutil
import subprocess
import sys

import numpy as np
import pytest
import sbx
import stable_baselines3
from conftest import scaled_timeout

from ultra_spine_agents.algorithms import sbx_class
from ultra_spine_agents.cli.train import main
from ultra_spine_agents.controllers.policy import load_policy
from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, load_train_config
from ultra_spine_env.errors import CheckpointError, ConfigError

SBX_SAC = TRAIN_CONFIG_DIR / "sbx_sac_bend_long.yaml"
FAST = [
    "--set", "policy_kwargs.net_arch=[16,16]", "--set", "eval_freq=200", "--set", "eval_episodes=1",
    "--set", "checkpoint_freq=100", "--set", "n_envs=2", "--set", "final_eval_episodes=0",
    "--set", "hyperparams.learning_starts=50", "--set", "hyperparams.batch_size=32",
    "--set", "hyperparams.buffer_size=2000",
]  # fmt: skip


def _train(run, steps: int, seed: int = 0) -> None:
    assert main(["--config", str(SBX_SAC), "--run-dir", str(run), "--total-timesteps", str(steps),
                 "--seed", str(seed), *FAST]) == 0  # fmt: skip


OBS = np.linspace(-1.0, 1.0, 75).astype(np.float32)


@pytest.fixture(scope="module")
def sbx_trained(tmp_path_factory):
    """A 200-step run of seed 0 and its policy's action on `OBS` (before any test resumes the run)."""
    run = tmp_path_factory.mktemp("sbx") / "run"
    _train(run, 200)
    return run, load_policy(run).predict(OBS)[0]


@pytest.fixture
def sbx_run(sbx_trained):
    return sbx_trained[0]


def test_sbx_sac_trains_resumes_and_evaluates(sbx_run):
    assert main(["--resume", str(sbx_run), "--total-timesteps", "400"]) == 0
    assert sbx.SAC.load(sbx_run / "model.zip").num_timesteps == 400
    policy = load_policy(sbx_run)
    assert isinstance(policy.model, sbx.SAC)
    obs = np.zeros(policy.obs_rms.mean.shape, np.float32)
    action, _ = policy.predict(obs)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(policy.predict(obs)[0], action)  # deterministic


def test_a_seeded_sbx_run_repeats(sbx_trained, tmp_path):
    _train(tmp_path / "again", 200)  # the module's run, trained again
    np.testing.assert_array_equal(load_policy(tmp_path / "again").predict(OBS)[0], sbx_trained[1])


def test_sbx_algo_takes_a_constant_learning_rate():
    with pytest.raises(ConfigError, match="lr_schedule"):
        load_train_config(SBX_SAC, [("lr_schedule", "linear")])


def test_an_sbx_model_zip_without_its_run_loads_with_sbx(sbx_run, tmp_path):
    bare = tmp_path / "bare.zip"  # no config.yml beside it: the zip's saved policy class tells the algo
    shutil.copy(sbx_run / "model.zip", bare)
    assert isinstance(load_policy(bare).model, sbx.SAC)
    sb3 = tmp_path / "sb3.zip"
    stable_baselines3.SAC("MlpPolicy", "Pendulum-v1").save(sb3)
    assert type(load_policy(sb3).model) is stable_baselines3.SAC  # an SB3 zip is not taken for SBX's


def test_the_train_bench_compares_sbx_only_where_it_imports(monkeypatch):
    from ultra_spine_agents.benchmarks.bench_train import _installed

    assert _installed("sbx_sac") and _installed("sac")
    monkeypatch.setitem(sys.modules, "sbx", None)  # import sbx now raises ImportError
    assert not _installed("sbx_sac") and _installed("sac")


def test_without_sbx_the_errors_say_how_to_install_it(sbx_run, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "sbx", None)  # import sbx now raises ImportError
    with pytest.raises(ConfigError, match=r"ultra-spine-env\[sbx\]"):
        sbx_class("SAC")
    with pytest.raises(ConfigError, match=r"key 'algo'.*ultra-spine-env\[sbx\]"):
        load_train_config(SBX_SAC)
    with pytest.raises(CheckpointError, match=r"trained with sbx_sac.*ultra-spine-env\[sbx\]"):
        load_policy(sbx_run)
    shutil.copy(sbx_run / "model.zip", tmp_path / "bare.zip")
    with pytest.raises(CheckpointError, match=r"trained with sbx_sac.*ultra-spine-env\[sbx\]"):
        load_policy(tmp_path / "bare.zip")


def test_subproc_workers_are_spawned_once_jax_runs(tmp_path):
    """A fork of a process whose JAX runs threads can deadlock: once JAX's backend runs, workers are spawned."""
    import jax.numpy as jnp
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from ultra_spine_agents.training.vec import jax_threads_running, make_vec_env

    jnp.zeros(1).block_until_ready()
    assert jax_threads_running()
    cfg = load_train_config(SBX_SAC, [("vec_env", "subproc"), ("n_envs", 2)])
    venv = make_vec_env(cfg, 2, seed=0)
    try:
        assert isinstance(venv, SubprocVecEnv) and venv.get_attr("spec")[0].id == "UltraSpine/Bend-v3"
        assert {type(p).__name__ for p in venv.processes} == {"SpawnProcess"}
        obs = venv.reset()
        assert obs.shape == (2, 75) and np.all(np.isfinite(obs))
    finally:
        venv.close()


FORK_WITHOUT_JAX = """
import sys
from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, load_train_config
from ultra_spine_agents.training.vec import jax_threads_running, make_vec_env
cfg = load_train_config(TRAIN_CONFIG_DIR / "sac_bend.yaml", [("vec_env", "subproc"), ("n_envs", 2)])
venv = make_vec_env(cfg, 2, seed=0)
print(jax_threads_running(), "jax" in sys.modules, sorted({type(p).__name__ for p in venv.processes}))
venv.close()
"""


def test_subproc_workers_fork_where_jax_does_not_run(tmp_path):
    """The other side of the test above: an SB3 run (no JAX in the process) forks its workers (spawned ones take
    seconds each to start)."""
    script = tmp_path / "fork.py"
    script.write_text(FORK_WITHOUT_JAX)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=scaled_timeout(120))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "False False ['ForkProcess']"
