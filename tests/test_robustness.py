"""Fuzzed actions never diverge and mutated configs are refused naming the key; seeded runs repeat exactly; a
killed training resumes. (Bad actions, targets and command lines: tests/test_inputs.py.)"""

import copy
import fnmatch
import json
import os
import signal
import subprocess
import sys
import zlib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import scaled_timeout, wait_for
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from training_gate import GATED_TRAIN, Gate

import ultra_spine_env
from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR
from ultra_spine_env.actuation import Actuation, load_layout
from ultra_spine_env.config import CONFIG_DIR, load_spine_config
from ultra_spine_env.env import UltraSpineEnv
from ultra_spine_env.errors import ConfigError, InfeasibleStatics
from ultra_spine_env.statics import InverseStatics

REPO = Path(__file__).resolve().parent.parent
IDS = list(ultra_spine_env.ENV_IDS)

# --- actions ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def envs():
    return {env_id: gym.make(env_id) for env_id in IDS}


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    env_index=st.integers(0, len(IDS) - 1),
    seed=st.integers(0, 2**16),
    actions=st.lists(
        st.lists(st.floats(-1.0, 1.0, allow_nan=False, width=32), min_size=4, max_size=4), min_size=1, max_size=40
    ),
)
def test_in_space_actions_never_diverge_nor_give_non_finite_results(envs, env_index, seed, actions):
    env = envs[IDS[env_index]]
    env.reset(seed=seed)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array(a, np.float32))
        assert not info["diverged"]  # a diverged step returns the last observation and reward 0: finite
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            env.reset()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("corner", [(1, 1, 1, 1), (-1, -1, -1, -1), (1, -1, 1, -1), (-1, 1, 1, -1)])
def test_extreme_actions_held_for_a_whole_episode_never_diverge(env_id, corner):
    env = gym.make(env_id)
    env.reset(seed=0, options={"start": "ik"})
    a = np.array(corner, np.float32)
    while True:
        obs, reward, terminated, truncated, info = env.step(a)
        assert not info["diverged"]
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated or truncated:
            break
    assert truncated or info["overload"]  # the episode's end, or a cable's tension limit: never a divergence
    env.reset()


# --- configs -----------------------------------------------------------------------------------------
#
# Every leaf of a shipped config is mutated in every way below. Leaves that differ only by the index of a
# record in a list (the spindles of a layout, the windings of a spindle) are one pattern (`*` for the index);
# each pattern is mutated at one of its leaves, drawn by a generator seeded with zlib.crc32 of the config's and
# the pattern's names, so every process draws the same cases. A mutation must be refused (a ConfigError naming
# the key, or InfeasibleStatics with its reason) unless MAY_ACCEPT lists it for the pattern: there the loader
# may take it (a key with a default deleted, a zero where zero means none, a sign the key allows), and if it
# refuses it, it does so as above.

MUTATIONS = ["delete", "unknown", "string", "list", "negative", "huge", "zero", "none"]

