"""Bad input is refused with a clear error, as the README says: actions of a real number dtype are cast to float64
and any other dtype raises; targets outside the workspace, twists on Bend and waypoints outside it raise ValueError
naming the bound; the command line exits with status 2 on bad input, whichever subcommand, naming what is wrong."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import scaled_timeout

import ultra_spine_env  # noqa: F401

BEND = "UltraSpine/Bend-v3"
ACTION = [1.0, 0.0, -1.0, 0.0]


@pytest.fixture(scope="module")
def envs():
    """One env per id, shared by the tests of this module (each resets it with its seed before use). Reset once
    at once: Gymnasium's env checker, whose first reset a refused target would be, then loses track of the env."""
    made = {}

    def get(env_id: str):
        if env_id not in made:
            made[env_id] = gym.make(env_id)
            made[env_id].reset(seed=0)
        return made[env_id]

    yield get
    for env in made.values():
        env.close()


@pytest.fixture(scope="module")
def vector_bend():
    """A native vector env of two Bend spines, shared like `envs`."""
    vec = gym.make_vec(BEND, num_envs=2, vectorization_mode="vector_entry_point")
    yield vec
    vec.close()


def _step(env, action) -> np.ndarray:
    env.reset(seed=3)
    return env.step(action)[0]


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.uint8, np.float16, np.float32, np.float64])
def test_an_action_of_any_real_dtype_is_cast_to_float64(envs, dtype):
    action = np.array([1, 0, 1, 0] if np.issubdtype(dtype, np.unsignedinteger) else ACTION, dtype=dtype)
    expected = _step(envs(BEND), action.astype(np.float64))
    assert np.array_equal(_step(envs(BEND), action), expected)


@pytest.mark.parametrize(
    "action, dtype_name",
    [
        (np.array([True, False, True, False]), "bool"),
        (np.array([1 + 0j, 0, 0, 0]), "complex128"),
        (np.array(["1", "0", "0", "0"]), "<U1"),
        (np.array([1.0, None, 0.0, 0.0], dtype=object), "object"),
    ],
)
def test_an_action_of_another_dtype_is_refused_naming_it(envs, vector_bend, action, dtype_name):
    env = envs(BEND)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"real number type .*got {dtype_name}"):
        env.unwrapped.step(action)
    vector_bend.reset(seed=0)
    with pytest.raises(ValueError, match=rf"real number type .*got {dtype_name}"):
        vector_bend.step(np.stack([action, action]))


def test_the_vector_env_casts_integer_actions_too(vector_bend):
    vector_bend.reset(seed=0)
    a = vector_bend.step(np.array([ACTION, ACTION], dtype=np.int8))[0]
    vector_bend.reset(seed=0)
    b = vector_bend.step(np.array([ACTION, ACTION], dtype=np.float64))[0]
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "env_id, target, words",
    [
        (BEND, (0.3, 0.0), r"\|theta_x\|, \|theta_y\| must be <= 0.15 rad per gap .*workspace.theta_max"),
        (BEND, (0.6, 0.6), r"\|theta_x\|, \|theta_y\| must be <= 0.15 rad per gap .*workspace.theta_max"),
        (BEND, (0.5, 0.0), r"must be <= 0.15"),  # not InfeasibleStatics: the bound is named first
        (BEND, (0.05, 0.0, 0.02), r"psi must be 0, a bend task has no twist"),
        ("UltraSpine/BendTwist-v3", (0.0, 0.0, 0.2), r"\|psi\| must be <= 0.05 rad per gap"),
        ("UltraSpine/BendTwist-v3", (0.05, 0.0, 0.2), r"\|psi\| must be <= 0.05 rad per gap"),
        ("UltraSpine/Track-v3", [[0.05, 0.0], [0.3, 0.0]], r"waypoints"),
    ],
)
def test_a_target_outside_the_workspace_is_refused_naming_the_bound(envs, env_id, target, words):
    env = envs(env_id)
    with pytest.raises(ValueError, match=words):
        env.reset(seed=0, options={"target": target})
    env.reset(seed=0)  # and the env still works
    assert np.isfinite(env.step(np.zeros(4, np.float32))[0]).all()


