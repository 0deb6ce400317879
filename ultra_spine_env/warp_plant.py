"""The plant on MuJoCo Warp: N spines as the worlds of one model on a device (`warp_physics.WarpSpines`), behind
the interface `core.SpineStep` reads of `plant.Plant`, over torch tensors on that device.

What runs where:
- on the device, a control period per `step`: the cable law and the drive at every MuJoCo timestep, MuJoCo
  Warp's stages, the spindles' load torques and the rods' contacts (one captured graph); then the step's
  readings (tip poses, vertebra states, tensions, divergence) as torch views of MuJoCo Warp's arrays;
- on the host, a reset: the C engine's own draw and start (`hardware.draw` from the spine's generator: the
  hardware and the actuation delay; `hardware.start_state`: the forward statics of the start), whose state
  (free joints, rest lengths, spindle angles, gear ratios, springs, masses) `resets_done` then writes into the
  reset worlds, all of them at once, and stages them (MuJoCo Warp's position/velocity stage over the batch: the
  worlds not reset recompute the same numbers).

The same seeds give the C engine's episodes (targets, hardware, start states); the physics is float32 on the
device (MuJoCo Warp's) against float64 in C, so states differ at float32's rounding, which contacts amplify.

Not on this backend (each raises a ValueError naming the option): eyelet friction (`eyelet_friction` > 0, the
capstan law's cable pieces), integrators other than euler, rendering.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .design import SpineDesign
from .env_config import EnvConfig
from .hardware import Hardware, draw, pin, start_state
from .hardware_file import resolve as resolve_hardware
from .model import build_model
from .physics import MAX_VALUE
from .plant import PlantReading, substeps
from .rotations import mat_to_quat


class WarpPlant:
    """N spines as MuJoCo Warp worlds on `device` (module docstring): a `plant.Plant` whose readings are torch
    tensors (leading axis N) of the namespace `xp` (`arrays.TorchNamespace`).

    Args:
        design: the nominal spine.
        config: the env config (control period, randomisation, actuation delay, eyelet friction).
        n_spines: N.
        device: Warp's and torch's device ("cpu", "cuda", "cuda:1", ...).
        xp: the step's array namespace on `device`.
        nconmax, njmax: contacts and constraint rows per world (`WarpSpines`; default: enough for every rod pair
            touching). A world that overflows them ends its episode as diverged, with a warning naming them.
        graph: capture a control period as a graph (default; else launch every kernel by itself).
    """

    def __init__(
        self,
        design: SpineDesign,
        config: EnvConfig,
        n_spines: int,
        device: str,
        xp: Any,
        nconmax: int | None = None,
        njmax: int | None = None,
        graph: bool = True,
    ):
        friction = config.eyelet_friction
        if (friction if friction is not None else design.spine_cfg.eyelet_friction) > 0:
            raise ValueError(
                f"backend='warp' has no eyelet friction (the capstan law's cable pieces): eyelet_friction must be 0, "
                f"got {friction if friction is not None else design.spine_cfg.eyelet_friction}"
            )
        for name, value in (("nconmax", nconmax), ("njmax", njmax)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise ValueError(f"{name} must be a positive whole number, got {value!r}")
        from .warp_physics import WarpSpines

        r = config.randomization
        self.design, self.randomization = design, r
        self.n = N = n_spines
        self.xp = xp
        spine = build_model(design.spine_cfg, design.cable_set, 1)  # the one-spine model the worlds copy
        self.h = h = spine.model.opt.timestep  # [s]
        self.n_substeps, self.dt = substeps(config.control_dt, h)
        act = design.actuation
        self.n_spindles, self.n_moving = act.n_spindles, design.spine_cfg.n_vertebrae - 1
        self.motor, self.friction = design.layout.motor, 0.0
        self.per_world_mass = bool(r.mass_spread)
        self.spines = s = WarpSpines(
            spine, N, device, self.motor, act.X, act.travel, self.n_substeps, self.per_world_mass, nconmax, njmax,
            graph,
        )  # fmt: skip
        n_c, n_s = s.n_cables, s.n_spindles
        # The drawn hardware, on the device (the drive's G, the law's K and b are these arrays).
        self.delay_s = config.actuation_delay
        self.hardware = Hardware(
            s.G, s.K, s.b, xp.ones((N, self.n_moving)), xp.zeros((N, 0)), xp.full(N, float(self.delay_s))
        )
        self.phi = s.phi  # [rad] spindle angles (N, n_spindles), the drive's own
        self._lo, self._hi = xp.asarray(act.travel[:, 0]), xp.asarray(act.travel[:, 1])
        self._at_limit = xp.zeros((N, n_s), bool)
        self.action = xp.zeros((N, n_s))  # the last action taken [-] (zeros after a reset)
        self._cubic = config.action_curve == "cubic"
        #: The robot pinned across episodes (`hardware_file.HardwareSpec`), or None: each episode draws its own.
        self.pinned = pinned = resolve_hardware(config.hardware, design)
        if pinned is not None and np.size(pinned.friction) and np.any(pinned.friction > 0):
            raise ValueError(
                "backend='warp' has no eyelet friction: the pinned hardware's eyelet_friction must be empty"
            )
        pinned_delay = 0.0 if pinned is None else pinned.delay
        # The actuation delay [timesteps] per world and the commands of the periods it reaches back.
        self._delayed = bool(self.delay_s) or bool(r.actuation_delay) or bool(pinned_delay)
        self.delay = np.full(N, int(round(self.delay_s / h)))
        most = int(round(max(self.delay_s + r.actuation_delay, pinned_delay) / h)) // self.n_substeps + 2
        self._history = xp.zeros((most, N, n_s)) if self._delayed else None
        self._rows = xp.arange(N)
        self._periods = xp.asarray(self.delay // self.n_substeps)
        # A reset's host results, per world, until `resets_done` writes them.
        self._staged = {
            "qpos": np.zeros((N, self.n_moving, 7)),
            "rest": np.zeros((N, n_c)),
            "phi": np.zeros((N, n_s)),
            "G": np.zeros((N, n_c, n_s)),
            "K": np.zeros((N, n_c)),
            "b": np.zeros((N, n_c)),
            "mass_scale": np.ones((N, self.n_moving)),
        }
        self._pending: list[int] = []
        self._warned = False

    # --- resets (host) ---
    def reset(self, i: int, rng: np.random.Generator, start: np.ndarray | None = None) -> None:
        """Spine i's reset (`plant.Plant.reset`: its hardware from `rng`, at rest in equilibrium, upright or at
        the start pose `start` [rad per gap]), computed on the host; `resets_done` writes it into world i."""
        d, r, st = self.design, self.randomization, self._staged
        spine = draw(d, r, rng, 0.0, 0, self.delay_s)
        if self.pinned is not None:
            spine = pin(spine, self.pinned)
        phi, rest, (R, p) = start_state(d, spine, start, r.hardware_varies or self.pinned is not None)
        st["qpos"][i, :, :3] = p[1:]
        st["qpos"][i, :, 3:] = [mat_to_quat(Ri) for Ri in R[1:]]
        st["rest"][i], st["phi"][i] = rest, phi
        st["G"][i], st["K"][i], st["b"][i] = spine.G, spine.stiffness, spine.damping
        st["mass_scale"][i] = spine.mass_scale
        if self._delayed:
            self.delay[i] = int(round(float(spine.delay) / self.h))
        self._pending.append(int(i))

    def resets_done(self, idx: np.ndarray) -> None:
        """Write the reset worlds' states and hardware into the device (one copy per array), then stage the
        batch (MuJoCo Warp's position/velocity stage, the tensions, torques and contacts)."""
        if not self._pending:
            return
        rows = np.unique(np.asarray(self._pending, dtype=np.int64))
        self._pending.clear()
        xp, s, st = self.xp, self.spines, self._staged
        ix = xp.asarray(rows)
        s.qpos[ix] = xp.asarray(st["qpos"][rows], xp.float32)
        s.qvel[ix] = 0.0
        s.qacc_warmstart[ix] = 0.0
        s.overflow[ix] = 0
        s.time[ix] = 0.0
        s.rest[ix] = xp.asarray(st["rest"][rows])
        s.phi[ix] = xp.asarray(st["phi"][rows])
        s.G[ix] = xp.asarray(st["G"][rows])
        s.K[ix] = xp.asarray(st["K"][rows])
        s.b[ix] = xp.asarray(st["b"][rows])
        s.stalled[ix] = 0
        self._at_limit = self._at_limit.clone()  # not the tensor of the last step's reading
        self._at_limit[ix] = False
        self.action = self.action.clone()
        self.action[ix] = 0.0
        self.hardware.delay[ix] = xp.asarray(self.delay[rows] * self.h)
        scale = st["mass_scale"][rows]
        self.hardware.mass_scale[ix] = xp.asarray(scale)
        if self.per_world_mass:
            moving = s.body_ids[1:]
            mass = s.default_mass[1:] * scale  # (n, n-1)
            inertia = s.default_inertia[1:] * scale[..., None]
            s.body_mass[ix[:, None], xp.asarray(moving)] = xp.asarray(mass, xp.float32)
            s.body_inertia[ix[:, None], xp.asarray(moving)] = xp.asarray(inertia, xp.float32)
        if self._delayed:
            self._history[:, ix] = 0.0  # the commands before the episode: none
            self._periods = xp.asarray(self.delay // self.n_substeps)
            s.switch[:] = xp.asarray(self.delay % self.n_substeps).to(s.switch.dtype)
        s.stage()

    # --- stepping (device) ---
    def advance(self, action: Any) -> PlantReading:
        """One control period of every world (`plant.Plant.advance`): action (N, n_spindles) in [-1, 1] (a tensor on
        the device) through the action curve, times the motor's max_speed [rad/s], after each world's actuation
        delay."""
        s = self.spines
        self.action = action
        w = (action * action * action if self._cubic else action) * self.motor.max_speed
        if self._delayed:
            hist = self._history
            hist[1:] = hist[:-1].clone()
            hist[0] = w
            s.command[:] = hist[self._periods + 1, self._rows]
            s.later[:] = hist[self._periods, self._rows]
        else:
            s.command[:] = w
            s.later[:] = w  # switch 0: the command from the first timestep on
        s.period()
        phi = s.phi
        self._at_limit = (phi == self._lo) | (phi == self._hi)
        return self.reading()

    # --- readings (N, ...), float64 ---
    def reading(self) -> PlantReading:
        """The worlds' state (`plant.PlantReading`), float64 torch tensors on the device: the tips, the free joints,
        the tensions, the spindles' load torques, angles, limits and stalls, divergence (`physics.MAX_VALUE`, or an
        overflow of the contact or constraint buffers: that world's physics dropped contacts, its episode ends;
        nconmax, njmax) and the rods' contacts."""
        s, xp = self.spines, self.xp
        f64 = xp.float64
        return PlantReading(
            self.action, s.qpos.to(f64), s.qvel.to(f64), s.tension, s.torque, s.phi, self._at_limit, s.stalled != 0,
            self._diverged(), s.touch != 0,
        )  # fmt: skip

    def _diverged(self) -> Any:
        s, xp = self.spines, self.xp
        q = xp.amax(xp.abs(s.qpos_all), 1)
        v = xp.amax(xp.abs(s.qvel_all), 1)
        overflow = s.overflow != 0
        if not self._warned and xp.any(overflow):
            self._warned = True
            warnings.warn(
                f"MuJoCo Warp worlds {xp.to_numpy(overflow).nonzero()[0].tolist()[:8]} overflowed their buffers "
                f"(nconmax {s.nconmax}, njmax {s.njmax} per world); their episodes end as diverged: raise nconmax or "
                "njmax (vector env options)",
                RuntimeWarning,
                stacklevel=3,
            )
        return ~((q < MAX_VALUE) & (v < MAX_VALUE)) | overflow

    def close(self) -> None:
        """Nothing to release (the worlds go with the object)."""
