"""What a controller on the robot measures, and how well: a sensor model in physical units.

Each observed quantity has the sensor that would measure it (the env config's `sensors`):

- `pose`: each moving vertebra's pose from motion capture (or IMUs): its centroid with a noise of
  `position_std` [m] per coordinate and its orientation turned by a small random rotation of `orientation_std`
  [rad] per axis; a sample is `latency` [s] old when it arrives and samples come `rate` times a second (none:
  one at every control step).
- `velocity`: the vertebrae's velocities as the controller has them: the simulator's (`exact`), or estimated
  (`poses`) from the measured poses by finite differences between the samples the controller receives,
  low-passed at `cutoff` [Hz] (a first-order filter), as an estimator on the robot would.
- `spindles`: the spindle angles from their encoders (behind the 157:1 gearbox): noise `std` [rad], `latency`,
  `rate`.

The controller's view of a step (the observation, and everything computed from it: the tip's errors against the
target, the scaled errors, the spindle correction and its integral, the history) is built from these
measurements; the true state stays in `info` and decides success, and the reward is built on the true state (a
privileged signal: it is for training; no sensor measures it).

Timing: the plant is read at each control step, so a sample's true value at its instant (a multiple of
1 / rate, `latency` before the step) is interpolated between the control steps around it (linearly; the
orientations normalised), from a buffer of the last control steps' states. Its noise is drawn once per sample,
from the spine's own generator (the reset seed's), so a seed gives the same measurements on every face; a sample
seen again (a rate below the control rate) keeps its noise. Before the episode's first sample the spine was at
rest at its start state, which is what the controller sees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import spec


@dataclass(frozen=True)
class PoseSensor:
    """Motion capture (or IMUs) of each moving vertebra's pose (module docstring)."""

    position_std: float = spec("std of the noise of each centroid coordinate [m]", lo=0.0, hi=0.1, default=0.0)
    orientation_std: float = spec(
        "std of each axis of the small random rotation of a measured orientation [rad]", lo=0.0, hi=1.0, default=0.0
    )
    latency: float = spec("age of a sample when it arrives [s]", lo=0.0, hi=1.0, default=0.0)
    rate: float | None = spec(
        "samples per second [Hz] (none: one at every control step)", lo=0.0, lo_open=True, hi=1e5, default=None
    )


@dataclass(frozen=True)
class VelocityEstimate:
    """How the controller has the vertebrae's velocities (module docstring)."""

    estimator: str = spec(
        "exact (the simulator's) or poses (finite differences of the measured poses, low-passed)",
        choices=("exact", "poses"),
        default="exact",
    )
    cutoff: float = spec(
        "cutoff frequency of the `poses` estimator's first-order low-pass filter [Hz]",
        lo=0.0,
        lo_open=True,
        hi=1e4,
        default=10.0,
    )


@dataclass(frozen=True)
class EncoderSensor:
    """The spindles' encoders (module docstring)."""

    std: float = spec("std of the noise of each spindle angle [rad]", lo=0.0, hi=1.0, default=0.0)
    latency: float = spec("age of a sample when it arrives [s]", lo=0.0, hi=1.0, default=0.0)
    rate: float | None = spec(
        "samples per second [Hz] (none: one at every control step)", lo=0.0, lo_open=True, hi=1e5, default=None
    )


@dataclass(frozen=True)
class Sensors:
    """The sensors of the observed quantities (module docstring); the defaults measure the true state exactly."""

    pose: PoseSensor = spec("motion capture of the vertebrae's poses", default=PoseSensor())
    velocity: VelocityEstimate = spec("the vertebrae's velocities", default=VelocityEstimate())
    spindles: EncoderSensor = spec("the spindles' encoders", default=EncoderSensor())

    @property
    def exact(self) -> bool:
        """True when every quantity is measured exactly, at once (the observation is the true state)."""
        return self == Sensors()


