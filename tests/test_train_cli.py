"""`ultra-spine train` and train.py as a user meets them: the run folder first, progress in a log, an ETA that
respects the time box, the final table's units, SIGTERM handled as Ctrl-C, and the exit statuses."""

import io
import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import scaled_timeout, wait_for

from ultra_spine_agents.cli import exits
from ultra_spine_agents.cli.main import build_parser
from ultra_spine_agents.cli.main import main as ultra_spine
from ultra_spine_agents.cli.train import main as train_py
from ultra_spine_agents.training.callbacks import Progress, eta_seconds
from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR
from ultra_spine_agents.training.trainer import checkpoints, format_final_table

REPO = Path(__file__).resolve().parent.parent

#: A run of sac_bend that takes a few seconds: one env, a tiny network, a checkpoint every 100 steps.
FAST = [
    "--config", "sac_bend", "--set", "policy_kwargs.net_arch=[16,16]", "--set", "eval_freq=100000",
    "--set", "eval_episodes=1", "--set", "checkpoint_freq=100", "--set", "n_envs=1", "--set", "vec_env=dummy",
    "--set", "hyperparams.learning_starts=50", "--set", "hyperparams.batch_size=32",
    "--set", "hyperparams.buffer_size=2000", "--set", "final_eval_episodes=0",
]  # fmt: skip


