"""The spindle drive: a DC motor through a gearbox, as the spindle sees it.

The paper's drive (§5.4) is a Maxon EC 16 (30 W, brushless) with a 157:1 gearbox, run at half
current for a largest torque of 2.586 N m at the spindle. A DC motor's speed falls linearly with its
load torque, from the no-load speed at zero torque to zero at the stall torque; a drive that limits
the current also limits the torque. So, at the spindle, for a commanded speed w_c [rad/s] against a
load torque tau [N m] (the cables' torque, X sum_c G[c, s] tension_c; positive when the cables pull
the spindle back toward unwinding):

- moving against the load (w_c tau > 0): |w| <= no_load_speed (1 - |tau| / stall_torque), and the
  spindle stops (stalls) once |tau| >= max_torque: no command winds past what the motor holds;
- moving with the load, or holding: the commanded speed, up to the no-load speed. The gearbox holds
  the spindle where it stands (the model does not back-drive it).

`max_speed` (the speed at action 1) is a choice of the env, well under the no-load speed: up to the
current limit the drive then follows the command, and the speed-torque line matters only near stall
or for commands near the no-load speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import spec
from .errors import ConfigError
from .kernels import free_timestep


@dataclass(frozen=True)
class Motor:
    """The drive of every spindle, at the spindle (after the gearbox)."""

    max_torque: float = spec("largest torque the drive gives: its current limit [N m]", lo=0.0, lo_open=True, hi=1000.0)
    max_speed: float = spec("spindle speed commanded at action +-1 [rad/s]", lo=0.0, lo_open=True, hi=1000.0)
    no_load_speed: float = spec(
        "speed at zero load torque [rad/s] (the speed-torque line's start)", lo=0.0, lo_open=True, hi=1e4, default=24.0
    )
    stall_torque: float = spec(
        "torque at zero speed at full current [N m] (the speed-torque line's end)",
        lo=0.0,
        lo_open=True,
        hi=1e4,
        default=5.172,
    )

    def validate(self) -> None:
        if self.max_speed > self.no_load_speed:
            raise ConfigError(
                f"max_speed {self.max_speed} rad/s exceeds the motor's no-load speed {self.no_load_speed} rad/s",
                key="motor.max_speed",
            )
        if self.max_torque > self.stall_torque:
            raise ConfigError(
                f"max_torque {self.max_torque} N m exceeds the stall torque {self.stall_torque} N m",
                key="motor.max_torque",
            )

    def speed_batch(self, command: np.ndarray, load_torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(spindle speeds [rad/s], stalled) for commanded speeds [rad/s] against load torques [N m], arrays of
        any shape: `speed` elementwise, with its operations."""
        w = command
        against = w * load_torque > 0.0
        tau = np.abs(load_torque)
        stalled = against & (tau >= self.max_torque)
        w_max = np.where(against, self.no_load_speed * (1.0 - tau / self.stall_torque), self.no_load_speed)
        w = np.where(w > w_max, w_max, np.where(w < -w_max, -w_max, w))
        return np.where(stalled, 0.0, w), stalled

    def free_torque(self, command: np.ndarray) -> np.ndarray:
        """The largest load torque [N m] against which the spindles still turn at their commanded speeds
        [rad/s]: the current limit, or the speed-torque line's torque at that speed if lower (inf for a spindle
        commanded to hold)."""
        w = np.abs(command)
        line = self.stall_torque * (1.0 - w / self.no_load_speed)
        return np.where(w > 0.0, np.minimum(self.max_torque, line), np.inf)

    def speed(self, command: float, load_torque: float) -> tuple[float, bool]:
        """(spindle speed [rad/s], stalled) for a commanded speed [rad/s] against `load_torque` [N m] (module
        docstring); scalar code, one spindle."""
        w = command
        if w * load_torque > 0.0:  # against the load
            tau = abs(load_torque)
            if tau >= self.max_torque:
                return 0.0, True
            w_max = self.no_load_speed * (1.0 - tau / self.stall_torque)
            return (w_max if w > w_max else -w_max if w < -w_max else w), False
        w_max = self.no_load_speed
        return (w_max if w > w_max else -w_max if w < -w_max else w), False


