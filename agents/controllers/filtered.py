"""`IKFiltered` (``ik_filtered``): `ik_feedback` as strong as a lab's robot lets it be.

On the robot as a lab meets it (`faults="lab"`: an actuation delay of up to 40 ms, a motion-capture system's
noise, latency and rate, eyelet friction) `ik_feedback` loses most of its episodes to the delay, not to the
gear ratios: it drives each spindle dead-beat to its command (the speed that arrives within one 20 ms step),
which a delay of one or two steps turns into a limit cycle of the spindles around the command, and the
spine sways with it. `IKFiltered` adds what a controller engineer would:

- **A delay predictor** (a Smith predictor on the spindles). The controller knows the commands it gave; with
  the actuation delay D [timesteps] it knows which of them have not yet turned the spindles, and drives from
  the angles the spindles will have once they have (`SpindlePredictor`). D is given (`delay` [s], e.g. an
  identified robot's hardware file) or estimated online: of the delays the bound admits, the one whose
  predicted spindle increments fit the measured ones best over the episode so far (least squares against the
  encoders; the first move's start and stop tell them apart within a few steps).
- **A tip-pose estimator**: the measured tip error is low-pass filtered (`filter_s` [s], the corner of a
  first-order filter, tuned against the preset's pose noise) before it is integrated; and the sway damping,
  which acts on the measured velocity the sensors give late and noisy, is kept or dropped by the tuning
  (`sway_damping` [s]).
- **A softer spindle loop**: `spindle_gain` (in (0, 1]) of the predicted gap is driven per step (1: dead-beat
  on the prediction).

The gains were tuned for the preset on held-out seeds by a grid (docs/faults.md says how, and what it found).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ultra_spine_env.design import SpineDesign
from ultra_spine_env.observation import ObservationStructure

from .baselines import IKFeedback, ModelSource

#: Largest actuation delay the online estimate considers [s] (the env config's bound on the drawn delay).
DELAY_BOUND = 0.15


class SpindlePredictor:
    """One episode's spindle predictor: the commanded speed shares of the last periods and the fit of each
    candidate delay [timesteps] to the measured spindle increments.

    Args:
        n_spindles: spindles of the spine.
        n_substeps: MuJoCo timesteps per control period.
        max_step: the spindles' travel per period at full speed [rad].
        delay: the known delay [timesteps], or None to estimate it among 0..`bound`.
        bound: the largest delay considered [timesteps].
    """

    def __init__(self, n_spindles: int, n_substeps: int, max_step: float, delay: int | None, bound: int):
        self.n = n_substeps
        self.max_step = max_step
        self.known = delay
        self.candidates = np.arange(bound + 1) if delay is None else np.array([delay])
        depth = int(self.candidates.max()) // n_substeps + 2
        self.shares = np.zeros((depth, n_spindles))  # newest first: the share commanded `i` periods ago
        self.sse = np.zeros(len(self.candidates))
        self.last_phi: np.ndarray | None = None
        # weights[c, i]: the share of period i ago's command in the last period's motion, for candidate c; and
        # pending[c, i]: the share of it still to come after the last period.
        self.weights, self.pending = self._tables()

    def _tables(self) -> tuple[np.ndarray, np.ndarray]:
        depth = self.shares.shape[0]
        weights = np.zeros((len(self.candidates), depth))
        pending = np.zeros((len(self.candidates), depth))
        n = self.n
        for c, D in enumerate(self.candidates):
            for i in range(depth):
                # The command of i periods ago governs timesteps [n (1 - i) - n + D, ...) relative to the last
                # period's start, i.e. [D - n i, D - n i + n); the last period is [0, n).
                start = int(D) - n * i
                weights[c, i] = max(0, min(start + n, n) - max(start, 0)) / n
                pending[c, i] = max(0, start + n - max(start, n)) / n
        return weights, pending

    @property
    def delay(self) -> int:
        """The delay the predictor works with [timesteps]: the known one, or the best fit so far."""
        return int(self.candidates[int(np.argmin(self.sse))])

    def observe(self, phi: np.ndarray) -> None:
        """Take the measured spindle angles `phi` [rad] after a period: score every candidate delay."""
        if self.last_phi is not None and self.known is None:
            moved = phi - self.last_phi
            predicted = self.max_step * (self.weights @ self.shares)  # (candidates, n_spindles)
            self.sse += np.sum((predicted - moved[None, :]) ** 2, axis=1)
        self.last_phi = phi.copy()

    def predicted(self, phi: np.ndarray) -> np.ndarray:
        """Where the spindles [rad] will be once the commands already given have acted (from the measured `phi`)."""
        c = int(np.argmin(self.sse))
        return phi + self.max_step * (self.pending[c] @ self.shares)

    def command(self, share: np.ndarray) -> None:
        """Record the speed share in [-1, 1] commanded for the next period."""
        self.shares[1:] = self.shares[:-1]
        self.shares[0] = share


class IKFiltered(IKFeedback):
    """`ik_feedback` with a delay predictor, a filtered tip error and a softer spindle loop (module docstring).

    Args (beyond `IKFeedback`'s):
        delay: the actuation delay [s] if known; None estimates it online within `delay_bound` [s].
        spindle_gain: the share in (0, 1] of the predicted gap to the command driven per period.
    """

    name = "ik_filtered"

    def __init__(
        self,
        design: SpineDesign,
        structure: ObservationStructure,
        control_dt: float,
        gain: float = 1.5,
        filter_s: float = 0.3,
        sway_damping: float = 0.0,
        spindle_gain: float = 1.0,
        delay: float | None = None,
        delay_bound: float = DELAY_BOUND,
        action_curve: str = "linear",
        **feedback: Any,
    ):
        super().__init__(
            design,
            structure,
            control_dt,
            gain=gain,
            filter_s=filter_s,
            sway_damping=sway_damping,
            action_curve=action_curve,
            **feedback,
        )
        if not 0.0 < spindle_gain <= 1.0:
            raise ValueError(f"spindle_gain must be in (0, 1], got {spindle_gain}")
        if delay is not None and not 0.0 <= delay <= delay_bound:
            raise ValueError(f"delay must be in [0, {delay_bound}] s, got {delay}")
        h = design.timestep
        self.n_substeps = max(1, int(round(control_dt / h)))
        self.spindle_gain = spindle_gain
        self.known_delay = None if delay is None else int(round(delay / h))
        self.delay_bound = int(round(delay_bound / h))
        self._predictors: dict[int, SpindlePredictor] = {}

    @classmethod
    def from_env(cls, env, model: ModelSource = None, **kwargs: Any) -> IKFiltered:
        """`IKFeedback.from_env`; on a hardware `model` (a calibrated design) its actuation delay is known."""
        controller = super().from_env(env, model, **kwargs)
        spec = getattr(controller.design, "hardware", None)
        if spec is not None and "delay" not in kwargs:
            controller.known_delay = int(round(float(spec.delay) / controller.design.timestep))
        return controller

    def reset(self) -> None:
        super().reset()
        self._predictors.clear()

    def forget(self, index: int) -> None:
        super().forget(index)
        self._predictors.pop(index, None)

    def act(self, obs: np.ndarray, index: int, extra: np.ndarray | None = None) -> np.ndarray:
        """Speed shares toward `command` (+ `extra` [rad], a learned residual's offset) from the predicted angles."""
        phi = obs[self.layout.spindles]
        p = self._predictors.get(index)
        if p is None:
            p = self._predictors[index] = SpindlePredictor(
                len(phi), self.n_substeps, self.max_step, self.known_delay, self.delay_bound
            )
        p.observe(phi)
        ahead = p.predicted(phi)
        share = np.clip(self.spindle_gain * (self.command(obs, index, extra) - ahead) / self.max_step, -1, 1)
        p.command(share)
        return (np.cbrt(share) if self.action_curve == "cubic" else share).astype(np.float32)
