"""The env's observation entries, in order, each with the value a step writes (docs: `UltraSpineEnv`).

`observation_entries` lists them for an env config: the vertebrae, the spindle angles, the task's entries
(`PoseTask.observation_entries`), then the optional ones behind their `observe_<name>` switches. Each value is a
pure function of the step's `StepQuantities` (`ultra_spine_env.quantities`) over arrays of the step's namespace;
an entry that remembers (the history) carries its state through the step's memory (`observation.Carry`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .arrays import NUMPY
from .design import SpineDesign
from .env_config import EnvConfig
from .observation import Carry, Entry

VERTEBRA = (
    "vertebra {i}: centroid [0:3], quaternion w x y z with w >= 0 [3:7], linear velocity [7:10], angular velocity in "
    "its own frame [10:13]"
)
SCALED_ERRORS = (
    "tanh(tip rotation error / success_orientation), tanh(tip position error / success_position): the "
    "errors near the target at a scale an observation normaliser keeps (the raw errors' spread is that of "
    "the whole move)"
)
LAST_ACTION = (
    "the last step's action, clipped to [-1, 1] (zeros after a reset): the commands a policy gave, so that it "
    "can tell its own swinging from the spine's"
)
GEAR_RATIO_ERROR = (
    "the episode's relative gear ratio error of each wound drum, G_hw / G - 1 over the coupling matrix's nonzero "
    "entries in row order (privileged: for a critic in training; hardware has no sensor for it)"
)


HISTORY = (
    "the last {k} control steps, newest first, {w} entries each: spindle angles [rad] ({s}), the tip errors "
    "(rotation vector [rad], position [m]), the same through tanh in success-threshold units [-] (as "
    "tip_error_scaled) and the action taken from there [-] ({s}); before the episode's first step, its reset "
    "state with zero actions"
)


def gear_ratio_error_of(G_hw: np.ndarray, G: np.ndarray) -> np.ndarray:
    """The relative gear ratio error [-] of each wound drum: G_hw / G - 1 at the nonzero entries of the nominal
    coupling matrix `G` (n_cables, n_spindles), in row order; `G_hw` may have leading batch axes."""
    wound = G != 0
    return G_hw[..., wound] / G[wound] - 1.0


def _vertebrae(q: Any) -> Any:
    v = q.vertebrae
    return v.reshape(v.shape[0], v.shape[1] * v.shape[2])


def observation_entries(design: SpineDesign, config: EnvConfig, task: Any, xp: Any = NUMPY) -> list[Entry]:
    """The observation's entries, in order, each with the `value` a step writes (docs: `UltraSpineEnv`), over
    arrays of the namespace `xp` (`ultra_spine_env.arrays`)."""
    n_moving, s = design.spine_cfg.n_vertebrae - 1, design.n_spindles
    entries = [  # one write for the vertebrae's block
        Entry(
            f"vertebra_{k + 1}",
            13,
            "m, -, m/s, rad/s",
            VERTEBRA.format(i=k + 1),
            None if k else _vertebrae,
            span=n_moving if k == 0 else 1,
        )
        for k in range(n_moving)
    ]
    entries.append(Entry("spindle_angles", s, "rad", "spindle angles, layout order", lambda q: q.spindle_angles))
    entries += task.observation_entries()
    if config.observe_scaled_errors:
        scales = xp.asarray(task.error_scales)  # on the step's device
        entries.append(Entry("tip_error_scaled", 6, "-", SCALED_ERRORS, lambda q: xp.tanh(q.tip_errors / scales)))
    if config.observe_last_action:
        entries.append(Entry("last_action", s, "-", LAST_ACTION, lambda q: q.action))
    if config.observe_gear_ratio_error:
        G = design.actuation.G
        G_x = xp.asarray(G)
        entries.append(
            Entry(
                "gear_ratio_error",
                int(np.count_nonzero(G)),
                "-",
                GEAR_RATIO_ERROR,
                lambda q: gear_ratio_error_of(q.hardware_G, G_x),
                per_episode=True,
            )
        )
    if config.observe_history:
        k, width = config.observe_history, s + 12 + s
        entries.append(
            Entry(
                "history",
                k * width,
                "rad, rad, m, -, -",
                HISTORY.format(k=k, w=width, s=s),
                _history,
                carry=history_carry(k, s, task.error_scales, xp),
            )
        )
    if config.observe_tensions:
        entries.append(
            Entry("cable_tensions", len(design.cable_names), "N", "cable tensions, tendon order", lambda q: q.tensions)
        )
    return entries


def history_carry(n_steps: int, n_spindles: int, error_scales: np.ndarray, xp: Any = NUMPY) -> Carry:
    """The memory of the `history` entry: per spine (K + 1, w) with w = n_spindles + 12 + n_spindles: row 0 the
    state now (spindle angles [rad], tip errors [rad, m], tanh-scaled tip errors [-]; its action part unused),
    rows 1..K the state K ... 1 steps ago with the action taken from it [-], newest first. After a reset every
    row is the reset state with a zero action; after a step the rows shift by one and the newest is the state
    before the step with the step's action."""
    s, K = n_spindles, n_steps
    scales = xp.asarray(error_scales)

    def state(q) -> Any:
        e = q.tip_errors
        return xp.concatenate([q.spindle_angles, e, xp.tanh(e / scales), xp.zeros((q.n, s))], axis=1)

    def start(q) -> Any:
        now = state(q)
        return xp.concatenate([now[:, None]] * (K + 1), axis=1)

    def advance(q, before) -> Any:
        newest = xp.concatenate([before[:, 0, : s + 12], q.action], axis=1)
        return xp.concatenate([state(q)[:, None], newest[:, None], before[:, 1:K]], axis=1)

    return Carry(start, advance)


def _history(q) -> Any:
    h = q.carried["history"]
    return q.xp.reshape(h[:, 1:], (h.shape[0], -1))