def _sample_time(t: np.ndarray, latency: float, rate: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The instant [s] of the newest sample that has arrived at times `t` [s] (n,), never before 0, and its index
    (a sample's identity: a new index draws new noise)."""
    if rate is None:
        tau = np.maximum(t - latency, 0.0)
        return tau, np.round(tau * 1e9).astype(np.int64)  # continuous: every control step a new sample
    index = np.maximum(np.floor((t - latency) * rate + 1e-9), 0.0)
    return index / rate, index.astype(np.int64)


class SensorModel:
    """The sensors of N spines: their memory, carried from step to step (`start`, `measure`), and a step's
    measurements (module docstring).

    Args:
        sensors: the env config's `sensors`.
        control_dt: the control period [s].
        n_moving, n_spindles: the spine's.

    The memory (per spine, arrays with a leading axis N, a dict of arrays): the buffer of the
    last control steps' vertebra poses (qpos) and spindle angles, each sensor's newest sample's index and its
    noise, and the velocity estimator's last measured pose, its instant and the filtered estimate.
    """

    def __init__(self, sensors: Sensors, control_dt: float, n_moving: int, n_spindles: int):
        self.sensors, self.dt = sensors, control_dt
        pose, enc = sensors.pose, sensors.spindles
        oldest = max(pose.latency + (1.0 / pose.rate if pose.rate else 0.0),
                     enc.latency + (1.0 / enc.rate if enc.rate else 0.0))  # fmt: skip
        self.slots = int(math.ceil(oldest / control_dt)) + 2  # control steps the buffer holds
        self.n_moving, self.n_spindles = n_moving, n_spindles
        self.estimate = sensors.velocity.estimator == "poses"

    # --- the memory ---
    def start(self, q) -> dict[str, np.ndarray]:
        """The memory after a reset of the spines of `q` (at rest at their start state)."""
        n, M = q.n, self.slots
        return {
            "qpos": np.repeat(q.qpos[:, None], M, axis=1),  # (n, M, n-1, 7), slot = steps % M
            "phi": np.repeat(q.spindle_angles[:, None], M, axis=1),
            "pose_index": np.full(n, -1, np.int64),
            "pose_noise": np.zeros((n, self.n_moving, 6)),
            "spindle_index": np.full(n, -1, np.int64),
            "spindle_noise": np.zeros((n, self.n_spindles)),
            "last_pose": q.qpos.copy(),  # the velocity estimator's last measured pose and its instant
            "last_time": np.zeros(n),
            "velocity": np.zeros((n, self.n_moving, 6)),
        }

    # --- a step's measurements ---
    def measure(
        self, q, before: dict[str, np.ndarray], rngs: Sequence[np.random.Generator], skip: np.ndarray | None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(the measured quantities of the spines of `q` (qpos, qvel, spindle_angles), the memory after the step),
        from the memory before it (`start`'s after a reset: `q.steps` 0). The noise of a new sample is drawn from
        its spine's generator in `rngs` (not for the spines of the mask `skip`: diverged, or about to be reset)."""
        steps = np.asarray(q.steps)
        n, M = q.n, self.slots
        rows = np.arange(n)
        after = dict(before)
        slot = steps % M
        after["qpos"] = before["qpos"].copy()
        after["qpos"][rows, slot] = q.qpos
        after["phi"] = before["phi"].copy()
        after["phi"][rows, slot] = q.spindle_angles
        t = steps * self.dt
        pose, enc = self.sensors.pose, self.sensors.spindles
        qpos = self._interpolated(after["qpos"], steps, t, pose.latency, pose.rate, quaternions=True)
        phi = self._interpolated(after["phi"], steps, t, enc.latency, enc.rate)
        tau, index = _sample_time(t, pose.latency, pose.rate)
        noise = self._noise(before["pose_noise"], before["pose_index"], index, rngs, skip, (self.n_moving, 6))
        after["pose_index"], after["pose_noise"] = index, noise
        qpos = _perturbed(qpos, noise[..., :3] * pose.position_std, noise[..., 3:] * pose.orientation_std)
        _, s_index = _sample_time(t, enc.latency, enc.rate)
        s_noise = self._noise(before["spindle_noise"], before["spindle_index"], s_index, rngs, skip,
                              (self.n_spindles,))  # fmt: skip
        after["spindle_index"], after["spindle_noise"] = s_index, s_noise
        measured = {"qpos": qpos, "spindle_angles": phi + enc.std * s_noise, "qvel": q.qvel}
        if self.estimate:
            measured["qvel"] = self._velocity(qpos, tau, before, after)
        return measured, after

    def _interpolated(self, buffer, steps, t, latency, rate, quaternions=False) -> np.ndarray:
        """The buffered quantity (n, M, ...) at each spine's newest sample's instant, linearly between the control
        steps around it (quaternions renormalised, on the nearer one's side)."""
        tau, _ = _sample_time(t, latency, rate)
        back = (t - tau) / self.dt  # control periods back from now
        j = np.minimum(np.floor(back + 1e-9).astype(np.int64), steps)  # the step at or after the instant
        frac = np.where(j < steps, back - j, 0.0)  # toward the step before it
        M = buffer.shape[1]
        rows = np.arange(len(steps))
        late, early = buffer[rows, (steps - j) % M], buffer[rows, (steps - np.minimum(j + 1, steps)) % M]
        w = frac.reshape(-1, *([1] * (late.ndim - 1)))
        if not quaternions:
            return late + w * (early - late)
        out = late + w * (early - late)
        qa, qb = late[..., 3:], early[..., 3:]
        sign = np.where(np.sum(qa * qb, -1, keepdims=True) < 0.0, -1.0, 1.0)  # the shorter way round
        quat = qa + w * (sign * qb - qa)
        out[..., 3:] = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
        return out

    @staticmethod
    def _noise(noise, index, new_index, rngs, skip, shape) -> np.ndarray:
        """Standard normal noise (n, *shape) of each spine's newest sample: drawn from its generator where the sample
        is new, kept where it was seen before."""
        out = noise.copy()
        fresh = np.flatnonzero(new_index != index)
        for i in fresh:
            if skip is None or not skip[i]:
                out[i] = rngs[i].standard_normal(shape)
        return out

    def _velocity(self, qpos, tau, before, after) -> np.ndarray:
        """The velocity estimate (n, n-1, 6): finite differences of the measured poses (linear [m/s], angular in
        each vertebra's frame [rad/s], as MuJoCo's free joints) between the newest sample and the last one the
        estimator took, low-passed at `cutoff`; held while no new sample has come."""
        last, last_t, est = before["last_pose"], before["last_time"], before["velocity"]
        span = tau - last_t
        new = span > 1e-12
        wide = np.where(new, span, 1.0)[:, None, None]
        linear = (qpos[..., :3] - last[..., :3]) / wide
        rel = _quat_multiply(_conjugate(last[..., 3:]), qpos[..., 3:])  # from the last orientation, body frame
        angular = _quat_log(rel) / wide
        raw = np.concatenate([linear, angular], axis=-1)
        alpha = np.where(new, 1.0 - np.exp(-2.0 * np.pi * self.sensors.velocity.cutoff * span), 0.0)[:, None, None]
        velocity = est + alpha * (raw - est)
        keep = new[:, None, None]
        after["last_pose"] = np.where(keep, qpos, last)
        after["last_time"] = np.where(new, tau, last_t)
        after["velocity"] = velocity
        return velocity


def _perturbed(qpos: np.ndarray, dp: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """Poses (..., 7) moved by dp [m] and turned by the small rotations dr [rad] (rotation vectors, base frame)."""
    out = qpos.copy()
    out[..., :3] += dp
    angle = np.linalg.norm(dr, axis=-1, keepdims=True)
    half = 0.5 * angle
    axis_scale = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    turn = np.concatenate([np.cos(half), dr * axis_scale], axis=-1)
    out[..., 3:] = _quat_multiply(turn, qpos[..., 3:])
    return out


def _conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a * b of quaternions (..., 4) (w, x, y, z)."""
    aw, ax, ay, az = (a[..., k] for k in range(4))
    bw, bx, by, bz = (b[..., k] for k in range(4))
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) [rad] of unit quaternions (..., 4) (`rotations.quat_log_batch`, in numpy)."""
    from .rotations import quat_log_batch

    return quat_log_batch(q)[0]


def measured_view(q: Any, measured: dict[str, np.ndarray], task: Any, constants: dict, rows: Any = None) -> Any:
    """The step's quantities as the controller sees them: `q` with the measured vertebra poses and velocities and
    spindle angles, and the task's tip errors against its targets recomputed from the measured tip pose."""
    from .quantities import StepQuantities

    fields = {k: v for k, v in q.__dict__.items() if k not in constants and k != "carried"}
    for k in ("effort", "torque_excess", "orientation_in_thresholds", "position_in_thresholds", "action_change",
              "vertebrae", "max_tension", "over_rating", "overload", "correction"):  # fmt: skip
        fields.pop(k, None)  # worked out again from the measured fields
    fields.update(measured)
    qpos = measured["qpos"]
    fields.update(task.quantities(qpos[:, -1, 3:], qpos[:, -1, :3], q.steps, rows))
    return StepQuantities(constants, **fields)
