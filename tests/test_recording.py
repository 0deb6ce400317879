"""Rerun recordings: `RecordRerun` and `ultra-spine record`, read back with rerun's own reader."""

import os
import select
import shutil
import signal
import subprocess
import sys
import textwrap
import warnings
from collections import defaultdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from conftest import scaled_timeout
from rerun.chunk import RrdReader

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.cli.main import main
from ultra_spine_agents.controllers.registry import make_baseline
from ultra_spine_agents.evaluation.episodes import run_episode
from ultra_spine_agents.runs import PRETRAINED_DIR
from ultra_spine_env.recording import RecordRerun, SpineDrawing, recover_recording, tension_colors

ENV = "UltraSpine/Bend-v3"
N_CABLES = 32
RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


# Columns by the component each archetype field logs, as rerun's own descriptors name it (what RecordRerun logs
# through the same archetypes), not by a version's column-name convention.
STRIPS = rr.LineStrips3D.descriptor_strips().component
COLORS = rr.LineStrips3D.descriptor_colors().component
LABELS = rr.LineStrips3D.descriptor_labels().component
TRANSLATION = rr.Transform3D.descriptor_translation().component
POSITIONS = rr.Points3D.descriptor_positions().component
SCALARS = rr.Scalars.descriptor_scalars().component
LOG_TEXT = rr.TextLog.descriptor_text().component
DOCUMENT = rr.TextDocument.descriptor_text().component


def read_back(path: Path) -> dict[str, dict[str, list]]:
    """{entity path: {column: values}} of the temporal rows of the file's recording, in step order (static rows
    under the key `<entity>:static`), read with rerun's reader: a data column under the component its field's
    metadata names, an index column (our timelines) under its name, as integer nanoseconds for times."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        key = chunk.entity_path + (":static" if chunk.is_static else "")
        for field, column in zip(batch.schema, batch.columns, strict=True):
            meta = field.metadata or {}
            kind = meta.get(rr.RERUN_KIND)
            if kind == rr.RERUN_KIND_CONTROL:
                continue
            name = field.name if kind == rr.RERUN_KIND_INDEX else meta.get(rr.SORBET_COMPONENT, b"").decode()
            if pa.types.is_temporal(column.type):
                column = column.cast(pa.int64())
            out[key][name or field.name].extend(column.to_pylist())
    for columns in out.values():
        if "step" in columns:
            order = np.argsort(columns["step"], kind="stable")
            for name in list(columns):
                columns[name] = [columns[name][i] for i in order]
    return out


def verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=scaled_timeout(120)
    )


@pytest.fixture(scope="module")
def one_episode(tmp_path_factory):
    """A 1-episode ik_feedback rollout recorded with the wrapper; the env's own values kept beside it."""
    path = tmp_path_factory.mktemp("rec") / "episode.rrd"
    env = RecordRerun(gym.make(ENV), path, flush_every=7, properties={"controller": "ik_feedback"})
    ctrl = make_baseline("ik_feedback", env)
    seen = {"orientation": [], "reward": [], "terms": [], "tip": None}

    class Spy(gym.Wrapper):  # outside the recorder: sees what it saw
        def reset(self, **kw):
            obs, info = self.env.reset(**kw)
            seen["orientation"].append(info["tip_orientation_error"])
            return obs, info

        def step(self, action):
            obs, reward, term, trunc, info = self.env.step(action)
            seen["orientation"].append(info["tip_orientation_error"])
            seen["reward"].append(reward)
            return obs, reward, term, trunc, info

    result = run_episode(Spy(env), ctrl, seed=3)
    u = env.unwrapped
    seen["tip"] = u.physics.vertebra_poses()[1][-1]
    seen["target_tip"] = u.reachable_pose(u.target)[1][1][-1]
    seen["dt"] = u.dt
    env.close()
    return path, result, seen