class Drive:
    """The spindles of a batch of spines, turned at every timestep of a control period; one per batch, its arrays
    allocated once (`start` begins a period, each call is a timestep).

    At timestep k the cables' tensions T_k give each spindle's load torque tau_k = X sum_c G[c, s] T_k,c; the
    motor turns it at the commanded speed as far as tau_k allows (`Motor.speed`: the current limit and the
    speed-torque line, checked at every timestep), its angle within the travel, and the rest lengths of the
    next timestep follow: L0_{k+1} = L0_k - X G (phi_{k+1} - phi_k). A command can change within the period
    (an actuation delay): from `command` to `later` at timestep `switch` (per spine).

    While every spindle turns freely (its load below `Motor.free_torque`, far from its travel's ends) a timestep
    costs one matrix product, a comparison and the rest lengths' increment; otherwise the motor's law runs for
    every spindle of the batch. Either way a spindle's increments are the same numbers, so a spine's bits do
    not depend on the others.

    Args:
        motor: the drive of every spindle.
        tensions, rest: the batch's arrays (n, n_cables) the physics reads and writes (views).
        G: the spines' coupling matrices (n, n_cables, n_spindles) (a view of their hardware's); X: the drum
            radius [m].
        travel: (n_spindles, 2) [rad]; h: the timestep [s]; steps: timesteps in a period.
        wind: the batch's winding rates [m/s] (-d rest / dt; for the eyelets' friction), or None.

    Attributes:
        phi: the spindle angles (n, n_spindles) [rad], the drive's own (written at a reset by the plant).
        stalled: (n, n_spindles) bool: the motor stalled at some timestep of the last period.
    """

    def __init__(self, motor, tensions, rest, G, X, travel, h, steps, wind=None):
        self.motor, self.T, self.rest, self.G, self.X, self.h, self.steps = motor, tensions, rest, G, X, h, steps
        self.wind = wind
        self.lo, self.hi = travel[:, 0], travel[:, 1]
        n, n_s = G.shape[0], G.shape[2]
        self.phi = np.zeros((n, n_s))
        self.stalled = np.zeros((n, n_s), bool)
        self._T3 = tensions[:, None, :]  # (n, 1, n_cables), a view
        # No command (|w| <= max_speed) meets the speed-torque line below the current limit: a spindle turns freely
        # while its load along its motion is below max_torque (held spindles have no motion, so no load along it).
        self._limit_only = motor.stall_torque * (1.0 - motor.max_speed / motor.no_load_speed) >= motor.max_torque
        self._limit = np.full((n, n_s), motor.max_torque)  # [N m] the bound of every spindle then
        self.command = self.later = self.switch = None

    def start(self, command: np.ndarray, later: np.ndarray | None = None, switch: np.ndarray | None = None) -> None:
        """Begin a period: commanded speeds (n, n_spindles) [rad/s], and `later` from timestep `switch` (n,) on."""
        self.command, self.later, self.switch = command, later, switch
        self.stalled[:] = False
        self._set(command)
        self._first_event(0)
        first = self.first_event
        # A command switched at one timestep for the whole batch (one delay for every spine) is taken on there,
        # turning freely on: the motor's law takes over only from a switch that differs between spines.
        self.switch_at = None
        if switch is not None and np.count_nonzero(switch < self.steps):
            if (switch == switch[0]).all():
                self.switch_at = int(switch[0])
            else:
                first = min(first, int(switch.min()))
        self.first_event = first
        self.full = False

    def _first_event(self, k: int) -> None:
        """The first timestep from `k` on at which a spindle may reach its travel's end turning freely (a
        conservative bound: the motor's law takes over from there)."""
        dphi, phi = self.dphi, self.phi
        end = phi + (self.steps - k + 1) * dphi  # a timestep's margin over the count below
        if not np.count_nonzero((end > self.hi) | (end < self.lo)):
            self.first_event = self.steps
            return
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(dphi > 0, (self.hi - phi) / dphi, np.where(dphi < 0, (self.lo - phi) / dphi, np.inf))
        soonest = room.min()
        self.first_event = self.steps if soonest >= self.steps - k else k + int(max(np.floor(soonest) - 1.0, 0.0))

    def _set(self, command: np.ndarray) -> None:
        """Turning freely at `command`: the angle and rest-length increments of a timestep, and the torque
        bound per spindle (its load torque, signed along its motion, times X G)."""
        self.dphi = dphi = command * self.h
        self.drest = (self.G @ dphi[..., None])[..., 0] * -self.X
        self.GsX = self.G * (self.X * np.sign(command))[:, None, :]
        self.free = self._limit if self._limit_only else self.motor.free_torque(command)
        if self.wind is not None:
            self.wind[:] = self.drest / -self.h

    def __call__(self, k: int) -> None:
        """Timestep k (`SpineBatch.advance`'s `between`): the drive on this timestep's tensions."""
        if k == self.switch_at:
            self.command = self.later
            self.switch = None
            if not self.full:
                self._set(self.later)
                self._first_event(k)
        if not self.full:
            # Each spindle's load torque along its motion, X sum_c T_c G[c, s] sign(command_s), against its bound.
            if k < self.first_event and free_timestep(self.T, self.GsX, self.free, self.rest, self.drest, self.phi,
                                                      self.dphi):  # fmt: skip
                return
            self.full = True
        self._full_step(k)

    def _full_step(self, k: int) -> None:
        """Timestep k through the motor's law: speed against the load, stall, travel."""
        if self.switch is None:
            command = self.command
        else:
            command = np.where((k >= self.switch)[:, None], self.later, self.command)
        tau = self.X * np.matmul(self._T3, self.G)[:, 0]
        w, stalled = self.motor.speed_batch(command, tau)
        self.stalled |= stalled
        dphi = w * self.h
        moved = self.phi + dphi
        high, low = moved > self.hi, moved < self.lo
        dphi = np.where(high, self.hi - self.phi, np.where(low, self.lo - self.phi, dphi))
        drest = -self.X * np.matmul(self.G, dphi[..., None])[..., 0]
        self.rest += drest
        self.phi[:] = np.where(high, self.hi, np.where(low, self.lo, moved))
        if self.wind is not None:
            self.wind[:] = drest / -self.h

    def at_limit(self) -> np.ndarray:
        """(n, n_spindles) bool: spindles at a travel limit at the period's end."""
        return (self.phi == self.lo) | (self.phi == self.hi)
