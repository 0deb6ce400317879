"""The plant: N spines as hardware, apart from any task, behind one declared interface.

- `Plant`: the protocol every backend implements (a test checks both): resets (host), a control period's
  advance, the readings of the state (`PlantReading`), the drawn `Hardware`.
- `MujocoPlant`: the C engine's. N spines over `threads` MuJoCo models (`SpineBatch`, several spines each),
  advanced on a thread each, MuJoCo releasing the GIL; the spindles' drive (`motor.Drive`, one per model,
  allocated once) at every timestep; every per-spine array with a leading axis N.
- MuJoCo Warp's is `warp_plant.WarpPlant` (the `warp` extra).

The nominal robot is `design.SpineDesign`; the drawn one `hardware.Hardware` (`hardware.draw`,
`hardware.start_state`). Data flows one way: config -> design -> hardware -> plant -> task -> env.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .design import SpineDesign
from .env_config import EnvConfig, Randomization
from .errors import ConfigError
from .hardware import Hardware, draw, pin, start_state
from .hardware_file import resolve as resolve_hardware
from .motor import Drive
from .physics import SpineBatch, SpinePhysics


@dataclass(slots=True)
class PlantReading:
    """The state of N spines after a step or a reset: what the tasks, the observation and the infos read, arrays
    with a leading axis N (of the plant's namespace: numpy, or torch on the warp backend's device; views, valid
    until the next step or reset), under the names `quantities.StepQuantities` gives them.

    Attributes:
        action: the action each spine's drive took (N, n_spindles) in [-1, 1] (zeros after a reset).
        qpos, qvel: the moving vertebrae's free-joint positions (N, n-1, 7) [m, quaternion w x y z] and
            velocities (N, n-1, 6) [m/s world, rad/s vertebra frame], base frame (the top vertebra's pose is
            qpos[:, -1]).
        tensions: every cable's tension (N, n_cables) [N].
        motor_torque: the load torque each spindle's motor holds (N, n_spindles) [N m].
        spindle_angles: (N, n_spindles) [rad].
        spindle_at_limit, motor_stalled: per spindle (N, n_spindles) bool: its angle at a travel limit; its motor
            stalled at some timestep of the period (False after a reset).
        diverged: (N,) bool: the state is non-finite or huge (`physics.MAX_VALUE`).
        rods_touch: (N,) bool: rods of neighbouring vertebrae touch.
    """

    action: Any
    qpos: Any
    qvel: Any
    tensions: Any
    motor_torque: Any
    spindle_angles: Any
    spindle_at_limit: Any
    motor_stalled: Any
    diverged: Any
    rods_touch: Any

    @property
    def tip_pose(self) -> tuple[Any, Any]:
        """The top vertebrae's quaternions (N, 4) (w x y z) and centroids (N, 3) [m] (views of `qpos`)."""
        return self.qpos[:, -1, 3:], self.qpos[:, -1, :3]

    def fields(self) -> dict[str, Any]:
        """The reading as {name: array}."""
        return {f: getattr(self, f) for f in self.__slots__}

    def rows(self, idx: Any) -> PlantReading:
        """The reading of the spines `idx` (an index of the arrays' namespace)."""
        return PlantReading(*(getattr(self, f)[idx] for f in self.__slots__))


@runtime_checkable
class Plant(Protocol):
    """What a backend's plant offers the step (`core.SpineStep`): N spines of one design.

    Attributes:
        design: the nominal spine; randomization: the spreads the hardware is drawn from.
        n, n_spindles, n_moving: spines, spindles, moving vertebrae.
        n_substeps, dt: MuJoCo timesteps per control period, and that period [s].
        hardware: the N spines' drawn hardware (`Hardware`, in the plant's namespace).
    """

    design: SpineDesign
    randomization: Randomization
    n: int
    n_spindles: int
    n_moving: int
    n_substeps: int
    dt: float
    hardware: Hardware

    def reset(self, i: int, rng: np.random.Generator, start: np.ndarray | None = None) -> None:
        """Draw spine i's hardware from `rng` and place it at rest in equilibrium, upright (`start` None) or at
        the start pose `start` (theta_x, theta_y, psi) [rad per gap] (`hardware.start_state`)."""

    def resets_done(self, idx: np.ndarray) -> None:
        """The resets of the spines `idx` are complete (a backend may write them to its device here)."""

    def advance(self, action: Any) -> PlantReading:
        """One control period: spindle s of spine k commanded to f(action[k, s]) * max_speed [rad/s] (action (N,
        n_spindles) in [-1, 1]; f the env config's `action_curve`: a or a^3) after the spine's actuation delay,
        driven at every timestep as far as its load allows, within its travel; returns the new state's reading."""

    def reading(self) -> PlantReading:
        """The current state's reading (after a reset)."""

    def close(self) -> None:
        """Release threads or devices."""