_ACTUATION = {
    "motor.stall_torque": {"delete"},  # defaults
    "motor.no_load_speed": {"delete"},
    "spindles.*.travel.0": {"negative", "zero"},  # the low end: any angle <= 0
    "spindles.*.travel.1": {"zero"},  # the high end: any angle >= 0
    "spindles.*.windings.*.ratio": {"negative"},  # a signed gear ratio
}
_ENV = {
    "observe_scaled_errors": {"delete"},
    "episode_duration": {"delete"},  # 5 s
    "workspace.theta_max": {"zero"},  # a task of twist alone
    "workspace.psi_max": {"zero"},  # a task of bending alone
    "reward.*": {"delete", "zero"},  # a term left out
    "randomization.*": {"delete", "zero"},  # no randomisation
}
_TRAIN = {
    "*.vec_env": {"delete"},
    "*.env_threads": {"delete", "zero"},  # 0: the CPUs the process may use
    "*.torch_threads": {"delete", "zero"},
    "*.env_kwargs.randomization.gear_ratio_error": {"delete", "zero"},
    "*.hyperparams.*": {"delete"},  # SB3's default
    "*.max_minutes": {"delete", "zero"},  # 0: no time box
    "*.eval_freq": {"delete"},
    "*.eval_episodes": {"delete"},
    "*.checkpoint_freq": {"delete"},
    "*.final_eval_episodes": {"delete", "zero"},  # 0: no final evaluation
}
MAY_ACCEPT = {
    ("spine", "paper"): {
        "damping": {"zero"},
        "q_min": {"zero"},  # slack cables allowed
        "gravity": {"zero"},
        "rod_radius": {"delete"},
        "tension_limit": {"delete"},
    },
    ("actuation", "columns"): _ACTUATION,
    ("actuation", "bend_twist"): {**_ACTUATION, "spindles.*.windings.*.gaps": {"list"}},  # [1, 2, 3]: gaps
    ("env", "bend"): _ENV,
    ("env", "bend_twist"): _ENV,
    ("train", "sac_bend"): {**_TRAIN, "*.hyperparams.learning_starts": {"delete", "zero"}},
    ("train", "ppo_bend"): {
        **_TRAIN,
        "*.policy_kwargs.log_std_init": {"delete", "negative", "zero"},  # a log: any sign
        "*.hyperparams.gae_lambda": {"delete", "zero"},
        "*.hyperparams.ent_coef": {"delete", "zero"},
        "*.hyperparams.target_kl": {"delete", "none"},  # None: no limit
        "*.lr_schedule": {"delete"},
        "*.lr_final": {"delete", "zero"},  # anneal to nothing
    },
}


