"""Training smoke tests: every algorithm config for a few hundred steps, resume, Ctrl-C, bad configs."""

import dataclasses
import functools
import json
import os
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import scaled_timeout, wait_for
from training_gate import GATED_TRAIN, Gate

from ultra_spine_agents.cli.train import main
from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, load_train_config, read_train_config_data
from ultra_spine_agents.training.trainer import checkpoints
from ultra_spine_env.errors import CheckpointError, ConfigError

REPO = Path(__file__).resolve().parent.parent
ALL_CONFIGS = sorted(TRAIN_CONFIG_DIR.glob("*.yaml"))


def _vec_env(config: Path) -> str | None:
    return next(iter(read_train_config_data(config).values())).get("vec_env")


# SBX's config trains, resumes and evaluates in test_sbx.py; the warp backend's in test_warp.py
CONFIGS = [p for p in ALL_CONFIGS if not p.stem.startswith("sbx_") and _vec_env(p) != "warp"]
FAST = [
    "--set",
    "policy_kwargs.net_arch=[16,16]",
    "--set",
    "eval_freq=200",
    "--set",
    "eval_episodes=1",
    "--set",
    "checkpoint_freq=100",
    "--set",
    "n_envs=1",
    "--set",
    "vec_env=dummy",
]


def _fast_hyper(config: Path) -> list[str]:
    algo = next(iter(read_train_config_data(config).values()))["algo"]  # a base resolved
    if algo == "ppo":
        return [
            "--set",
            "hyperparams.n_steps=64",
            "--set",
            "hyperparams.batch_size=32",
            "--set",
            "hyperparams.n_epochs=1",
        ]
    return [
        "--set",
        "hyperparams.learning_starts=50",
        "--set",
        "hyperparams.batch_size=32",
        "--set",
        "hyperparams.buffer_size=2000",
    ]


SAC_BEND = TRAIN_CONFIG_DIR / "sac_bend.yaml"


def _args(run: Path, steps: int, config: Path = SAC_BEND, final_eval: int = 0) -> list[str]:
    """train.py arguments of a fast run of `config` into `run`."""
    return [
        "--config", str(config), "--run-dir", str(run), "--total-timesteps", str(steps),
        "--set", f"final_eval_episodes={final_eval}", *FAST, *_fast_hyper(config),
    ]  # fmt: skip


