import os
import signal
import subprocess

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from ultra_spine_env.config import load_spine_config  # noqa: E402


@pytest.fixture(scope="session")
def paper_cfg():
    return load_spine_config("paper")


@pytest.fixture
def interruptible_popen():
    """`subprocess.Popen` whose child takes SIGINT at its default: a suite started in the background (`cmd &`
    in a script) ignores SIGINT, its children inherit that, and Python then raises no KeyboardInterrupt."""

    def popen(cmd: list[str], **kwargs) -> subprocess.Popen:
        return subprocess.Popen(cmd, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kwargs)

    return popen