def _leaves(data, prefix=(), pattern=()):
    """(path, pattern) of every leaf: the pattern has `*` for the index of a record (a mapping) in a list."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, prefix + (k,), pattern + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _leaves(v, prefix + (i,), pattern + ("*" if isinstance(v, dict) else i,))
    else:
        yield prefix, ".".join(map(str, pattern))


def _mutate(data, path, how):
    data = copy.deepcopy(data)
    node = data
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    number = isinstance(node[last], (int, float)) and not isinstance(node[last], bool)
    if how == "delete" and isinstance(node, dict):
        del node[last]
    elif how == "unknown" and isinstance(node, dict):
        node[f"{last}_typo"] = 1
    elif how == "string":
        node[last] = "not-a-number" if not isinstance(node[last], str) else 12.5
    elif how == "list":
        node[last] = [1, 2, 3]
    elif how == "negative" and number:
        node[last] = -abs(node[last]) - 1
    elif how == "huge" and number:
        node[last] = 1e12
    elif how == "zero" and number:
        node[last] = 0
    elif how == "none":
        node[last] = None
    else:
        return None
    return data


def _config_data(kind, name):
    folder = TRAIN_CONFIG_DIR if kind == "train" else CONFIG_DIR / kind
    return yaml.safe_load((folder / f"{name}.yaml").read_text())


def _fuzz_cases(kind, name):
    """[(pattern, path, mutation, mutated data, must be refused)] of a shipped config, the same in every process."""
    data = _config_data(kind, name)
    patterns = {}
    for path, pattern in _leaves(data):
        patterns.setdefault(pattern, []).append(path)
    allowed = MAY_ACCEPT[(kind, name)]
    cases = []
    for pattern, paths in patterns.items():
        rng = np.random.default_rng(zlib.crc32(f"{kind}/{name}/{pattern}".encode()))
        path = paths[rng.integers(len(paths))]
        may = set().union(*(hows for p, hows in allowed.items() if fnmatch.fnmatchcase(pattern, p)))
        for how in MUTATIONS:
            mutated = _mutate(data, path, how)
            if mutated is not None:
                cases.append((pattern, ".".join(map(str, path)), how, mutated, how not in may))
    return cases


def _load_spine_and_env(path):
    cfg = load_spine_config(path)
    UltraSpineEnv("bend", spine=str(path))
    return cfg


def _load_layout_and_bind(path):
    lay = load_layout(path)
    cfg = load_spine_config("paper")
    ik = InverseStatics(cfg, "routed")
    Actuation(lay, ik.cable_names, cfg.n_vertebrae, "routed", ik.solve().rest_lengths)


def _load_train(path):
    from ultra_spine_agents.training.config import load_train_config

    load_train_config(path)


LOADERS = {
    ("spine", "paper"): _load_spine_and_env,
    ("actuation", "columns"): _load_layout_and_bind,
    ("actuation", "bend_twist"): _load_layout_and_bind,
    ("env", "bend"): lambda p: UltraSpineEnv(str(p)),
    ("env", "bend_twist"): lambda p: UltraSpineEnv(str(p)),
    ("train", "sac_bend"): _load_train,
    ("train", "ppo_bend"): _load_train,
}


def _refusal(loader, path, key):
    """None if `loader` takes the file, else how it refused (a ConfigError that does not name the key fails)."""
    try:
        loader(path)
    except ConfigError as err:
        leaf = key.split(".")[-1]
        named = [k for k in key.split(".") if not k.isdigit()]
        assert any(k in str(err) for k in named) or leaf.isdigit() or "spine" in str(err), (key, str(err))
        return "ConfigError"
    except InfeasibleStatics as err:  # in range but physically impossible: ours, with the reason
        assert err.constraint in ("min_force_density", "rest_length", "equilibrium")
        return "InfeasibleStatics"
    return None  # any other exception type fails the test with its traceback


@pytest.mark.parametrize("kind, name", list(LOADERS), ids=lambda x: str(x))
def test_mutated_configs_are_refused_naming_the_key(tmp_path, kind, name):
    loader = LOADERS[(kind, name)]
    accepted = []
    cases = _fuzz_cases(kind, name)
    for _, key, how, data, must_refuse in cases:
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(data))
        if _refusal(loader, path, key) is None and must_refuse:
            accepted.append(f"{key} {how}")
    assert not accepted, f"{kind} {name}: the loader took {len(accepted)} mutations it must refuse: {accepted}"
    assert sum(c[4] for c in cases) >= len(cases) // 2  # most mutations must be refused


def test_every_may_accept_entry_matches_a_leaf():
    """A MAY_ACCEPT pattern that matches no leaf of its config (a renamed key) would excuse nothing: refused."""
    for (kind, name), allowed in MAY_ACCEPT.items():
        patterns = {pattern for _, pattern in _leaves(_config_data(kind, name))}
        for p, hows in allowed.items():
            assert any(fnmatch.fnmatchcase(pattern, p) for pattern in patterns), (kind, name, p)
            assert hows <= set(MUTATIONS), (kind, name, p)


_CASES = """
import json, sys, zlib
sys.path.insert(0, sys.argv[1])
import test_robustness as t
print(json.dumps({f"{k}/{n}": zlib.crc32(repr([c[:3] for c in t._fuzz_cases(k, n)]).encode()) for k, n in t.LOADERS}))
"""


def test_the_fuzz_draws_the_same_cases_in_another_process():
    here = {f"{k}/{n}": zlib.crc32(repr([c[:3] for c in _fuzz_cases(k, n)]).encode()) for k, n in LOADERS}
    env = {**os.environ, "PYTHONHASHSEED": "12345"}  # hash() would draw others
    proc = subprocess.run(
        [sys.executable, "-c", _CASES, str(Path(__file__).parent)],
        capture_output=True,
        text=True,
        env=env,
        timeout=scaled_timeout(120),
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout) == here


# --- repeatability -----------------------------------------------------------------------------------

_ROLLOUT = """
import hashlib, sys
import gymnasium as gym, numpy as np
import ultra_spine_env

