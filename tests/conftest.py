import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from ultra_spine_env.config import load_spine_config  # noqa: E402


@pytest.fixture(scope="session")
def paper_cfg():
    return load_spine_config("paper")
