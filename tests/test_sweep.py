"""`ultra-spine sweep` on one local Ray of 2 CPUs shared by the file's tests (run in this process, as
`ultra-spine sweep`'s main): a grid of seeds and values completes and aggregates (and a killed trial of it
continues its checkpoint), Ctrl-C keeps the finished runs and --resume completes the rest, an Optuna search, and
bad input stops before the sweep runs. Every Ray test is in this file, so `--dist loadfile` runs them in one worker, one
after another. A trial to be killed or interrupted is held at its second checkpoint (tests/training_gate.py,
the Ray workers' setup hook) until the signal has reached it."""

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import yaml
from conftest import scaled_timeout
from training_gate import GATE_ENV, TESTS, Gate

ray = pytest.importorskip("ray")  # the sweep extra (the test extra installs it)
pytest.importorskip("ray.tune")

from ultra_spine_agents.cli.main import main  # noqa: E402
from ultra_spine_agents.training.sweep_spec import SweepSpec, parse_dimension, parse_seeds  # noqa: E402
from ultra_spine_env.errors import ConfigError  # noqa: E402

TINY = [
    "policy_kwargs.net_arch=[16,16]",
    "eval_episodes=2",
    "checkpoint_freq=100",
    "n_envs=1",
    "vec_env=dummy",
    "hyperparams.learning_starts=50",
    "hyperparams.batch_size=32",
    "hyperparams.buffer_size=2000",
]


def _sets(steps: int, eval_freq: int, final_eval: int = 2) -> list[str]:
    pairs = [*TINY, f"n_timesteps={steps}", f"eval_freq={eval_freq}", f"final_eval_episodes={final_eval}"]
    return [a for p in pairs for a in ("--set", p)]


@pytest.fixture(scope="module")
def gate(tmp_path_factory):
    """The module's Ray (2 CPUs), its workers gated by a `Gate`; each test's opening is released after it."""
    gate = Gate(tmp_path_factory.mktemp("gate"))
    path = os.pathsep.join(p for p in (TESTS, os.environ.get("PYTHONPATH")) if p)
    runtime_env = {
        "worker_process_setup_hook": "training_gate.install_from_env",
        "env_vars": {GATE_ENV: str(gate.folder), "PYTHONPATH": path},
    }
    ray.init(num_cpus=2, include_dashboard=False, runtime_env=runtime_env)
    try:
        yield gate
    finally:
        gate.release()
        ray.shutdown()


@pytest.fixture
def held(gate):
    """`gate` opened after a run's second checkpoint for this test, and released after it."""
    gate.hold_after(2)
    try:
        yield gate
    finally:
        gate.release()


class Then(threading.Thread):
    """Once `n` runs are held at the gate, `act(held)` (beside the sweep, which runs in the main thread); on a
    timeout it releases them instead, so the sweep ends, and `error` says what happened."""

    def __init__(self, gate: Gate, n: int, act, seconds: float = 300):
        super().__init__(daemon=True)
        self.gate, self.n, self.act, self.seconds, self.error = gate, n, act, seconds, None

    def run(self) -> None:
        deadline = time.monotonic() + scaled_timeout(self.seconds)
        while len(self.gate.held()) < self.n:
            if time.monotonic() > deadline:
                self.error = f"timed out waiting for {self.n} held runs (held: {self.gate.held()})"
                self.gate.release()
                return
            time.sleep(0.2)
        try:
            self.act(self.gate.held())
        except Exception as err:  # noqa: BLE001 - reported by the test
            self.error = repr(err)

    def check(self) -> None:
        self.join(timeout=scaled_timeout(60))
        assert self.error is None, self.error


def _results(sweep_dir: Path) -> list[dict]:
    return json.loads((sweep_dir / "results.json").read_text())["configurations"]