CLI_CASES = [
    (["ik", "--bend-x", "nan"], "--bend-x = nan"),
    (["ik", "--bend-x", "0.5"], "InfeasibleStatics"),  # in range, but no tension set holds it: reported
    (["ik", "--twist", "2"], "--twist = 2.0"),
    (["ik", "--twist", "nan"], "--twist = nan"),
    (["ik", "--mode", "approximate"], "argument --mode: invalid choice: 'approximate'"),
    (["ik", "--config", "no_such_spine"], "no spine config 'no_such_spine'"),
    (["paper", "--drag", "-1"], "--drag = -1.0 must be >= 0"),
    (["bench", "--seconds", "0"], "--seconds must be positive"),
    (["evaluate", "--controller", "nope"], "--controller 'nope' is not a controller"),
    (["evaluate", "--policy", "no_such_policy"], "no policy 'no_such_policy'"),
    (["record", "--controller", "zero", "--out", "x.txt"], "--out 'x.txt' must end in .rrd"),
    (["curves", "no_such_run"], "no_such_run: not a run folder"),
    (["train", "--set", "hyperparams.learning_rate=abc"], "key 'hyperparams.learning_rate': type error"),
    (["train", "--config", "no_such_config"], "training config 'no_such_config' not found"),
    (["evaluate", "--episodes", "many"], "argument --episodes: invalid int value"),  # argparse's own: also 2
    (["no_such_command"], "invalid choice: 'no_such_command'"),
]


@pytest.mark.parametrize("argv, named", CLI_CASES, ids=[" ".join(argv) for argv, _ in CLI_CASES])
def test_bad_input_exits_with_status_2_from_every_subcommand_naming_the_problem(
    argv, named, tmp_path, monkeypatch, capsys
):
    """In this process, through `ultra-spine`'s main (the entry point's own process: the next test); the last line
    of stderr is the command's and names the bad input."""
    from ultra_spine_agents.cli.main import main

    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's errors and the subcommands' `fail`
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2, err
    last = err.strip().splitlines()[-1]
    assert "Traceback" not in err and last.startswith(("ultra-spine", "usage:")), err
    assert named in last, err


def test_the_entry_point_exits_with_status_2_and_no_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ultra_spine_agents.cli", "evaluate", "--controller", "nope"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=scaled_timeout(300),
    )
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and proc.stderr.strip().splitlines()[-1].startswith("ultra-spine evaluate")


def test_train_py_exits_with_status_2_on_bad_input(tmp_path):
    from ultra_spine_agents.cli.train import main

    assert main(["--set", "n_envs=abc"]) == 2
    assert main(["--resume", str(tmp_path / "nowhere")]) == 2


def test_version_flag_prints_the_package_version(capsys):
    from ultra_spine_agents.cli.main import main

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"ultra-spine {ultra_spine_env.__version__} ") and f"-v{ultra_spine_env.ENV_VERSION}" in out
    from importlib.metadata import version

    assert ultra_spine_env.__version__ == version("ultra-spine-env")


@pytest.mark.parametrize("mode", ["next_step", "NextStep", "NEXT_STEP", "same_step", "SameStep"])
def test_the_vector_envs_autoreset_mode_by_name_or_value(mode):
    from gymnasium.vector import AutoresetMode

    envs = gym.make_vec(BEND, num_envs=1, vectorization_mode="vector_entry_point", autoreset_mode=mode)
    assert envs.metadata["autoreset_mode"] == (
        AutoresetMode.NEXT_STEP if "ext" in mode.lower() else AutoresetMode.SAME_STEP
    )
    envs.close()
    with pytest.raises(ValueError, match="autoreset_mode must be one of \\['next_step', 'same_step'\\]"):
        gym.make_vec(BEND, num_envs=1, vectorization_mode="vector_entry_point", autoreset_mode="later")
