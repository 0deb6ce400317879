"""The live view and the frames: render_mode="human" opens MuJoCo's viewer on a (virtual) display and says what
to do where there is none; rgb_array frames the spine with its target's ghost, in the vector env too."""

import os
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import scaled_timeout

import ultra_spine_env  # noqa: F401
from ultra_spine_env.errors import DisplayError

HUMAN = """
import gymnasium as gym, numpy as np, ultra_spine_env
env = gym.make("UltraSpine/Bend-v3", render_mode="human")
env.reset(seed=0, options={"target": (0.1, -0.05)})
for _ in range(5):
    env.step(np.zeros(4, np.float32))
viewer = env.unwrapped._viewer
print("running", viewer is not None and viewer.is_running(), "ghost geoms", viewer.user_scn.ngeom)
env.close()
print("closed", env.unwrapped._viewer is None)
"""


@pytest.fixture
def virtual_display():
    """A display of Xvfb (":<n>", its number chosen by Xvfb); the test is skipped where Xvfb is not installed
    (.ci/run installs it)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    read, write = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    try:
        with os.fdopen(read) as fh:
            number = fh.readline().strip()  # written once the server accepts clients
        assert number.isdigit(), "Xvfb did not report its display"
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=scaled_timeout(60))


def test_human_render_opens_the_viewer_on_a_virtual_display(virtual_display):
    env = {**os.environ, "DISPLAY": virtual_display}
    proc = subprocess.run(
        [sys.executable, "-c", HUMAN], env=env, capture_output=True, text=True, timeout=scaled_timeout(300)
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    running, closed = proc.stdout.strip().splitlines()
    assert running.startswith("running True") and int(running.split()[-1]) > 0  # the target's ghost is drawn
    assert closed == "closed True"


def test_human_render_without_a_display_is_one_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("UltraSpine/Bend-v3", render_mode="human")
    with pytest.raises(DisplayError, match="needs a display.*xvfb-run.*rgb_array"):
        env.reset(seed=0)
    env.close()


def test_rgb_array_frames_the_spine_and_its_target(monkeypatch):
    import ultra_spine_env.env

    env = gym.make("UltraSpine/Bend-v3", render_mode="rgb_array")
    env.reset(seed=0, options={"target": (0.1, -0.05)})
    frame = env.render()
    monkeypatch.setattr(ultra_spine_env.env, "add_target_ghost", lambda *args: None)
    without_ghost = env.render()
    env.close()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    changed = (np.abs(frame.astype(int) - without_ghost).sum(axis=-1) > 30).sum()
    assert changed > 0.01 * frame.shape[0] * frame.shape[1]  # the target's ghost is in the picture
    assert without_ghost.std() > 5  # and the spine: not a blank image


def test_the_vector_env_renders_rgb_array_and_has_a_render_fps():
    envs = gym.make_vec(
        "UltraSpine/Bend-v3", num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array"
    )
    envs.reset(seed=0)
    frames = envs.render()
    assert envs.metadata["render_fps"] == 50
    assert len(frames) == 2 and frames[0].shape == (480, 640, 3)
    envs.close()


def test_ultra_spine_render_writes_the_picture(tmp_path):
    from ultra_spine_agents.cli.main import main

    out = tmp_path / "spine.png"
    assert main(["render", "--target", "0.12,0.08", "--step", "3", "--out", str(out)]) == 0
    import matplotlib.pyplot as plt

    image = plt.imread(out)
    assert image.shape[:2] == (480, 640)
    with pytest.raises(SystemExit) as exit_:
        main(["render", "--target", "0.3,0", "--step", "1", "--out", str(out)])  # outside the workspace
    assert exit_.value.code == 2