def test_two_values_complete_and_aggregate_and_a_killed_trial_resumes(gate, tmp_path, capsys):
    """A grid of two trials (one seed each: the seeds' aggregate is the next test's); the first to write its
    second checkpoint is held there and its Ray worker killed:
    Tune retries it, and the retry continues the run from its newest checkpoint."""
    out = tmp_path / "sweep"
    gate.hold_after(2, runs=1)
    try:
        killer = Then(gate, 1, lambda runs: os.kill(runs[0]["pid"], signal.SIGKILL))  # the Ray worker dies
        killer.start()
        grid = ["--seeds", "1", "--grid", "hyperparams.learning_rate=1e-3,3e-4"]
        code = main(["sweep", "sac_bend", "--out", str(out), *grid, *_sets(300, 100)])
        killer.check()
        (victim,) = gate.held()
    finally:
        gate.release()
    assert code == 0, capsys.readouterr().err[-3000:]
    rows = _results(out)
    assert sorted(r["configuration"] for r in rows) == [
        "hyperparams.learning_rate=0.0003",
        "hyperparams.learning_rate=0.001",
    ]
    for r in rows:
        assert r["seeds"] == [1] and r["status"] == ["finished"]
        assert len(r["final_success"]) == 1 and 0.0 <= r["final_success_mean"] <= 1.0
        assert r["final_source"] == ["final evaluation, 2 episodes"]
        assert set(r["reach"]) == {"ik_open_loop", "ik_feedback"}
        for run in map(Path, r["runs"]):  # ordinary run folders, with the trial's value and seed
            body = next(iter(yaml.safe_load((run / "config.yml").read_text()).values()))
            trial = json.loads((run / "trial.json").read_text())
            assert body["hyperparams"]["learning_rate"] == float(r["configuration"].split("=")[1])
            assert body["seed"] == trial["seed"]
            assert (run / "eval" / "curve.jsonl").is_file() and (run / "evaluation.json").is_file()
            assert trial["attempts"] == (2 if str(run.resolve()) == victim["run"] else 1)
    assert (out / "curves.png").stat().st_size > 10_000
    run = Path(victim["run"])  # the killed trial: retried in another worker, from its checkpoint
    assert json.loads((run / "trial.json").read_text())["pid"] != victim["pid"]
    assert "resumed, attempt 2" in (run / "command.txt").read_text()
    from stable_baselines3 import SAC

    assert SAC.load(run / "model.zip").num_timesteps == 300
    assert json.loads((run / "status.json").read_text())["status"] == "finished"
    assert ray.is_initialized()  # the sweep used this process's Ray and left it running


def test_ctrl_c_keeps_the_runs_and_resume_completes_the_sweep(held, tmp_path, capsys):
    out = tmp_path / "sweep"
    interrupt = Then(held, 2, lambda runs: os.kill(os.getpid(), signal.SIGINT))  # both trials held: Ctrl-C
    interrupt.start()
    code = main(["sweep", "sac_bend", "--seeds", "0-1", "--out", str(out), *_sets(400, 200, final_eval=0)])
    interrupt.check()
    log = capsys.readouterr().err
    assert code == 130, log[-3000:]
    assert "--resume" in log
    runs = sorted((out / "runs").glob("*_s*"))
    assert len(runs) == 2 and all(len(list(r.glob("checkpoints/model_*_steps.zip"))) >= 2 for r in runs)
    assert all(json.loads((r / "status.json").read_text())["status"] != "finished" for r in runs)
    assert main(["sweep", "--resume", str(out)]) == 0, capsys.readouterr().err[-3000:]
    (row,) = _results(out)
    assert sorted(row["seeds"]) == [0, 1] and row["status"] == ["finished", "finished"]
    assert "± " in (out / "results.md").read_text()  # the seeds' aggregate
    assert all("resumed" in r.joinpath("command.txt").read_text() for r in runs)