def test_recording_verifies(one_episode):
    path, _, _ = one_episode
    proc = verify(path)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_cables_vertebrae_target_and_series_at_their_paths(one_episode):
    path, result, seen = one_episode
    data = read_back(path)
    rows = result.steps + 1  # the reset state and every step
    assert result.steps == 250
    steps = list(range(rows))

    cables = data["/world/spine/cables"]
    assert cables["step"] == steps
    assert all(len(strips) == N_CABLES for strips in cables[STRIPS])
    assert all(len(c) == N_CABLES for c in cables[COLORS])
    assert {len(s) for s in cables[STRIPS][0]} == {2, 3, 4, 5}  # routed cables through eyelets
    assert len(data["/world/spine/cables:static"][LABELS][0]) == N_CABLES

    for i in range(1, 5):
        v = data[f"/world/spine/vertebra_{i}"]
        assert v["step"] == steps and len(v[TRANSLATION]) == rows
        assert len(data[f"/world/spine/vertebra_{i}/rods:static"][STRIPS][0]) == 4
        assert len(data[f"/world/spine/vertebra_{i}/nodes:static"][POSITIONS][0]) == 4
    np.testing.assert_allclose(data["/world/spine/vertebra_4"][TRANSLATION][-1][0], seen["tip"])
    assert "/world/spine/vertebra_0:static" in data  # the base, fixed

    target = data["/world/target/vertebra_4"]
    assert target["step"] == [0]  # logged at the reset
    np.testing.assert_allclose(target[TRANSLATION][0][0], seen["target_tip"])
    assert len(data["/world/target/vertebra_4/rods:static"][STRIPS][0]) == 4

    orientation = data["/plots/tip_error/orientation"]
    assert orientation["step"] == steps
    np.testing.assert_allclose(np.ravel(orientation[SCALARS]), seen["orientation"])
    assert len(data["/plots/tip_error/position"]["step"]) == rows
    for entity, width in (("spindle_angles", 4), ("motor_torques", 4), ("cable_tensions", N_CABLES)):
        series = data[f"/plots/{entity}"]
        assert series["step"] == steps and {len(v) for v in series[SCALARS]} == {width}
    rewards = data["/plots/reward_terms"]
    assert rewards["step"] == steps[1:]  # no reward at the reset
    values = np.array(rewards[SCALARS])
    assert values.shape == (result.steps, 6)
    np.testing.assert_allclose(values[:, 5], seen["reward"])
    np.testing.assert_allclose(values[:, :5].sum(axis=1), values[:, 5], atol=1e-9)

    # Simulated time: one control period per step; a single episode.
    sim_time = np.array(orientation["sim_time"]) * 1e-9
    np.testing.assert_allclose(sim_time, np.arange(rows) * seen["dt"], atol=1e-6)
    assert set(orientation["episode"]) == {0}
    assert len(data["/events"][LOG_TEXT]) == 2  # start and end
    assert "ik_feedback" in data["/description:static"][DOCUMENT][0][0]


def test_cli_record_writes_a_verified_recording(tmp_path, capsys):
    out = tmp_path / "rollout.rrd"
    argv = ["record", "--controller", "zero", "--env", ENV, "--episodes", "1", "--seed", "5", "--out", str(out)]
    assert main([*argv, "--no-progress"]) == 0
    assert f"rerun {out}" in capsys.readouterr().out
    assert verify(out).returncode == 0
    data = read_back(out)
    assert data["/world/spine/cables"]["step"] == list(range(251))
    assert data["/world/target/vertebra_4"]["step"] == [0]
    blueprints = RrdReader(out).blueprints()
    assert len(blueprints) == 1  # the 3D view beside the plots


def test_cli_record_names_a_shipped_policy_by_its_package_path(tmp_path):
    """The recording's source is the same on every machine: the zip relative to the package."""
    out = tmp_path / "bend.rrd"
    argv = ["record", "--policy", "bend", "--env", ENV, "--episodes", "1", "--seed", "5", "--out", str(out)]
    assert main([*argv, "--no-progress"]) == 0
    text = read_back(out)["/description:static"][DOCUMENT][0][0]
    assert "- source: `ultra_spine_agents/pretrained/bend/model.zip`" in text
    assert str(PRETRAINED_DIR) not in text  # not this machine's absolute path


def test_cli_record_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["record", "--controller", "ik_feedback,zero", "--out", str(tmp_path / "x.rrd")])
    assert "one controller at a time" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["record", "--controller", "zero", "--out", str(tmp_path / "x.txt")])
    assert "--out" in capsys.readouterr().err


