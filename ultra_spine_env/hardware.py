"""The hardware of each spine: what the robot is, as against what it was designed to be (`SpineDesign`).

`Hardware` holds N spines' drums, springs, masses, eyelets and drive delay, each row one episode's. It is
drawn at each reset from the env config's randomisation (`draw`: the nominal values where a spread is
off), in a fixed order from the spine's generator, so that a seed gives the same robot on every backend.
Both plants (the C engine's `plant.MujocoPlant`, MuJoCo Warp's `warp_plant.WarpPlant`) draw through `draw`
and place a spine at rest through `start_state`; neither reads the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .design import Pose, SpineDesign
from .env_config import Randomization


@dataclass
class Hardware:
    """The hardware of N spines, each row one episode's draw from the randomisation (nominal values where it is
    off). The one place the drawn hardware lives: the physics holds a copy of the springs and masses (what MuJoCo
    simulates), nothing else holds the gear ratios.

    Attributes:
        G: coupling matrices (N, n_cables, n_spindles): the drums' real gear ratios.
        stiffness: spring constant of every cable (N, n_cables) [N/m].
        damping: damping of every cable (N, n_cables) [N s/m].
        mass_scale: each moving vertebra's mass and inertia over the config's (N, n_moving).
        friction: each eyelet's friction coefficient (N, n_eyelets) (none modelled: n_eyelets 0).
        delay: each spine's actuation delay (N,) [s] (the config's, plus the drawn part).
        rest_offset: each cable's rest length minus the nominal one at the same spindle angles (N, n_cables) [m]
            (0 unless a pinned robot's file gives them: the randomisation draws none).
    """

    G: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    mass_scale: np.ndarray
    friction: np.ndarray | None = None
    delay: np.ndarray | None = None
    rest_offset: np.ndarray | None = None

    @classmethod
    def nominal(cls, design: SpineDesign, n: int, friction: float = 0.0, n_eyelets: int = 0, delay: float = 0.0):
        """N spines of the design's own hardware: its coupling matrix, springs and masses, eyelets of
        coefficient `friction`, actuation delay `delay` [s]."""
        cfg, G = design.spine_cfg, design.actuation.G
        n_c = len(design.cable_names)
        return cls(
            np.repeat(G[None], n, axis=0),
            np.repeat(nominal_stiffness(design)[None], n, axis=0),
            np.full((n, n_c), float(cfg.damping)),
            np.ones((n, cfg.n_vertebrae - 1)),
            np.full((n, n_eyelets), float(friction)),
            np.full(n, float(delay)),
            np.zeros((n, n_c)),
        )

    def spine(self, i: int) -> Hardware:
        """Spine i's hardware, unbatched (G (n_cables, n_spindles), stiffness, damping and rest_offset (n_cables,),
        mass_scale (n_moving,), friction (n_eyelets,), delay ()), as views."""
        friction = None if self.friction is None else self.friction[i]
        delay = None if self.delay is None else self.delay[i]
        offset = None if self.rest_offset is None else self.rest_offset[i]
        return Hardware(self.G[i], self.stiffness[i], self.damping[i], self.mass_scale[i], friction, delay, offset)

    def set_spine(self, i: int, spine: Hardware) -> None:
        """Write one spine's hardware (`spine`, unbatched) into row i."""
        self.G[i], self.stiffness[i], self.damping[i], self.mass_scale[i] = (
            spine.G,
            spine.stiffness,
            spine.damping,
            spine.mass_scale,
        )
        if self.friction is not None and spine.friction is not None:
            self.friction[i] = spine.friction
        if self.delay is not None and spine.delay is not None:
            self.delay[i] = spine.delay
        if self.rest_offset is not None:
            self.rest_offset[i] = 0.0 if spine.rest_offset is None else spine.rest_offset


def nominal_stiffness(design: SpineDesign) -> np.ndarray:
    """Every cable's nominal spring constant (n_cables,) [N/m]: the spine config's, per kind or cable where it sets
    them (`SpineConfig.spring_stiffnesses`), as the statics use it."""
    return np.broadcast_to(design.forward.stiffness, (len(design.cable_names),)).astype(float)


