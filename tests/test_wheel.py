"""The package as users get it: a wheel installed (not editable) in a fresh venv, used from another folder."""

import json
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from conftest import scaled_timeout

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python, ultra-spine) of a fresh venv holding the wheel; its dependencies come from this interpreter's
    site-packages (a .pth line: nothing is downloaded, and this checkout is not on its path)."""
    root = tmp_path_factory.mktemp("wheel")
    dist = root / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation", "-q", "-w", str(dist)],
        check=True,
        capture_output=True,
        timeout=scaled_timeout(300),
    )
    (wheel,) = dist.glob("ultra_spine_env-*.whl")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=scaled_timeout(120))
    python = venv / "bin" / "python"
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    (Path(site) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
        check=True,
        capture_output=True,
        timeout=scaled_timeout(300),
    )
    return python, venv / "bin" / "ultra-spine", wheel


def test_wheel_holds_the_configs_and_the_shipped_policies(installed):
    _, _, wheel = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for kind, name in (("spine", "paper"), ("actuation", "columns"), ("env", "bend"), ("env", "bend_twist")):
        assert f"ultra_spine_env/configs/{kind}/{name}.yaml" in names
    for policy in ("bend", "bend_twist"):
        for f in ("model.zip", "vecnormalize.pkl", "config.yml"):
            assert f"ultra_spine_agents/pretrained/{policy}/{f}" in names
    for init in [*REPO.glob("ultra_spine_env/**/__init__.py"), *REPO.glob("agents/**/__init__.py")]:
        folder = init.parent.relative_to(REPO).as_posix()  # agents/ is installed as ultra_spine_agents/
        package = "ultra_spine_agents" + folder.removeprefix("agents") if folder.split("/")[0] == "agents" else folder
        assert f"{package}/__init__.py" in names, f"{folder}/ is missing from pyproject.toml's packages"


def test_installed_wheel_makes_both_ids_and_evaluates_a_shipped_policy_from_another_folder(installed, tmp_path):
    python, cli, _ = installed
    code = (
        "import gymnasium as gym, ultra_spine_env, sys\n"
        "assert 'site-packages' in ultra_spine_env.__file__, ultra_spine_env.__file__\n"
        "for env_id in ('UltraSpine/Bend-v3', 'UltraSpine/BendTwist-v3'):\n"
        "    env = gym.make(env_id)\n"
        "    obs, _ = env.reset(seed=0)\n"
        "    env.step(env.action_space.sample())\n"
        "print('ok')\n"
    )
    proc = subprocess.run(
        [str(python), "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=scaled_timeout(300)
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
    out = tmp_path / "eval.json"
    proc = subprocess.run(
        [str(cli), "evaluate", "--policy", "bend", "--controller", "ik_open_loop", "--episodes", "1"]
        + ["--no-progress", "--json", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=scaled_timeout(300),
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert set(report["controllers"]) == {"bend", "ik_open_loop"}
    assert report["controllers"]["bend"]["source"] == "ultra_spine_agents/pretrained/bend/model.zip"  # not a local path


def test_installed_wheel_trains_a_shipped_config_found_by_name(installed, tmp_path):
    python, cli, wheel = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = sorted(p.name for p in (REPO / "configs" / "train").glob("*.yaml"))
    assert shipped and all(f"ultra_spine_agents/configs/train/{n}" in names for n in shipped)
    code = (
        "from ultra_spine_agents.training.config import TRAIN_CONFIG_DIR, load_train_config\n"
        "assert 'site-packages' in str(TRAIN_CONFIG_DIR), TRAIN_CONFIG_DIR\n"
        "print(load_train_config('ppo_bend_anneal').n_timesteps)\n"  # a config with a base, by name
    )
    proc = subprocess.run([str(python), "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and int(proc.stdout) > 0, proc.stderr
    run = tmp_path / "run"
    fast = ["--set", "policy_kwargs.net_arch=[16,16]", "--set", "n_envs=1", "--set", "vec_env=dummy",
            "--set", "hyperparams.learning_starts=20", "--set", "final_eval_episodes=0", "--set", "eval_freq=1000",
            "--set", "checkpoint_freq=1000"]  # fmt: skip
    proc = subprocess.run(
        [str(cli), "train", "--config", "sac_bend", "--total-timesteps", "40", "--run-dir", str(run), *fast],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.splitlines()[0] == f"run folder: {run}" and (run / "model.zip").is_file()
    proc = subprocess.run(
        [str(cli), "train", "--config", "sac_bnd"], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2 and "did you mean 'sac_bend'?" in proc.stderr