def test_optuna_search_samples_the_range(gate, tmp_path, capsys):
    out = tmp_path / "sweep"
    search = ["--search", "optuna", "--trials", "2", "--grid", "hyperparams.learning_rate=loguniform:1e-4:1e-3"]
    assert main(["sweep", "sac_bend", "--out", str(out), *search, *_sets(200, 100)]) == 0, capsys.readouterr().err[
        -3000:
    ]
    rows = _results(out)
    assert sum(len(r["seeds"]) for r in rows) == 2
    for r in rows:
        assert 1e-4 <= float(r["configuration"].split("=")[1]) <= 1e-3


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--grid", "hyperparams.lerning_rate=1e-3,3e-4"], "lerning_rate"),
        (["--grid", "hyperparams.learning_rate=1e-3,-1"], "hyperparams.learning_rate=-1"),
        (["--grid", "hyperparams.learning_rate=loguniform:1e-4:1e-3"], "needs --search optuna"),
        (["--grid", "seed=1,2"], "--seeds"),
        (["--seeds", "3-1"], "--seeds"),
        (["--set", "n_envs=0"], "n_envs"),
        (["--search", "optuna"], "--trials"),
    ],
)
def test_bad_input_is_a_config_error_before_the_sweep_runs(tmp_path, capsys, monkeypatch, argv, words):
    import ultra_spine_agents.cli.sweep as command

    def run_sweep(*args, **kwargs):
        raise AssertionError("the sweep ran")

    monkeypatch.setattr(command, "run_sweep", run_sweep)
    out = tmp_path / "sweep"
    assert main(["sweep", "sac_bend", "--out", str(out), *argv]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def test_parsing_known_answers():
    assert parse_seeds("0-2,10,1") == [0, 1, 2, 10]
    assert parse_seeds("7") == [7]
    with pytest.raises(ConfigError, match="--seeds"):
        parse_seeds("a")
    d = parse_dimension("policy_kwargs.net_arch=[64,64],[256,256]")
    assert d.key == "policy_kwargs.net_arch" and d.values == ([64, 64], [256, 256])
    assert parse_dimension("hyperparams.learning_rate=1e-3,3e-4").values == (1e-3, 3e-4)
    r = parse_dimension("hyperparams.n_epochs=randint:5:20")
    assert (r.kind, r.low, r.high) == ("randint", 5.0, 20.0)
    with pytest.raises(ConfigError, match="LOW > 0"):
        parse_dimension("hyperparams.learning_rate=loguniform:0:1")


def test_grid_points_and_trial_cpus():
    from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR
    from ultra_spine_env.config import load_yaml

    path = TRAIN_CONFIG_DIR / "sac_bend.yaml"
    spec = SweepSpec(
        config=str(path),
        config_data=load_yaml(path),
        dimensions=[
            parse_dimension("hyperparams.learning_rate=1e-3,3e-4"),
            parse_dimension("hyperparams.tau=0.01,0.02"),
        ],
    )
    assert len(spec.grid_points()) == 4
    cfg = spec.train_config(spec.grid_points()[0], 3)
    assert cfg.seed == 3 and cfg.hyperparams["learning_rate"] == 1e-3 and cfg.hyperparams["tau"] == 0.01
    assert spec.trial_cpus(cfg) == max(cfg.env_threads or 1, cfg.torch_threads)
    again = SweepSpec(**json.loads(spec.to_json()))
    assert again.grid_points() == spec.grid_points()


def test_a_trial_runs_all_cpus_settings_on_its_own_share():
    """`env_threads: 0` and `torch_threads: 0` (all CPUs) become the trial's CPUs, not the machine's."""
    from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR
    from ultra_spine_env.config import load_yaml

    path = TRAIN_CONFIG_DIR / "ppo_bend.yaml"
    data = load_yaml(path)
    assert next(iter(data.values()))["env_threads"] == 0 and next(iter(data.values()))["torch_threads"] == 0
    one = SweepSpec(config=str(path), config_data=data, dimensions=[parse_dimension("hyperparams.gamma=0.99")])
    cfg = one.train_config(one.grid_points()[0], 0)
    assert one.trial_cpus(cfg) == 1 and (cfg.env_threads, cfg.torch_threads) == (1, 1)
    three = SweepSpec(**{**json.loads(one.to_json()), "cpus_per_trial": 3})
    cfg = three.train_config(three.grid_points()[0], 0)
    assert (cfg.env_threads, cfg.torch_threads) == (3, 3)