def rollout(env_id, seed):
    env = gym.make(env_id, randomization={"gear_ratio_error": 0.1, "stiffness_spread": 0.05}, faults="lab")
    env.action_space.seed(3)
    obs, _ = env.reset(seed=seed, options={"start": "ik"})
    h = hashlib.sha256(obs.tobytes())
    for _ in range(300):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        h.update(obs.tobytes()); h.update(np.float64(r).tobytes())
        if term or trunc:
            obs, _ = env.reset()
            h.update(obs.tobytes())
    return h.hexdigest()

if __name__ == "__main__":
    print(" ".join(rollout(env_id, 11) for env_id in sys.argv[1:]))
"""


def test_same_seed_bit_identical_in_two_processes_and_another_seed_differs():
    """Seeded rollouts (hardware, observation noise, actions, autoresets) of every id, here and in a child."""
    scope: dict = {}
    exec(_ROLLOUT, scope)
    here = [scope["rollout"](env_id, 11) for env_id in IDS]
    proc = subprocess.run(
        [sys.executable, "-c", _ROLLOUT, *IDS], capture_output=True, text=True, timeout=scaled_timeout(300)
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == here
    assert scope["rollout"](IDS[0], 12) != here[0]


def test_same_seed_identical_in_subproc_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def run(cls, **kw):
        venv = make_vec_env(
            "UltraSpine/Bend-v3",
            n_envs=2,
            seed=5,
            vec_env_cls=cls,
            vec_env_kwargs=kw or None,
            env_kwargs={"randomization": {"gear_ratio_error": 0.1}},
        )
        rng = np.random.default_rng(0)
        obs = [venv.reset()]
        for _ in range(60):
            o, r, d, _ = venv.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
            obs += [o, r]
        venv.close()
        return obs

    a = run(SubprocVecEnv, start_method="fork")
    b = run(DummyVecEnv)
    for x, y in zip(a, b, strict=True):  # DummyVecEnv keeps rewards as float32, SubprocVecEnv as float64
        np.testing.assert_array_equal(np.asarray(x, np.float32), np.asarray(y, np.float32))


# --- training faults ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_training_killed_with_sigkill_resumes_from_its_last_checkpoint(tmp_path):
    from ultra_spine_agents.cli.train import main
    from ultra_spine_agents.training.trainer import checkpoints

    gate = Gate(tmp_path / "gate")
    gate.hold_after(3)  # the run waits after its third checkpoint: killed there, whichever process is faster
    run = tmp_path / "run"
    config = TRAIN_CONFIG_DIR / "sac_bend.yaml"
    cmd = [
        sys.executable,
        "-c",
        GATED_TRAIN,
        "--config",
        str(config),
        "--run-dir",
        str(run),
        "--total-timesteps",
        "100000",
        "--set",
        "final_eval_episodes=0",
        "--set",
        "checkpoint_freq=100",
        "--set",
        "eval_freq=100000",
        "--set",
        "policy_kwargs.net_arch=[16,16]",
        "--set",
        "hyperparams.learning_starts=50",
        "--set",
        "hyperparams.batch_size=32",
    ]
    proc = subprocess.Popen(cmd, cwd=REPO, env=gate.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        (held,) = wait_for(gate.held, 300, "the run's third checkpoint", proc)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=scaled_timeout(60))
    finally:
        if proc.poll() is None:
            proc.kill()
    before = checkpoints(run)
    assert held["pid"] == proc.pid and len(before) == held["checkpoints"] == 3
    monitor = (run / "monitor" / "monitor.csv").read_text()  # VecMonitor of the native vector env
    assert json.loads((run / "status.json").read_text())["status"] == "running"  # killed: nothing written since
    last = before[-1][0]
    assert main(["--resume", str(run), "--total-timesteps", str(last + 150)]) == 0
    from stable_baselines3 import SAC

    assert SAC.load(run / "model.zip").num_timesteps >= last + 150
    assert checkpoints(run)[: len(before)] == before  # nothing of the killed session lost
    assert (run / "monitor" / "monitor.csv").read_text() == monitor  # the killed session's log is kept
    assert (run / "monitor" / f"resume_{last}" / "monitor.csv").is_file()
    assert json.loads((run / "status.json").read_text())["status"] == "finished"