def draw(
    design: SpineDesign,
    randomization: Randomization,
    rng: np.random.Generator,
    friction: float = 0.0,
    n_eyelets: int = 0,
    delay: float = 0.0,
) -> Hardware:
    """One spine's hardware for an episode, drawn from `rng` (unbatched, as `Hardware.spine`): each drum's ratio
    within +-gear_ratio_error of the nominal, each cable's K and damping within their spreads, each moving
    vertebra's mass scale, each eyelet's friction coefficient within its spread of `friction`, and the
    actuation delay: `delay` [s] plus a uniform draw in [0, randomization.actuation_delay]. The draws come in
    that order, each only where its spread is on (a seed's robot does not change when another spread does)."""
    r, cfg, G = randomization, design.spine_cfg, design.actuation.G
    n_c, n_move = len(design.cable_names), cfg.n_vertebrae - 1

    def spread(value: float | np.ndarray, width: float, size: int) -> np.ndarray:
        if width:
            return value * (1.0 + rng.uniform(-width, width, size))
        return np.array(np.broadcast_to(value, (size,)), dtype=float)

    G_hw = G * (1.0 + rng.uniform(-r.gear_ratio_error, r.gear_ratio_error, G.shape)) if r.gear_ratio_error else G
    stiffness = spread(nominal_stiffness(design), r.stiffness_spread, n_c)
    damping = spread(cfg.damping, r.damping_spread, n_c)
    mass_scale = spread(1.0, r.mass_spread, n_move)
    mu = spread(friction, r.eyelet_friction_spread, n_eyelets) if n_eyelets else np.zeros(0)
    extra = rng.uniform(0.0, r.actuation_delay) if r.actuation_delay else 0.0
    return Hardware(G_hw.copy(), stiffness, damping, mass_scale, mu, np.asarray(delay + extra), np.zeros(n_c))


def pin(drawn: Hardware, pinned: Any) -> Hardware:
    """One spine's hardware for an episode of a pinned robot (`hardware_file.HardwareSpec`): its drums, springs,
    damping, masses, rest-length offsets, delay and (where the env models eyelets) eyelet friction replace the
    drawn ones (`draw` still ran, so the seed's other draws, the targets and the sensors' noise, are as without
    the pin)."""
    friction = drawn.friction
    if np.size(pinned.friction):
        friction = np.array(pinned.friction, dtype=float)
    return Hardware(
        pinned.G.copy(),
        pinned.stiffness.copy(),
        pinned.damping.copy(),
        pinned.mass_scale.copy(),
        friction,
        np.asarray(float(pinned.delay)),
        pinned.rest_offset.copy(),
    )


def start_state(
    design: SpineDesign, hardware: Hardware, start: np.ndarray | None, varies: bool
) -> tuple[np.ndarray, np.ndarray, Pose]:
    """Where one spine of `hardware` (unbatched) starts an episode, at rest in equilibrium: (spindle angles [rad],
    rest lengths [m], vertebra poses (R, p)). Upright with the spindles at 0 (`start` None), or with the spindles
    at the least-squares fit of the exact IK rest lengths of the pose family pose `start` (theta_x, theta_y,
    psi) [rad per gap]; the poses from the hardware's own forward statics, unless it is the nominal spine
    upright (`varies` False: the design's exact equilibrium)."""
    d = design
    if start is None:
        phi = np.zeros(d.n_spindles)
        init = d.neutral_pose
    else:
        sol = d.inverse.solve(*start)
        phi = d.actuation.fit_angles(sol.rest_lengths)
        init = (sol.R, sol.p)
    rest = d.actuation.rest_lengths(phi, hardware.G)
    if hardware.rest_offset is not None:
        rest = rest + hardware.rest_offset
    if start is None and not varies:
        return phi, rest, init
    mass = d.spine_cfg.vertebra_masses() * hardware.mass_scale
    R, p, _ = d.forward.solve(rest, init=init, stiffness=hardware.stiffness, mass=mass)
    return phi, rest, (R, p)