def test_ultra_spine_train_is_train_py(tmp_path, capsys):
    run = tmp_path / "run"
    assert ultra_spine(["train", *FAST, "--run-dir", str(run), "--total-timesteps", "120", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == f"run folder: {run}"  # printed before the training starts
    assert json.loads((run / "status.json").read_text())["status"] == "finished"
    assert (run / "command.txt").read_text().startswith("ultra-spine train --config sac_bend")
    train_actions = {a.dest for a in build_parser()._subparsers._group_actions[0].choices["train"]._actions}
    from ultra_spine_agents.cli.train import build_parser as train_parser

    assert train_actions == {a.dest for a in train_parser()._actions}  # the same flags


def test_every_train_flag_has_a_help_string():
    from ultra_spine_agents.cli.train import build_parser as train_parser

    for action in train_parser()._actions:
        assert action.help, action.dest
    seed = next(a for a in train_parser()._actions if a.dest == "seed")
    assert "seed" in seed.help and "run folder" in seed.help


def test_the_shipped_configs_are_found_by_name():
    from ultra_spine_agents.training.config import load_train_config, train_config_names

    names = train_config_names()
    assert "ppo_bend_anneal" in names and len(names) == len(list(TRAIN_CONFIG_DIR.glob("*.yaml")))
    assert load_train_config("ppo_bend_twist").env_id.startswith("UltraSpine/BendTwist-")


def test_a_misspelt_config_name_suggests_the_shipped_one(capsys):
    assert train_py(["--config", "ppo_bend_anneel"]) == exits.BAD_INPUT
    assert "did you mean 'ppo_bend_anneal'?" in capsys.readouterr().err


@pytest.mark.parametrize(
    "done, left, elapsed, box_left, expected",
    [
        (1000, 9000, 10.0, math.inf, 90.0),  # by the rate so far
        (1000, 3_799_000, 10.0, 20.0, 20.0),  # a 0.5-minute box with 10 s gone: 20 s, not the steps' 10.5 h
        (1000, 1000, 10.0, 600.0, 10.0),  # the steps end first
        (0, 1000, 0.0, 30.0, 30.0),  # before any step, the box bounds it
        (0, 1000, 0.0, math.inf, math.inf),
        (1000, 9000, 10.0, -5.0, 0.0),  # past the box
    ],
)
def test_eta_is_the_sooner_of_the_steps_and_the_time_box(done, left, elapsed, box_left, expected):
    assert eta_seconds(done, left, elapsed, box_left) == pytest.approx(expected)


class _Log(io.StringIO):
    def isatty(self) -> bool:
        return False


def test_progress_lines_in_a_log_and_an_eta_within_the_time_box(tmp_path):
    from ultra_spine_agents.training.config import load_train_config
    from ultra_spine_agents.training.trainer import build_model

    cfg = load_train_config(
        "sac_bend",
        [("policy_kwargs.net_arch", [16, 16]), ("vec_env", "dummy"), ("hyperparams.learning_starts", 50)],
        n_envs=1,
    )
    model, venv = build_model(cfg)
    log = _Log()
    progress = Progress(total=3_800_000, max_minutes=0.5, already_s=0.0, stream=log, interval_s=0.0)
    model.learn(60, callback=progress)
    venv.close()
    lines = log.getvalue().splitlines()
    assert len(lines) >= 3 and lines == progress.lines  # a line at the start, then lines, one at the end
    assert all(line.startswith("train: ") and "/3,800,000 steps" in line for line in lines)
    assert "60/3,800,000 steps" in lines[-1]
    for line in lines:  # a 0.5-minute box: never an ETA beyond 30 s, and the box is named as what bounds it
        eta = line.split("ETA ")[1]
        assert eta.endswith("(time box)"), line
        value, unit = eta.split()[:2]
        assert unit == "s" and float(value) <= 30.0, line
    assert "\r" not in log.getvalue()  # not a terminal: plain lines


def test_the_final_table_is_in_percent_and_mrad():
    summary = {
        "success_rate": 0.87,
        "orientation_error_rad": {"mean": 0.0088, "p95": 0.0201},
        "position_error_m": {"mean": 0.0023, "p95": 0.0051},
    }
    evaluation = {"env_id": "UltraSpine/Bend-v3", "env_kwargs": {}, "episodes": 100, "controllers": {"policy": summary}}
    table = format_final_table(evaluation)
    head, row = table.splitlines()[1:3]
    assert "success [%]" in head and "[mrad]" in head and "[mm]" in head and "[rad]" not in head
    assert row.split() == ["policy", "87", "8.8", "20.1", "2.30", "5.10"]
    assert "100 held-out episodes" in table.splitlines()[0]


def test_sigterm_saves_a_checkpoint_and_exits_non_zero(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, str(REPO / "train.py"), *FAST, "--run-dir", str(run), "--total-timesteps", "1000000"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: checkpoints(run), 300, "the first checkpoint", proc)  # training is under way
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=scaled_timeout(300))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == exits.TERMINATED == 143, out.decode()[-2000:]
    status = json.loads((run / "status.json").read_text())
    assert status["status"] == "interrupted" and status["reason"] == "SIGTERM" and status["timesteps"] > 0
    assert (run / "model.zip").is_file()
    assert checkpoints(run)[-1][0] == status["timesteps"]  # the signal left a checkpoint of where it stopped
    assert f"--resume {run}" in out.decode()


def test_sigterm_outside_training_keeps_its_default():
    from ultra_spine_agents.training.trainer import sigterm_as_interrupt

    before = signal.getsignal(signal.SIGTERM)
    with sigterm_as_interrupt():
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before


def _fake_run(path: Path, seed: int, final_episodes: int) -> Path:
    """A run folder with a curve, the baselines' levels and a final evaluation of `final_episodes` episodes."""
    from ultra_spine_agents.runs import RunFolder

    run = RunFolder(path)
    run.create()
    run.write_config({"UltraSpine/Bend-v3": {"algo": "sac", "seed": seed, "env_kwargs": {}}})
    for k, success in enumerate((0.2, 0.6, 0.9)):
        run.append_curve_point({"timesteps": 1000 * (k + 1), "wall_s": 60.0 * (k + 1), "episodes": 4,
                                "success_rate": success, "orientation_error_mean": 0.01,
                                "position_error_mean": 0.002, "return_mean": -1.0})  # fmt: skip
    levels = {b: {"success_rate": 0.5, "orientation_error_mean": 0.01, "episodes": 4} for b in ("ik_open_loop",
              "ik_feedback")}  # fmt: skip
    (run.eval_dir / "baselines.json").write_text(json.dumps(levels))
    controllers = {name: {"success_rate": 0.75} for name in ("policy", "ik_open_loop", "ik_feedback")}
    run.write_evaluation({"env_id": "UltraSpine/Bend-v3", "env_kwargs": {}, "episodes": final_episodes,
                          "controllers": controllers})  # fmt: skip
    return path


def test_curves_markdown_names_the_runs_own_episode_counts(tmp_path, capsys):
    runs = [str(_fake_run(tmp_path / f"run{s}", s, 7)) for s in (0, 1)]
    assert ultra_spine(["curves", *runs, "--out", str(tmp_path / "c.png"), "--markdown"]) == 0
    final = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("| final evaluation"))
    assert final.startswith("| final evaluation (7 held-out episodes) | 75% | 75% |"), final
    _fake_run(tmp_path / "run2", 2, 40)
    assert ultra_spine(["curves", *runs, str(tmp_path / "run2"), "--out", str(tmp_path / "c.png"), "--markdown"]) == 0
    final = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("| final evaluation"))
    assert final.startswith("| final evaluation (7/40 held-out episodes) |"), final