def substeps(control_dt: float, timestep: float) -> tuple[int, float]:
    """MuJoCo timesteps per control period, and the control period they make [s]."""
    n = max(1, int(round(control_dt / timestep)))
    return n, n * timestep


class MujocoPlant:
    """N spines in MuJoCo's C engine (N = 1 for one env): their hardware, their spindles and the drive (`Plant`).

    The spines are split over `threads` MuJoCo models (`SpineBatch`, several spines each), which a step
    advances on a thread each, MuJoCo releasing the GIL. Every per-spine array has a leading axis N;
    readings of one model are views of MuJoCo's data (valid until the next step or reset).

    Args:
        design: the nominal spine.
        config: the env config: its control period [s] (a whole number of MuJoCo timesteps), the spreads the
            hardware is drawn from at each `reset` (`randomization`), the actuation delay [s] (a command takes
            effect this long after the step that gives it, rounded to timesteps; `randomization.actuation_delay`
            adds a drawn one per episode) and the eyelets' friction coefficient (None: the spine config's
            `eyelet_friction`; with friction the routed cables are modelled piece by piece, `physics.SpineBatch`).
        n_spines: N.
        threads: MuJoCo models, one thread each (at most N).
    """

    def __init__(self, design: SpineDesign, config: EnvConfig, n_spines: int = 1, threads: int = 1):
        control_dt, delay, friction = config.control_dt, config.actuation_delay, config.eyelet_friction
        self.design = design
        self.randomization = randomization = config.randomization
        cfg, act = design.spine_cfg, design.actuation
        if friction is not None and friction != cfg.eyelet_friction:
            cfg = cfg.replace(eyelet_friction=friction)  # the MuJoCo model's; the design stays frictionless
        self.n = N = n_spines
        self.threads = max(1, min(N, threads))
        sizes = [N // self.threads + (k < N % self.threads) for k in range(self.threads)]
        self.batches = [SpineBatch.from_config(cfg, design.cable_set, k) for k in sizes]
        self.bounds = np.cumsum([0, *sizes])  # spine rows of each model: bounds[k]:bounds[k + 1]
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._physics = [b.spine_physics(k) for b in self.batches for k in range(len(b))]
        ph = self._physics[0]
        if tuple(ph.cable_names) != tuple(design.cable_names):
            raise RuntimeError("the MuJoCo model's cables are not in the statics' cable order")
        if not (np.allclose(ph.base_R, np.eye(3)) and np.allclose(ph.base_pos, 0.0)):
            raise RuntimeError("the plant assumes the base vertebra upright at the origin")
        self.h = ph.model.opt.timestep  # [s] the MuJoCo timestep
        self.n_substeps, self.dt = substeps(control_dt, self.h)  # dt: the control period [s]
        self.n_spindles = s = act.n_spindles
        self.n_moving = cfg.n_vertebrae - 1
        self.friction = cfg.eyelet_friction
        b0 = self.batches[0]
        self.n_eyelets = b0.n_eyelets
        #: The robot pinned across episodes (`hardware_file.HardwareSpec`), or None: each episode draws its own.
        self.pinned = pinned = resolve_hardware(config.hardware, design)
        if pinned is not None and np.size(pinned.friction) and np.size(pinned.friction) != self.n_eyelets:
            raise ConfigError(
                f"hardware gives {np.size(pinned.friction)} eyelet friction coefficients, the env models "
                f"{self.n_eyelets} eyelets: make it with eyelet_friction > 0 (routed cables)",
                key="hardware",
            )
        pinned_delay = 0.0 if pinned is None else pinned.delay
        self.hardware = Hardware.nominal(design, N, self.friction, self.n_eyelets, delay)
        self.motor = design.layout.motor
        self.delay_s = delay
        self.phi = np.zeros((N, s))  # [rad] spindle angles; each model's drive works on its rows (views)
        self.action = np.zeros((N, s))  # the last action taken [-] (zeros after a reset)
        self._cubic = config.action_curve == "cubic"
        self.at_limit = np.zeros((N, s), bool)
        self._travel = (act.travel[:, 0], act.travel[:, 1])  # [rad]
        self.stalled = np.zeros((N, s), bool)
        self.motor_torque = np.zeros((N, s))  # [N m] each spindle's load torque at the current state
        rows = [slice(self.bounds[k], self.bounds[k + 1]) for k in range(len(self.batches))]
        self._rows = rows
        self.drives = []
        for b, r in zip(self.batches, rows):
            drive = Drive(
                self.motor, b.T_drum, b.rest, self.hardware.G[r], act.X, act.travel, self.h, self.n_substeps,
                b.wind if b.has_pieces else None,
            )  # fmt: skip
            drive.phi, drive.stalled = self.phi[r], self.stalled[r]  # the plant's rows, written in place
            self.drives.append(drive)
        # The actuation delay of each spine [timesteps] and the commands [rad/s] of the periods it reaches back.
        self.delay = np.full(N, int(round(delay / self.h)))
        self._delayed = bool(delay) or bool(randomization.actuation_delay) or bool(pinned_delay)
        longest = max(delay + randomization.actuation_delay, pinned_delay)
        most = int(round(longest / self.h)) // self.n_substeps + 2
        self._history = np.zeros((most, N, s)) if self._delayed else None
        self._one = len(self.batches) == 1
        if self._one:  # the readings are views of the one model's data (MuJoCo's arrays never move)
            self._T, self._T_drum = b0.T, b0.T_drum
            self._qpos, self._qvel = b0.qpos, b0.qvel
        else:  # gathered into these at every reading
            n_c = len(design.cable_names)
            self._T = np.zeros((N, n_c))
            self._T_drum = self._T if b0.T_drum is b0.T else np.zeros((N, n_c))
            self._qpos, self._qvel = np.zeros((N, self.n_moving, 7)), np.zeros((N, self.n_moving, 6))
        self._T_drum3 = self._T_drum[:, None, :]  # (N, 1, n_cables), a view
        self._torque3 = self.motor_torque[:, None, :]
        self._X = np.asarray(act.X)  # [m] 0-d: quicker than a float

    def physics(self, i: int = 0) -> SpinePhysics:
        """The named MuJoCo accessors of spine i (`SpinePhysics`; stepping it steps its whole model)."""
        return self._physics[i]

    def close(self) -> None:
        """Stop the threads (a closed plant steps on one thread)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # --- resets ---
    def reset(self, i: int, rng: np.random.Generator, start: np.ndarray | None = None) -> None:
        """Draw spine i's hardware (`hardware.draw`), load it into the physics, and place the spine at rest in
        equilibrium (`hardware.start_state`): upright with the spindles at 0 (`start` None), or at the
        least-squares spindle angles of the pose family pose `start` (theta_x, theta_y, psi) [rad per gap]."""
        d, r, hw = self.design, self.randomization, self.hardware
        spine = draw(d, r, rng, self.friction, self.n_eyelets, self.delay_s)
        if self.pinned is not None:
            spine = pin(spine, self.pinned)
        hw.set_spine(i, spine)
        ph = self._physics[i]
        ph.set_cable_stiffness(spine.stiffness)
        ph.set_cable_damping(spine.damping)
        ph.set_vertebra_masses(spine.mass_scale)
        if self.n_eyelets and (r.eyelet_friction_spread or self.pinned is not None):
            ph.batch.mu[ph.index] = spine.friction
        if self._delayed:
            self.delay[i] = int(round(float(spine.delay) / self.h))
            self._history[:, i] = 0.0  # the commands before the episode: none
        ph.reset(forward=False)  # set_vertebra_poses below runs the forward pass
        phi, rest, (R, p) = start_state(d, spine, start, r.hardware_varies or self.pinned is not None)
        self.phi[i] = phi
        self.at_limit = self.at_limit.copy()  # not the array of the last step's reading
        self.action = self.action.copy()
        self.at_limit[i] = self.stalled[i] = False
        self.action[i] = 0.0
        ph.set_rest_lengths(rest)
        ph.set_vertebra_poses(R, p)
        self.motor_torque[i] = d.actuation.X * (ph.batch.T_drum[ph.index] @ spine.G)

    def resets_done(self, idx: np.ndarray) -> None:
        """The resets of the spines `idx` are complete (nothing to do here: each wrote its spine's MuJoCo data)."""

    # --- stepping ---
    def advance(self, action: np.ndarray) -> PlantReading:
        """One control period of every spine (`Plant.advance`): spindle s of spine k is commanded to
        f(action[k, s]) * max_speed [rad/s] (action (N, n_spindles) in [-1, 1]; f the action curve: a, or a^3),
        after the spine's actuation delay; at every timestep the drive turns it at that speed as far as its load
        torque allows (`Drive`), within its travel, and the hardware's rest lengths follow; MuJoCo advances every
        spine."""
        w, later, switch = self._speeds(action)
        self._start_drives(w, later, switch)
        if self._pool is None:
            for k in range(len(self.batches)):
                self._advance_model(k)
        else:
            for f in [self._pool.submit(self._advance_model, k) for k in range(len(self.batches))]:
                f.result()
        phi, (lo, hi) = self.phi, self._travel
        self.at_limit = (phi == lo) | (phi == hi)
        self.action = action
        return PlantReading(action, *self._state())

    def _speeds(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The spindle speeds [rad/s] of `action` each spine follows this period: (at its start, from the switch on
        (or None), the timestep of the switch (or None)), after the action curve and the spines' actuation
        delays."""
        w = (action * action * action if self._cubic else action) * self.motor.max_speed
        return self._delayed_commands(w) if self._delayed else (w, None, None)

    def _start_drives(self, w: np.ndarray, later: np.ndarray | None, switch: np.ndarray | None) -> None:
        """Each model's drive begins the period on its rows' speeds [rad/s]."""
        for drive, r in zip(self.drives, self._rows):
            drive.start(w[r], None if later is None else later[r], None if switch is None else switch[r])

    def _advance_model(self, k: int) -> None:
        """Model k's control period (on its thread): its timesteps, the drive at each."""
        self.batches[k].advance(self.n_substeps, self.drives[k])

    def _delayed_commands(self, w: np.ndarray):
        """The commands [rad/s] the delayed spines follow this period: (at its start, from the switch on, the
        timestep of the switch), from the commands of the last periods."""
        hist = self._history
        hist[1:] = hist[:-1]
        hist[0] = w
        n_sub = self.n_substeps
        periods, switch = self.delay // n_sub, self.delay % n_sub
        rows = np.arange(self.n)
        return hist[periods + 1, rows], hist[periods, rows], switch

    # --- readings ---
    def reading(self) -> PlantReading:
        """The current state of every spine (`PlantReading`; `_state`)."""
        return PlantReading(self.action, *self._state())

    def _state(self) -> tuple:
        """The reading's fields but the action: views of MuJoCo's data for one model, gathered over the models
        otherwise; the motor torques X sum_c G[c, s] T_c at each cable's spindle end."""
        if self._one:
            b = self.batches[0]
            diverged, touch = b.diverged(), b.rods_touch()
        else:
            bs = self.batches
            np.concatenate([b.T for b in bs], out=self._T)
            np.concatenate([b.qpos for b in bs], out=self._qpos)
            np.concatenate([b.qvel for b in bs], out=self._qvel)
            if self._T_drum is not self._T:
                np.concatenate([b.T_drum for b in bs], out=self._T_drum)
            diverged = np.concatenate([b.diverged() for b in bs])
            touch = np.concatenate([b.rods_touch() for b in bs])
        np.matmul(self._T_drum3, self.hardware.G, out=self._torque3)  # X sum_c T_c G[c, s]: the motors' loads
        self.motor_torque *= self._X
        return (
            self._qpos,
            self._qvel,
            self._T,
            self.motor_torque,
            self.phi,
            self.at_limit,
            self.stalled,
            diverged,
            touch,
        )
