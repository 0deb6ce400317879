"""The fault map's episodes (`ultra-spine faults`): a runner that keeps the envs and controllers of the
conditions it last met, the worker processes' entry points (the map's local pool, spawned), and one condition's
episodes of every controller as a Ray task's body (`condition_task`).

`ultra_spine_agents.evaluation.faults.FaultMap` schedules them; `condition_task` is re-exported there.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .episodes import EpisodeResult, run_episode
from .paired import ControllerSpec, make_env


class _Runner:
    """Runs episodes of the map's controllers, keeping the envs of the last two conditions it met (a worker meets
    them in the map's order) and their controllers."""

    def __init__(self, env_id: str, specs: Sequence[ControllerSpec]):
        self.env_id, self.specs = env_id, tuple(specs)
        self.envs: dict[str, Any] = {}
        self.controllers: dict[tuple[str, int], Any] = {}

    def episode(self, digest: str, env_kwargs: Mapping[str, Any], index: int, seed: int) -> EpisodeResult:
        env = self.envs.get(digest)
        if env is None:
            while len(self.envs) >= 2:
                old = next(iter(self.envs))
                self.envs.pop(old).close()
                self.controllers = {k: v for k, v in self.controllers.items() if k[0] != old}
            env = self.envs[digest] = make_env(self.env_id, dict(env_kwargs))
        key = (digest, index)
        if key not in self.controllers:
            self.controllers[key] = self.specs[index].build(env)
        return run_episode(env, self.controllers[key], seed)

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
        self.envs.clear()
        self.controllers.clear()


_WORKER: dict[str, _Runner] = {}


def _worker_init(env_id: str, specs: tuple[ControllerSpec, ...]) -> None:
    """A worker process: one core (torch's threads), Ctrl-C left to the main process (which stops the pool)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if any(s.kind == "policy" for s in specs):
        import torch

        torch.set_num_threads(1)
    _WORKER["runner"] = _Runner(env_id, specs)


def _worker_episode(digest: str, env_kwargs: dict, index: int, seed: int) -> EpisodeResult:
    return _WORKER["runner"].episode(digest, env_kwargs, index, seed)


def condition_task(
    env_id: str, env_kwargs: Mapping[str, Any], specs: Sequence[ControllerSpec], episodes: int, seed: int
) -> dict[str, list[EpisodeResult]]:
    """One condition's episodes of every controller of `specs`, in this process (a Ray task's body).

    Returns:
        {label: results in seed order}.
    """
    if any(s.kind == "policy" for s in specs):
        import torch

        torch.set_num_threads(1)
    runner = _Runner(env_id, specs)
    try:
        return {
            s.label: [runner.episode("", env_kwargs, i, seed + k) for k in range(episodes)] for i, s in enumerate(specs)
        }
    finally:
        runner.close()