def test_every_nth_episode_of_an_sb3_evaluation(tmp_path):
    """As the training's evaluation callback would use it: inside a VecEnv, every 2nd episode."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    path = tmp_path / "eval.rrd"
    steps = 12
    venv = DummyVecEnv([lambda: RecordRerun(gym.make(ENV, max_episode_steps=steps), path, every=2)])
    evaluate_policy(make_baseline("zero", venv.envs[0]), venv, n_eval_episodes=3, warn=False)
    venv.close()
    assert verify(path).returncode == 0
    data = read_back(path)
    cables = data["/world/spine/cables"]
    assert sorted(set(cables["episode"])) == [0, 2]  # the VecEnv's auto-reset starts episode 3: not recorded
    assert cables["step"] == list(range(2 * (steps + 1)))  # episodes follow each other on `step`
    assert data["/world/target/vertebra_4"]["episode"] == [0, 2]


def test_paired_evaluation_records_every_nth_episode(tmp_path):
    from ultra_spine_agents.evaluation.paired import ControllerSpec, evaluate

    path = tmp_path / "eval.rrd"
    spec = ControllerSpec("baseline", "zero")
    summary, _ = evaluate(spec, ENV, 3, env_kwargs={"max_episode_steps": 8}, record_path=path, record_every=2)
    assert summary["episodes"] == 3 and verify(path).returncode == 0
    data = read_back(path)
    assert data["/world/target/vertebra_4"]["episode"] == [0, 2]
    assert "zero" in data["/description:static"][DOCUMENT][0][0]


def test_one_file_per_episode(tmp_path):
    env = RecordRerun(gym.make(ENV, max_episode_steps=5), tmp_path / "ep_{episode:02d}.rrd", every=2)
    ctrl = make_baseline("zero", env)
    for seed in range(3):
        run_episode(env, ctrl, seed)
    env.close()
    assert [p.name for p in env.paths] == ["ep_00.rrd", "ep_02.rrd"]
    for p in env.paths:
        assert verify(p).returncode == 0
        assert read_back(p)["/plots/tip_error/orientation"]["step"] == list(range(6))


CHILD = """
import sys
import gymnasium as gym
import numpy as np
import ultra_spine_env
from ultra_spine_env.recording import RecordRerun

env = RecordRerun(gym.make("UltraSpine/Bend-v3"), sys.argv[1], flush_every=10)
env.reset(seed=0)
for k in range(1, 251):
    env.step(np.full(4, 0.5, np.float32))
    if k == 45:  # flushed at steps 10, 20, 30, 40
        print("at step 45", flush=True)
        sys.stdin.read()  # until the test kills it
"""


def test_killed_mid_episode_the_file_reads_up_to_the_last_flush(tmp_path):
    path = tmp_path / "killed.rrd"
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(CHILD), str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], scaled_timeout(120))
        assert ready, "the child wrote nothing"
        assert proc.stdout.readline().strip() == "at step 45"  # a whole line, flushed at once
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=scaled_timeout(30)) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
    with warnings.catch_warnings():  # rerun's reader may warn that the stream has no footer yet
        warnings.simplefilter("ignore")
        data = read_back(path)
    steps = data["/world/spine/cables"]["step"]
    assert steps == list(range(len(steps))) and 41 <= len(steps) <= 46
    assert data["/plots/cable_tensions"]["step"][:41] == list(range(41))
    assert data["/world/target/vertebra_4"]["step"] == [0]
    assert "/world/spine/vertebra_4/rods:static" in data

    # Killed in the middle of a write: the file ends in a partial message (rerun's readers raise on it
    # or skip it, by version); recovery cuts it off and writes a complete, verifiable recording.
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(path.read_bytes()[:-100])
    assert verify(cut).returncode != 0
    recovered, dropped = recover_recording(cut)
    assert recovered.name == "cut.recovered.rrd" and 0 < dropped < 10_000
    assert verify(recovered).returncode == 0
    steps = read_back(recovered)["/world/spine/cables"]["step"]
    assert steps == list(range(len(steps))) and len(steps) >= 31


def test_tension_colors():
    c = tension_colors(np.array([0.0, 1e-3, 50.0, 100.0, 500.0, np.nan]), scale=100.0)
    assert c.dtype == np.uint8 and c.shape == (6, 4)
    assert tuple(c[0]) == tuple(c[5]) == (140, 140, 140, 255)  # slack (and unknown) grey
    assert c[1, 2] > c[1, 0]  # barely taut: blue
    assert c[3, 0] > c[3, 2] and tuple(c[3]) == tuple(c[4])  # at and above the scale: red


def test_needs_an_ultra_spine_env(tmp_path):
    class Other(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (1,))
        action_space = gym.spaces.Box(-1, 1, (1,))

    with pytest.raises(TypeError, match="UltraSpineEnv"):
        RecordRerun(Other(), tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="flush_every"):
        RecordRerun(gym.make(ENV), tmp_path / "x.rrd", flush_every=0)


def test_library_does_not_import_agents():
    code = "import sys, ultra_spine_env.recording; sys.exit(any(m.startswith('ultra_spine_ag') for m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], timeout=scaled_timeout(120)).returncode == 0


@pytest.mark.parametrize(("curve", "speed"), [("linear", "speed a * max_speed"), ("cubic", "speed a^3 * max_speed")])
def test_description_says_how_an_action_turns_a_spindle(curve, speed):
    env = gym.make(ENV, action_curve=curve)
    text = SpineDrawing(env, rr.RecordingStream("ultra_spine_test")).description()
    assert speed in text
    env.close()