@functools.cache
def _code_path(config: Path) -> str:
    """What a short run of `config` exercises, as text: its resolved config under the smoke test's overrides with
    every number reduced to its sign, the hyperparameters and policy kwargs to their names, and without the env's
    reward weights and randomisation (the env's, tested in test_env.py and test_digests.py: the training runs
    them as any other). Configs that differ only there train through the same code."""

    def shape(x):
        if isinstance(x, dict):
            return {k: shape(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [shape(v) for v in x]
        if isinstance(x, (bool, str)) or x is None:
            return x
        return "0" if x == 0 else "+" if x > 0 else "-"

    args = _args(Path("run"), 256, config)
    sets = [(k, yaml.safe_load(v)) for k, v in (args[i + 1].split("=", 1) for i, a in enumerate(args) if a == "--set")]
    cfg = dataclasses.asdict(load_train_config(config, sets, n_timesteps=256))
    env_kwargs = {k: v for k, v in cfg.pop("env_kwargs").items() if k not in ("reward", "randomization")}
    key = {**shape(cfg), "env_kwargs": shape(env_kwargs)}
    key.update(hyperparams=sorted(cfg["hyperparams"]), policy_kwargs=sorted(cfg["policy_kwargs"]))
    return json.dumps(key, sort_keys=True)


def _smoke_configs() -> list[Path]:
    """One config of each `_code_path`: the first by name."""
    seen = {}
    for config in CONFIGS:
        seen.setdefault(_code_path(config), config)
    return sorted(seen.values())


def test_every_training_config_loads_and_the_smoke_test_covers_its_code_path():
    for config in ALL_CONFIGS:
        load_train_config(config)  # raises ConfigError naming the key
    covered = {_code_path(c) for c in _smoke_configs()}
    assert all(_code_path(c) in covered for c in CONFIGS)
    assert len(covered) >= 12  # algos, ids, action modes, observation entries, schedules, critic_only


@pytest.mark.parametrize("config", _smoke_configs(), ids=lambda p: p.stem)
def test_every_training_code_path_runs_a_few_hundred_steps(tmp_path, config):
    run = tmp_path / "run"
    assert main(_args(run, 256, config)) == 0
    for name in ("config.yml", "command.txt", "model.zip", "status.json"):
        assert (run / name).is_file(), name
    assert (run / "vecnormalize.pkl").is_file()
    # The best model of the validation rounds (eval_freq 200 < 256 steps; a distillation's rounds keep none) with
    # its normalisation beside it.
    distilled = next(iter(yaml.safe_load((run / "config.yml").read_text()).values())).get("distill")
    best = [(run / "best" / name).is_file() for name in ("best_model.zip", "best_model_vecnormalize.pkl")]
    assert best == [not distilled] * 2
    assert json.loads((run / "status.json").read_text())["status"] == "finished"
    assert checkpoints(run)
    assert any((run / "tb").rglob("events.out.tfevents*"))
    resolved = yaml.safe_load((run / "config.yml").read_text())
    assert next(iter(resolved.values()))["n_timesteps"] == 256


def test_final_evaluation_against_both_baselines(tmp_path):
    run = tmp_path / "run"
    assert main(_args(run, 120, final_eval=1)) == 0
    evaluation = json.loads((run / "evaluation.json").read_text())
    assert set(evaluation["controllers"]) == {"policy", "ik_open_loop", "ik_feedback"}
    assert 0.0 <= evaluation["controllers"]["policy"]["success_rate"] <= 1.0


def test_resume_keeps_the_step_count(tmp_path):
    run = tmp_path / "run"
    assert main(_args(run, 200)) == 0
    assert main(["--resume", str(run), "--total-timesteps", "400"]) == 0
    from stable_baselines3 import SAC

    assert SAC.load(run / "model.zip").num_timesteps == 400
    assert (run / "command.txt").read_text().count("\n") == 2


def test_resume_errors(tmp_path):
    assert main(["--resume", str(tmp_path / "nowhere")]) == 2
    run = tmp_path / "run"
    assert main(_args(run, 100)) == 0
    for _, p in checkpoints(run):
        p.write_bytes(p.read_bytes()[:100])  # truncate every checkpoint
    with pytest.raises(CheckpointError, match="no readable checkpoint"):
        from ultra_spine_agents.training.trainer import load_checkpoint

        load_checkpoint(load_train_config(run / "config.yml"), run, 1)


def test_truncated_newest_checkpoint_falls_back_to_the_previous(tmp_path):
    from ultra_spine_agents.training.trainer import load_checkpoint

    run = tmp_path / "run"
    assert main(_args(run, 300)) == 0
    found = checkpoints(run)
    assert len(found) >= 2
    newest = found[-1][1]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    _, _, steps = load_checkpoint(load_train_config(run / "config.yml"), run, 1)
    assert steps == found[-2][0]


def test_ctrl_c_saves_the_model_and_resume_continues(tmp_path, interruptible_popen):
    gate = Gate(tmp_path / "gate")
    gate.hold_after(2)  # the run waits after its second checkpoint for the Ctrl-C
    run = tmp_path / "run"
    cmd = [sys.executable, "-c", GATED_TRAIN, *_args(run, 100000)]
    proc = interruptible_popen(cmd, cwd=REPO, env=gate.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        wait_for(gate.held, 300, "the run's second checkpoint", proc)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=scaled_timeout(120))
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out.decode()[-2000:]
    status = json.loads((run / "status.json").read_text())
    assert status["status"] == "interrupted" and status["timesteps"] > 0
    assert (run / "model.zip").is_file()
    assert checkpoints(run)[-1][0] == status["timesteps"]  # the interrupt left a checkpoint
    assert main(["--resume", str(run), "--total-timesteps", str(status["timesteps"] + 50)]) == 0
    from stable_baselines3 import SAC

    assert SAC.load(run / "model.zip").num_timesteps == status["timesteps"] + 50


@pytest.mark.parametrize(
    "override, words",
    [
        ("hyperparams.learning_rate=-1", "hyperparams.learning_rate"),
        ("hyperparams.gamma=2", "hyperparams.gamma"),
        ("hyperparams.lerning_rate=0.1", "lerning_rate"),
        ("n_envs=0", "n_envs"),
        ("algo=dqn", "algo"),
        ("env_kwargs.randomization.gear_ratio_error=5", "gear_ratio_error"),
        ("policy_kwargs.net_arch=big", "net_arch"),
        ("critic_only=[gear_ratio_error]", "critic_only.*algo 'ppo'"),  # SAC: no single critic of the obs
        ("hyperparams.gradient_steps=0", "hyperparams.gradient_steps.*trains nothing"),
    ],
)
def test_bad_training_config_names_the_key(override, words):
    key, value = override.split("=", 1)
    with pytest.raises(ConfigError, match=words):
        load_train_config(TRAIN_CONFIG_DIR / "sac_bend.yaml", [(key, yaml.safe_load(value))])


@pytest.mark.parametrize("value", ["abc", [1, 2], -0.1, 0, 1e12])
def test_a_bad_target_kl_is_refused_and_none_is_no_limit(value):
    with pytest.raises(ConfigError, match="hyperparams.target_kl"):
        load_train_config(TRAIN_CONFIG_DIR / "ppo_bend.yaml", [("hyperparams.target_kl", value)])
    assert (
        load_train_config(TRAIN_CONFIG_DIR / "ppo_bend.yaml", [("hyperparams.target_kl", None)]).hyperparams[
            "target_kl"
        ]
        is None
    )


def test_cli_reports_config_errors(capsys):
    assert main(["--set", "hyperparams.batch_size=0"]) == 2
    assert "hyperparams.batch_size" in capsys.readouterr().err


def test_train_script_is_thin():
    assert len((REPO / "train.py").read_text().splitlines()) < 15
    assert os.access(REPO / "train.py", os.R_OK)


def test_an_error_raised_while_handling_ctrl_c_counts_as_ctrl_c():
    from ultra_spine_agents.training.trainer import _caused_by_ctrl_c

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError("unexpected pos 11134 vs 11104") from None  # as torch's zip writer does
    except RuntimeError as err:
        suppressed = err
    assert _caused_by_ctrl_c(suppressed)  # `from None` hides the cause, not the context
    assert _caused_by_ctrl_c(KeyboardInterrupt())
    assert not _caused_by_ctrl_c(RuntimeError("a real failure"))


def test_linear_learning_rate_schedule_known_values():
    from ultra_spine_agents.training.trainer import LinearSchedule

    s = LinearSchedule(3e-4, 0.1)
    assert s(1.0) == pytest.approx(3e-4)  # SB3's progress_remaining at the start
    assert s(0.0) == pytest.approx(3e-5)
    assert s(0.5) == pytest.approx(1.65e-4)


def test_linear_schedule_reaches_the_optimizer(tmp_path):
    from stable_baselines3 import SAC

    run = tmp_path / "run"
    args = _args(run, 200) + ["--set", "lr_schedule=linear", "--set", "lr_final=0.5"]
    assert main(args) == 0
    model = SAC.load(run / "model.zip")
    lr0 = load_train_config(run / "config.yml").hyperparams.get("learning_rate", 3e-4)
    assert model.lr_schedule(0.0) == pytest.approx(0.5 * lr0)
    assert model.actor.optimizer.param_groups[0]["lr"] < lr0


def test_the_update_takes_torch_threads_and_the_rollouts_one(tmp_path, monkeypatch):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from ultra_spine_agents.algorithms import update_threads
    from ultra_spine_agents.training.trainer import build_model
    from ultra_spine_env.vector import usable_cpus

    seen = {"update": [], "rollout": []}
    ppo_train = PPO.train

    def spy(self):
        seen["update"].append(torch.get_num_threads())
        ppo_train(self)

    class Rollout(BaseCallback):
        def _on_step(self) -> bool:
            seen["rollout"].append(torch.get_num_threads())
            return True

    monkeypatch.setattr(PPO, "train", spy)
    before = torch.get_num_threads()
    fast = [("policy_kwargs.net_arch", [16, 16]), ("n_envs", 2), ("hyperparams.n_steps", 32)]
    fast += [("hyperparams.batch_size", 32), ("hyperparams.n_epochs", 1), ("torch_threads", 2)]
    cfg = load_train_config(TRAIN_CONFIG_DIR / "ppo_bend.yaml", fast)
    model, venv = build_model(cfg, seed=0)
    try:
        assert isinstance(model, PPO) and type(model) is not PPO  # the update-threads subclass
        model.learn(128, callback=Rollout())
        model.save(tmp_path / "model.zip")
    finally:
        venv.close()
        torch.set_num_threads(before)
    assert seen["update"] == [2, 2] and set(seen["rollout"]) == {1}
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")  # SB3's own loader: a plain PPO, the trained one
    assert type(loaded) is PPO and loaded.num_timesteps == model.num_timesteps
    obs = np.linspace(-1.0, 1.0, model.observation_space.shape[0]).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    all_cpus = load_train_config(TRAIN_CONFIG_DIR / "ppo_bend.yaml", [("torch_threads", 0)])
    assert update_threads(all_cpus.torch_threads) == usable_cpus() and update_threads(cfg.torch_threads) == 2


def test_a_resumed_run_keeps_its_rollouts_on_one_thread(tmp_path):
    import torch

    from ultra_spine_agents.training.trainer import load_checkpoint

    run = tmp_path / "run"
    assert main(_args(run, 200)) == 0
    torch.set_num_threads(2)
    cfg = load_train_config(run / "config.yml")
    model, venv, _ = load_checkpoint(cfg, run, 1)
    venv.close()
    assert torch.get_num_threads() == 1


def _rename_pickled_module(zip_path: Path, module: str, other: str) -> None:
    """Rewrite an SB3 zip as if the objects it pickled had been made by module `other` (of the same length)."""
    import base64

    entries = {}
    with zipfile.ZipFile(zip_path) as z:
        for name in z.namelist():
            entries[name] = z.read(name)
    data = json.loads(entries["data"])
    for item in data.values():
        if isinstance(item, dict) and ":serialized:" in item:
            raw = base64.b64decode(item[":serialized:"]).replace(module.encode(), other.encode())
            item[":serialized:"] = base64.b64encode(raw).decode()
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as z:
        for name, content in entries.items():
            z.writestr(name, content)


def test_a_run_of_an_older_layout_resumes_with_its_configs_schedule(tmp_path):
    """A checkpoint pickles the linear learning-rate schedule with the name of the module that made it (a run of
    an older layout of the package names one that is gone): --resume takes the schedule from the run's config."""
    from stable_baselines3 import SAC

    from ultra_spine_agents.training.trainer import LinearSchedule, load_checkpoint

    run = tmp_path / "run"
    assert main(_args(run, 200) + ["--set", "lr_schedule=linear", "--set", "lr_final=0.5"]) == 0
    module = LinearSchedule.__module__
    for zip_path in (run / "checkpoints").glob("model_*_steps.zip"):
        _rename_pickled_module(zip_path, module, module[:-1] + "x")
    with pytest.raises(ModuleNotFoundError):
        SAC.load(checkpoints(run)[-1][1])
    cfg = load_train_config(run / "config.yml")
    model, venv, steps = load_checkpoint(cfg, run, 1)
    venv.close()
    assert steps == 200 and model.lr_schedule(0.0) == pytest.approx(0.5 * cfg.hyperparams["learning_rate"])


def test_curves_of_two_runs(tmp_path):
    from ultra_spine_agents.cli.main import main as cli_main
    from ultra_spine_agents.training.curves import first_reach

    runs = []
    for seed in (0, 1):
        run = tmp_path / f"run{seed}"
        args = _args(run, 240, final_eval=1) + ["--set", f"seed={seed}", "--set", "eval_freq=120"]
        assert main(args) == 0
        runs.append(str(run))
    out = tmp_path / "curves.png"
    summary = tmp_path / "curves.json"
    assert cli_main(["curves", *runs, "--out", str(out), "--json", str(summary)]) == 0
    assert out.stat().st_size > 10_000
    data = json.loads(summary.read_text())
    (group,) = data.values()
    assert len(group["runs"]) == 2 and set(group["levels"]) == {"ik_open_loop", "ik_feedback"}
    assert (Path(runs[0]) / "eval" / "baselines.json").is_file()  # evaluated once, kept
    curve = [
        {"timesteps": 10, "wall_s": 60.0, "success_rate": 0.2},
        {"timesteps": 20, "wall_s": 120.0, "success_rate": 0.9},
    ]
    assert first_reach(curve, 0.5) == (20, 2.0)
    assert first_reach(curve, 0.95) == (None, None)


def test_time_box_stops_training_and_keeps_the_run(tmp_path):
    from stable_baselines3 import SAC

    run = tmp_path / "run"
    assert main(_args(run, 100_000) + ["--set", "max_minutes=0.002"]) == 0  # 0.12 s
    status = json.loads((run / "status.json").read_text())
    assert status["status"] == "finished" and status["reason"] == "time box of 0.002 min"
    steps = SAC.load(run / "model.zip").num_timesteps
    assert 0 < steps < 100_000 and checkpoints(run)[-1][0] == steps


def test_only_the_newest_replay_buffers_are_kept(tmp_path):
    from ultra_spine_agents.training.callbacks import KEEP_REPLAY_BUFFERS

    run = tmp_path / "run"
    assert main(_args(run, 500)) == 0  # SAC, a checkpoint every 100 steps
    assert len(checkpoints(run)) >= 5  # every model zip stays
    buffers = sorted((run / "checkpoints").glob("model_replay_buffer_*_steps.pkl"))
    assert 1 <= len(buffers) <= KEEP_REPLAY_BUFFERS + 1  # + the final save's
    assert main(["--resume", str(run), "--total-timesteps", "600"]) == 0


def test_critic_only_names_must_be_entries_of_the_observation():
    with pytest.raises(ConfigError, match=r"critic_only.*\['gear_ratio_error'\].*observe_gear_ratio_error"):
        load_train_config(TRAIN_CONFIG_DIR / "ppo_bend.yaml", [("critic_only", ["gear_ratio_error"])])
    with pytest.raises(ConfigError, match=r"env_kwargs.observe_gear_ratio_error.*critic_only"):
        load_train_config(TRAIN_CONFIG_DIR / "ppo_bend_asym.yaml", [("critic_only", [])])  # the actor would see it
    cfg = load_train_config(TRAIN_CONFIG_DIR / "ppo_bend_asym.yaml")
    assert cfg.critic_only == ("gear_ratio_error",)
    assert cfg.to_file_dict()[cfg.env_id]["critic_only"] == ["gear_ratio_error"]  # YAML-safe


def test_an_angle_action_mode_refuses_a_cubic_action_curve():
    with pytest.raises(ConfigError, match="env_kwargs.action_curve"):
        load_train_config(TRAIN_CONFIG_DIR / "ppo_bend_feedback.yaml", [("env_kwargs.action_curve", "cubic")])
    cfg = load_train_config(TRAIN_CONFIG_DIR / "ppo_bend.yaml", [("env_kwargs.action_curve", "cubic")])
    assert cfg.env_kwargs["action_curve"] == "cubic"


def test_a_config_with_a_base_holds_only_what_differs():
    """ppo_bend_anneal names ppo_bend_worst as its base: the two differ in the three keys it sets."""
    import dataclasses

    worst = dataclasses.asdict(load_train_config("ppo_bend_worst"))
    anneal = dataclasses.asdict(load_train_config("ppo_bend_anneal"))
    assert {k for k in worst if worst[k] != anneal[k]} == {"n_timesteps", "lr_final", "max_minutes"}
    assert (anneal["n_timesteps"], anneal["lr_final"], anneal["max_minutes"]) == (3_800_000, 0.05, 45)
    assert "base" not in next(iter(read_train_config_data("ppo_bend_anneal").values()))


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_base_merges_mappings_and_replaces_other_values(tmp_path):
    _write(tmp_path / "parent.yaml", {"UltraSpine/Bend-v3": {"base": "ppo_bend_worst", "n_envs": 4}})
    child = _write(
        tmp_path / "child.yaml",
        {
            "UltraSpine/Bend-v3": {
                "base": "parent",  # beside the file before configs/train/
                "env_kwargs": {"reward": {"precision": 1.0}},
                "policy_kwargs": {"net_arch": [64]},
            }
        },
    )
    cfg = load_train_config(child, [("seed", 7)])
    assert cfg.env_kwargs["reward"] == {"precision_worst": 3.0, "precision": 1.0}  # merged
    assert cfg.env_kwargs["randomization"] == {"gear_ratio_error": 0.15}  # kept from ppo_bend_worst
    assert cfg.policy_kwargs["net_arch"] == [64]  # a list replaces
    assert (cfg.n_envs, cfg.n_timesteps, cfg.seed) == (4, 6_000_000, 7)


def test_a_bad_base_is_a_config_error_naming_it(tmp_path):
    def check(body: dict, words: str, env: str = "UltraSpine/Bend-v3") -> None:
        with pytest.raises(ConfigError, match=words) as err:
            load_train_config(_write(tmp_path / "bad.yaml", {env: body}))
        assert err.value.key == "base"

    check({"base": "no_such_config"}, r"base 'no_such_config': no such training config \(looked for .*ppo_bend_worst")
    check({"base": 3}, r"base 3: expected a training config's name or path")
    check(
        {"base": "ppo_bend_worst"}, r"'UltraSpine/Bend-v3', not of 'UltraSpine/BendTwist-v3'", "UltraSpine/BendTwist-v3"
    )
    _write(tmp_path / "list.yaml", {"UltraSpine/Bend-v3": [1, 2]})
    check({"base": "list"}, r"base 'list' \(.*list.yaml\) is not a training config")
    _write(tmp_path / "a.yaml", {"UltraSpine/Bend-v3": {"base": "b"}})
    _write(tmp_path / "b.yaml", {"UltraSpine/Bend-v3": {"base": "a"}})
    with pytest.raises(ConfigError, match=r"cycle \(a -> b -> a\)"):
        load_train_config(tmp_path / "a.yaml")


def test_a_sweep_of_a_config_with_a_base_trains_the_resolved_config():
    from ultra_spine_agents.training.sweep_spec import build_sweep_spec

    spec = build_sweep_spec("ppo_bend_anneal", grid=["hyperparams.gamma=0.99"], cpus_per_trial=1, max_failures=0)
    cfg = spec.train_config(spec.grid_points()[0], 0)
    assert (cfg.n_timesteps, cfg.lr_final, cfg.env_kwargs["reward"]) == (3_800_000, 0.05, {"precision_worst": 3.0})


def test_a_base_path_is_relative_to_the_config_not_to_the_working_directory(tmp_path, monkeypatch):
    (tmp_path / "other").mkdir()
    (tmp_path / "sub").mkdir()
    _write(tmp_path / "other" / "parent.yaml", {"UltraSpine/Bend-v3": {"base": "ppo_bend_worst", "n_envs": 4}})
    child = _write(tmp_path / "sub" / "child.yaml", {"UltraSpine/Bend-v3": {"base": "../other/parent.yaml"}})
    monkeypatch.chdir(tmp_path / "sub")
    assert load_train_config(child).n_envs == 4
    wrong = _write(tmp_path / "sub" / "wrong.yaml", {"UltraSpine/Bend-v3": {"base": "other/parent.yaml"}})
    monkeypatch.chdir(tmp_path)  # other/parent.yaml exists from here, but not beside wrong.yaml
    with pytest.raises(ConfigError, match=r"no such training config \(looked for .*sub/other/parent.yaml"):
        load_train_config(wrong)


def test_an_error_in_a_base_names_the_chain_of_configs(tmp_path):
    _write(tmp_path / "typo.yaml", {"UltraSpine/Bend-v3": {"base": "ppo_bend_worst", "n_envz": 3}})
    child = _write(tmp_path / "child.yaml", {"UltraSpine/Bend-v3": {"base": "typo"}})
    chain = r"child.yaml \(base: typo.yaml -> ppo_bend_worst.yaml -> ppo_bend.yaml\).*n_envz"
    with pytest.raises(ConfigError, match=chain):
        load_train_config(child)


def test_the_shipped_bend_is_what_its_documented_command_trains():
    """`python train.py --config ppo_bend_distill --seed 1 --set max_minutes=20` retrains the shipped `bend`
    (the README): its config.yml is that config, resolved."""
    from ultra_spine_agents.runs import PRETRAINED_DIR
    from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, train_config_from_data

    shipped = train_config_from_data(yaml.safe_load((PRETRAINED_DIR / "bend" / "config.yml").read_text()))
    assert shipped == load_train_config(TRAIN_CONFIG_DIR / "ppo_bend_distill.yaml", [("max_minutes", 20)], seed=1)
