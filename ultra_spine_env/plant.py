"""The plant: the spine as hardware, apart from any task.

- `SpineDesign`: the nominal robot (spine config, cable model, spindle layout) with its statics and
  actuation, and no MuJoCo: what a model-based controller knows. Cheap to share: controllers,
  wrappers and envs built for the same config use one object (`design_of`).
- `Plant`: N spines of a design in MuJoCo (N = 1 for one env), each with its episode's hardware (gear
  ratios, springs, masses drawn from the randomisation, `Hardware`), its spindles and their drive. It
  owns the spindle angles and every reading of the physical state, over a leading batch axis; tasks
  read it, never MuJoCo.

Data flows one way: config -> geometry -> model -> physics -> plant -> task -> env.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .actuation import Actuation, ActuationLayout, load_layout
from .config import SpineConfig, load_spine_config
from .env_config import EnvConfig, Randomization
from .errors import ConfigError, ForwardStaticsError, InfeasibleStatics
from .geometry import pose_family
from .motor import PeriodDrive
from .physics import SpineBatch, SpinePhysics
from .statics import ForwardStatics, InverseStatics

#: Metres of tip position error weighed like one radian of orientation error in a spindle correction
#: (the success thresholds' ratio: 0.02 rad ~ 5 mm).
CORRECTION_POSITION_WEIGHT = 4.0
#: Singular values of the tip Jacobian below this fraction of the largest are dropped from a correction.
CORRECTION_CUTOFF = 0.15


def truncated_pinv(J: np.ndarray, cutoff: float) -> np.ndarray:
    """Pseudo-inverse of `J` without the directions whose singular value is below `cutoff` times the
    largest: spindle motions that barely move the tip (at the upright pose, A and B against C and D
    move it not at all) are left alone, rather than driven far on a residual they cannot remove."""
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    inv = np.where(S >= cutoff * S[0], 1.0 / np.maximum(S, 1e-12), 0.0)
    return (Vt.T * inv) @ U.T


Pose = tuple[np.ndarray, np.ndarray]  # rotations (n, 3, 3), centroids (n, 3) [m]


class SpineDesign:
    """The nominal spine: its config, cable model, spindle layout, statics and actuation.

    Attributes:
        spine_cfg: the spine's numbers.
        cable_model: "segmented" or "routed".
        layout: the spindle layout.
        actuation: the layout bound to this spine (nominal coupling matrix G, neutral rest lengths).
        inverse, forward: exact inverse statics and forward statics of the nominal spine.
        neutral_pose: the upright exact equilibrium (R, p).
    """

    def __init__(self, spine: str | SpineConfig, cable_model: str, layout: str | ActuationLayout):
        cfg = spine if isinstance(spine, SpineConfig) else load_spine_config(spine)
        self.spine_name = spine if isinstance(spine, str) else "<SpineConfig>"
        self.cable_model = cable_model
        self.layout = layout if isinstance(layout, ActuationLayout) else load_layout(layout)
        # The layout decides which routed cables there are (they start at the spindles' vertebrae) and what
        # mass its spindles add to the vertebrae they sit on.
        self.cable_set = self.layout.cable_set(cfg.n_vertebrae, cable_model)
        mounted = self.layout.mounted_mass(cfg.n_vertebrae)
        if any(mounted):
            extra = np.asarray(cfg.extra_mass or (0.0,) * len(mounted), dtype=float) + mounted
            cfg = cfg.replace(extra_mass=tuple(extra.tolist()))
        self.spine_cfg = cfg
        self.inverse = InverseStatics(cfg, self.cable_set, "exact")
        self.forward = ForwardStatics(cfg, self.cable_set)
        try:
            neutral = self.inverse.solve(0.0, 0.0, 0.0)
        except InfeasibleStatics as err:
            raise ConfigError(
                f"spine config {self.spine_name!r}: no tension set holds the upright spine ({err}); check stiffness, "
                f"mass, q_min, spacing and edge_length",
                key="spine",
            ) from None
        self.neutral_pose: Pose = (neutral.R, neutral.p)
        self.actuation = Actuation(
            self.layout, self.inverse.cable_names, cfg.n_vertebrae, cable_model, neutral.rest_lengths
        )
        self._reachable_cache: dict[tuple, tuple[np.ndarray, Pose]] = {}

    @property
    def n_spindles(self) -> int:
        """Number of spindles (the action's size)."""
        return self.actuation.n_spindles

    @property
    def cable_names(self) -> tuple[str, ...]:
        """Cable names, in the order of every per-cable array."""
        return self.inverse.cable_names

    @property
    def timestep(self) -> float:
        """The MuJoCo timestep of this design's spine and cable model [s]."""
        return self.spine_cfg.simulation(self.cable_set)[1]

    @property
    def max_speed(self) -> float:
        """Spindle speed at action 1 [rad/s]."""
        return self.layout.motor.max_speed

    def family_pose(self, target: np.ndarray) -> Pose:
        """Vertebra poses (R, p) of the paper's pose family at `target` (theta_x, theta_y, psi) [rad per gap]."""
        s = self.spine_cfg
        return pose_family(s.n_vertebrae, s.spacing, s.edge_length, *target)

    def reachable_pose(self, target: np.ndarray, family: Pose | None = None) -> tuple[np.ndarray, Pose]:
        """Spindle angles [rad] and equilibrium poses (R, p) that realise `target` on the nominal spine.

        The pose family pose itself is out of reach of four spindles (one set of gear ratios cannot
        fit every cable: the paper's point), so the pose the tip must reach is where the nominal
        spine settles with the spindles at the least-squares fit of the pose's exact IK rest
        lengths: the paper's design, realised. Reachable by construction; missed by hardware whose
        gear ratios, springs or masses differ from the nominal ones. `family` is the family pose at
        `target` when the caller has it already.
        """
        key = tuple(np.round(np.asarray(target, dtype=float), 12))
        cached = self._reachable_cache.get(key)
        if cached is None:
            sol = self.inverse.solve_pose(*(self.family_pose(target) if family is None else family))
            phi = self.actuation.fit_angles(sol.rest_lengths)
            try:
                R, p, _ = self.forward.solve(self.actuation.rest_lengths(phi), init=(sol.R, sol.p))
            except ForwardStaticsError as err:
                raise ForwardStaticsError(
                    f"target {np.round(np.asarray(target, dtype=float), 4).tolist()} [rad per gap] is out of layout "
                    f"{self.layout.name!r}'s reach: the spine has no equilibrium at the spindle angles that fit its "
                    f"exact IK ({err}); choose a smaller workspace.theta_max (docs/paper.md, the layouts)"
                ) from None
            cached = (phi, (R, p))
            if len(self._reachable_cache) > 4096:
                self._reachable_cache.clear()
            self._reachable_cache[key] = cached
        return cached[0].copy(), cached[1]

    def equilibrium(
        self,
        phi: np.ndarray,
        init: Pose | None = None,
        G: np.ndarray | None = None,
        stiffness: float | np.ndarray | None = None,
        mass: float | np.ndarray | None = None,
        continuation: bool = True,
    ) -> Pose:
        """Where the spine settles with the spindles at `phi` [rad] (forward statics), for the nominal
        hardware or for the given coupling matrix, spring constants [N/m] and masses [kg]; without
        `continuation`, only Newton's method from `init` (`ForwardStatics.solve`)."""
        R, p, _ = self.forward.solve(
            self.actuation.rest_lengths(phi, G), init=init, stiffness=stiffness, mass=mass, continuation=continuation
        )
        return R, p

    def tip_jacobian(self, phi: np.ndarray, pose: Pose, position_weight: float = 1.0) -> np.ndarray:
        """d(top vertebra's rotation [rad], position_weight * position [m]) / d(spindle angles), (6, n_spindles),
        of the nominal spine at its equilibrium `pose` for spindle angles `phi` (forward statics' sensitivity;
        rotations as left perturbations, base frame)."""
        act = self.actuation
        S = self.forward.sensitivity(*pose, act.rest_lengths(phi))
        n = self.spine_cfg.n_vertebrae - 1
        tip = S[6 * (n - 1) : 6 * n] @ (-act.X * act.G)  # rows (dp, dr)
        return np.concatenate([tip[3:], position_weight * tip[:3]])

    def tip_correction_map(
        self,
        phi: np.ndarray,
        pose: Pose,
        position_weight: float = CORRECTION_POSITION_WEIGHT,
        cutoff: float = CORRECTION_CUTOFF,
    ) -> np.ndarray:
        """The spindle-angle correction [rad] per tip error, (n_spindles, 6): c = M (rotation vector [rad],
        position difference [m]) is the truncated least-squares solution of J c = (rotation,
        `position_weight` * position) error, J = `tip_jacobian` at `phi` [rad] and its equilibrium `pose`
        (nominal hardware): what `ik_feedback` integrates (`truncated_pinv` with `cutoff`)."""
        J = self.tip_jacobian(phi, pose, position_weight)
        return truncated_pinv(J, cutoff) * np.array([1.0, 1.0, 1.0, position_weight, position_weight, position_weight])

    def sway_modes(self, phi: np.ndarray, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nominal spine's small oscillations about its equilibrium `pose` for spindle angles `phi`:
        (frequencies [Hz], damping ratios, mode shapes (6 (n-1), modes), mass-normalised), lowest first.

        From the forward statics: stiffness K = -dr/dx, mass M (each vertebra's mass and its inertia,
        `model.vertebra_inertia`), damping C = sum over taut cables of b g_c g_c^T; K v = w^2 M v.
        """
        from .model import vertebra_inertia

        cfg = self.spine_cfg
        rest = self.actuation.rest_lengths(phi)
        fs = self.forward
        _, parts = fs._residual(*pose, rest, fs.stiffness, None)
        J, Gc = fs._jacobian(parts, fs.stiffness, cable_gradients=True)
        taut = parts[4] > 0.0
        inertia = vertebra_inertia(cfg)
        m = np.concatenate([np.concatenate([np.full(3, mv), inertia]) for mv in cfg.vertebra_masses()])
        scale = 1.0 / np.sqrt(m)
        Kn = -(scale[:, None] * J * scale[None, :])
        w2, V = np.linalg.eigh(0.5 * (Kn + Kn.T))
        shapes = scale[:, None] * V
        C = cfg.damping * (Gc[taut].T @ Gc[taut])
        omega = np.sqrt(np.maximum(w2, 0.0))
        zeta = np.einsum("ij,ik,kj->j", shapes, C, shapes) / np.maximum(2.0 * omega, 1e-12)
        return omega / (2.0 * np.pi), zeta, shapes


_DESIGNS: dict[tuple[str, str, str], SpineDesign] = {}


def design_of(config: EnvConfig) -> SpineDesign:
    """The nominal design of `config` (spine, cable model, layout), shared by every caller in this process
    (its statics are deterministic; only its cache of reachable poses fills up)."""
    key = (config.spine, config.cable_model, config.layout)
    design = _DESIGNS.get(key)
    if design is None:
        design = _DESIGNS[key] = SpineDesign(config.spine, config.cable_model, config.layout)
    return design


@dataclass
class Hardware:
    """The hardware of N spines, each row one episode's draw from the randomisation (nominal values where it
    is off). The one place the drawn hardware lives: the physics holds a copy of the springs and masses
    (what MuJoCo simulates), nothing else holds the gear ratios.

    Attributes:
        G: coupling matrices (N, n_cables, n_spindles): the drums' real gear ratios.
        stiffness: spring constant of every cable (N, n_cables) [N/m].
        damping: damping of every cable (N, n_cables) [N s/m].
        mass_scale: each moving vertebra's mass and inertia over the config's (N, n_moving).
        friction: each eyelet's friction coefficient (N, n_eyelets) (none modelled: n_eyelets 0).
    """

    G: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    mass_scale: np.ndarray
    friction: np.ndarray | None = None

    def spine(self, i: int) -> Hardware:
        """Spine i's hardware, unbatched (G (n_cables, n_spindles), stiffness and damping (n_cables,), mass_scale
        (n_moving,), friction (n_eyelets,)), as views."""
        friction = None if self.friction is None else self.friction[i]
        return Hardware(self.G[i], self.stiffness[i], self.damping[i], self.mass_scale[i], friction)


def substeps(control_dt: float, timestep: float) -> tuple[int, float]:
    """MuJoCo timesteps per control period, and the control period they make [s]."""
    n = max(1, int(round(control_dt / timestep)))
    return n, n * timestep


class Plant:
    """N spines in MuJoCo (N = 1 for one env): their hardware, their spindles and the drive.

    The spines are split over `threads` MuJoCo models (`SpineBatch`, several spines each), which a step
    advances on a thread each, MuJoCo releasing the GIL. Every per-spine array has a leading axis N;
    readings of one model are views of MuJoCo's data (valid until the next step or reset).

    Args:
        design: the nominal spine.
        control_dt: the control period [s] (a whole number of MuJoCo timesteps).
        randomization: the spreads the hardware is drawn from at each `reset`.
        n_spines: N.
        threads: MuJoCo models, one thread each (at most N).
        delay: the actuation delay [s]: a command takes effect this long after the step that gives it, rounded
            to timesteps (`randomization.actuation_delay` adds a drawn one per episode).
        friction: the eyelets' friction coefficient (None: the spine config's `eyelet_friction`); with friction
            the routed cables are modelled piece by piece (`physics.SpineBatch`).
    """

    def __init__(
        self,
        design: SpineDesign,
        control_dt: float,
        randomization: Randomization,
        n_spines: int = 1,
        threads: int = 1,
        delay: float = 0.0,
        friction: float | None = None,
    ):
        self.design = design
        self.randomization = randomization
        cfg, act = design.spine_cfg, design.actuation
        if friction is not None and friction != cfg.eyelet_friction:
            cfg = cfg.replace(eyelet_friction=friction)  # the MuJoCo model's; the design stays frictionless
        self.n = N = n_spines
        self.threads = max(1, min(N, threads))
        sizes = [N // self.threads + (k < N % self.threads) for k in range(self.threads)]
        self.batches = [SpineBatch.from_config(cfg, design.cable_set, k) for k in sizes]
        self._bounds = np.cumsum([0, *sizes])
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._physics = [b.spine_physics(k) for b in self.batches for k in range(len(b))]
        ph = self._physics[0]
        if tuple(ph.cable_names) != tuple(design.cable_names):
            raise RuntimeError("the MuJoCo model's cables are not in the statics' cable order")
        if not (np.allclose(ph.base_R, np.eye(3)) and np.allclose(ph.base_pos, 0.0)):
            raise RuntimeError("the plant assumes the base vertebra upright at the origin")
        self.n_substeps, self.dt = substeps(control_dt, ph.model.opt.timestep)  # dt: the control period [s]
        self.n_spindles = act.n_spindles
        self.n_moving = cfg.n_vertebrae - 1
        n_c = len(design.cable_names)
        self.friction = cfg.eyelet_friction
        b0 = self.batches[0]
        # The nominal spring constant of every cable [N/m]: the spine config's, per kind or cable where it sets them.
        self._stiffness = np.broadcast_to(design.forward.stiffness, (n_c,)).astype(float)
        self.hardware = Hardware(
            np.repeat(act.G[None], N, axis=0),
            np.repeat(self._stiffness[None], N, axis=0),
            np.full((N, n_c), float(cfg.damping)),
            np.ones((N, self.n_moving)),
            np.full((N, b0.n_eyelets if b0._pieces else 0), float(self.friction)),
        )
        self.phi = np.zeros((N, self.n_spindles))  # [rad] spindle angles
        self.motor_torque = np.zeros((N, self.n_spindles))  # [N m] each spindle's load torque at the current state
        self.motor = design.layout.motor
        self._one = len(self.batches) == 1
        self._travel = act.travel
        self._h = ph.model.opt.timestep  # [s]
        # The actuation delay of each spine [timesteps] and the commands [rad/s] of the periods it reaches back.
        self.delay_s = delay
        self.delay = np.full(N, int(round(delay / self._h)))
        self._delayed = bool(delay) or bool(randomization.actuation_delay)
        most = int(round((delay + randomization.actuation_delay) / self._h)) // self.n_substeps + 2
        self._history = np.zeros((most, N, self.n_spindles)) if self._delayed else None
        if self._one:  # views of the one model's data, looked up once (MuJoCo's arrays never move)
            b = self.batches[0]
            self._views = (b.T, b.tip_poses(), (b.qpos, b.qvel))
        self._single = self._one and N == 1
        self._tip_single = (self.batches[0].xmat[0, -1], self.batches[0].xpos[0, -1]) if self._single else None

    def physics(self, i: int = 0) -> SpinePhysics:
        """The named MuJoCo accessors of spine i (`SpinePhysics`; stepping it steps its whole model)."""
        return self._physics[i]

    def close(self) -> None:
        """Stop the threads (a closed plant steps on one thread)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # --- hardware ---
    def draw_hardware(self, i: int, rng: np.random.Generator) -> Hardware:
        """Draw spine i's hardware for its episode (gear ratios, K, damping, masses) from the spreads, load it into
        the physics, and return it (`Hardware.spine`)."""
        r = self.randomization
        s, ph, hw = self.design.spine_cfg, self._physics[i], self.hardware
        n_c = ph.n_cables
        G = self.design.actuation.G
        hw.G[i] = G * (1.0 + rng.uniform(-r.gear_ratio_error, r.gear_ratio_error, G.shape)) if r.gear_ratio_error else G
        hw.stiffness[i] = (
            self._stiffness * (1.0 + rng.uniform(-r.stiffness_spread, r.stiffness_spread, n_c))
            if r.stiffness_spread
            else self._stiffness
        )
        hw.damping[i] = (
            s.damping * (1.0 + rng.uniform(-r.damping_spread, r.damping_spread, n_c)) if r.damping_spread else s.damping
        )
        n_move = self.n_moving
        hw.mass_scale[i] = 1.0 + rng.uniform(-r.mass_spread, r.mass_spread, n_move) if r.mass_spread else 1.0
        ph.set_cable_stiffness(hw.stiffness[i])
        ph.set_cable_damping(hw.damping[i])
        ph.set_vertebra_masses(hw.mass_scale[i])
        if hw.friction.shape[1] and r.eyelet_friction_spread:
            n_e = hw.friction.shape[1]
            hw.friction[i] = self.friction * (
                1.0 + rng.uniform(-r.eyelet_friction_spread, r.eyelet_friction_spread, n_e)
            )
            ph.batch.mu[ph.index] = hw.friction[i]
        if self._delayed:
            extra = rng.uniform(0.0, r.actuation_delay) if r.actuation_delay else 0.0
            self.delay[i] = int(round((self.delay_s + extra) / self._h))
            self._history[:, i] = 0.0  # the commands before the episode: none
        return hw.spine(i)

    def hardware_rest_lengths(self, i: int, phi: np.ndarray) -> np.ndarray:
        """Rest lengths [m] that spine i's hardware (with its gear ratio error) gives at `phi` [rad]."""
        return self.design.actuation.rest_lengths(phi, self.hardware.G[i])

    def reset(self, i: int, rng: np.random.Generator, start: np.ndarray | None = None) -> None:
        """Draw spine i's hardware and place it at rest in equilibrium: upright with the spindles at 0 (`start`
        None), or with the spindles at the least-squares fit of the exact IK rest lengths of the pose family
        pose `start` (theta_x, theta_y, psi) [rad per gap]."""
        d = self.design
        hw = self.draw_hardware(i, rng)
        ph = self._physics[i]
        ph.reset(forward=False)  # set_vertebra_poses below runs the forward pass
        if start is None:
            self.phi[i] = 0.0
            init = d.neutral_pose
        else:
            sol = d.inverse.solve(*start)
            self.phi[i] = d.actuation.fit_angles(sol.rest_lengths)
            init = (sol.R, sol.p)
        rest = self.hardware_rest_lengths(i, self.phi[i])
        ph.set_rest_lengths(rest)
        if start is None and not self.randomization.hardware_varies:
            R, p = init  # the upright exact equilibrium
        else:
            mass = d.spine_cfg.vertebra_masses() * hw.mass_scale
            R, p, _ = d.forward.solve(rest, init=init, stiffness=hw.stiffness, mass=mass)
        ph.set_vertebra_poses(R, p)
        self.motor_torque[i] = self.design.actuation.X * (ph.batch.T_drum[ph.index] @ hw.G)

    def resets_done(self, idx: np.ndarray) -> None:
        """The resets of the spines `idx` are complete (nothing to do here: each wrote its spine's MuJoCo data;
        the warp backend's plant writes them into its device's worlds at once)."""

    # --- stepping ---
    def step(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One control period of every spine: spindle s of spine k is commanded to command[k, s] * max_speed
        [rad/s] (command (N, n_spindles) in [-1, 1]), after the spine's actuation delay; at every timestep the
        drive turns it at that speed as far as its load torque allows (`PeriodDrive`), within its travel, and
        the hardware's rest lengths follow; MuJoCo advances every spine.

        Returns, (N, n_spindles) each: whether a spindle's angle reached a travel limit, and whether its motor
        stalled against its load at some timestep of the period.
        """
        w = command * self.motor.max_speed
        later = switch = None
        if self._delayed:
            w, later, switch = self._delayed_commands(w)
        G, X, n_sub = self.hardware.G, self.design.actuation.X, self.n_substeps
        drives = []
        for k, b in enumerate(self.batches):
            r = slice(self._bounds[k], self._bounds[k + 1])
            drives.append(
                PeriodDrive(
                    self.motor,
                    b.T_drum,
                    b.rest,
                    self.phi[r],
                    w[r],
                    G[r],
                    X,
                    self._travel,
                    self._h,
                    n_sub,
                    None if later is None else later[r],
                    None if switch is None else switch[r],
                    b.wind if b._pieces else None,
                )
            )
        self._advance(drives)
        phi = drives[0].phi if self._one else np.concatenate([d.phi for d in drives])
        self.phi = phi
        at_limit = drives[0].at_limit() if self._one else np.concatenate([d.at_limit() for d in drives])
        stalled = drives[0].stalled if self._one else np.concatenate([d.stalled for d in drives])
        T = self._gather("T_drum")
        # X sum_c G[c, s] T_c, per spine (T at the spindle's end of each cable)
        self.motor_torque = X * (T @ G[0] if self.n == 1 else np.matmul(T[:, None, :], G)[:, 0])
        return at_limit, stalled

    def _delayed_commands(self, w: np.ndarray):
        """The commands [rad/s] the delayed spines follow this period: (at its start, from the switch on, the
        timestep of the switch), from the commands of the last periods."""
        hist = self._history
        hist[1:] = hist[:-1].copy()
        hist[0] = w
        n_sub = self.n_substeps
        periods, switch = self.delay // n_sub, self.delay % n_sub
        rows = np.arange(self.n)
        return hist[periods + 1, rows], hist[periods, rows], switch

    def _advance(self, drives: list[PeriodDrive]) -> None:
        """Every model advances one control period on its thread, its spindles driven at every timestep."""
        n_sub = self.n_substeps
        if self._one:
            self.batches[0].advance(n_sub, drives[0])
            return

        def run(k: int) -> None:
            self.batches[k].advance(n_sub, drives[k])

        if self._pool is None:
            for k in range(len(self.batches)):
                run(k)
        else:
            for f in [self._pool.submit(run, k) for k in range(len(self.batches))]:
                f.result()

    # --- readings (N, ...) ---
    def _gather(self, name: str) -> np.ndarray:
        if self._one:
            return getattr(self.batches[0], name)
        return np.concatenate([getattr(b, name) for b in self.batches])

    def cable_tensions(self) -> np.ndarray:
        """Tension of every cable (N, n_cables) [N] at the current state."""
        return self._views[0] if self._one else self._gather("T")

    def tip_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (N, 3, 3) and centroids (N, 3) [m] of the top vertebrae (base frame: the base is at the
        origin, upright)."""
        if self._one:
            return self._views[1]
        R, p = zip(*(b.tip_poses() for b in self.batches))
        return np.concatenate(R), np.concatenate(p)

    def vertebra_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Free-joint positions (N, n-1, 7) [m, quaternion w x y z] and velocities (N, n-1, 6) [m/s world,
        rad/s vertebra frame] of the moving vertebrae, base frame."""
        return self._views[2] if self._one else (self._gather("qpos"), self._gather("qvel"))

    def diverged(self) -> np.ndarray:
        """(N,) bool: spines whose state is non-finite or huge (MuJoCo's bound; `SpineBatch.diverged`)."""
        if self._one:
            return self.batches[0].diverged()
        return np.concatenate([b.diverged() for b in self.batches])

    def tip_pose(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) and centroid (3,) [m] of spine i's top vertebra (views)."""
        if self._single:
            return self._tip_single
        R, p = self.tip_poses()
        return R[i], p[i]

    def diverged_one(self, i: int) -> bool:
        """Whether spine i diverged (`diverged`)."""
        return self.batches[0].any_diverged() if self._single else bool(self.diverged()[i])

    def rods_touch_one(self, i: int) -> bool:
        """Whether spine i's rods touch (`rods_touch`)."""
        return bool(self.batches[0].data.ncon) if self._single else bool(self.rods_touch()[i])

    def rods_touch(self) -> np.ndarray:
        """(N,) bool: spines whose neighbouring vertebrae's rods touch (MuJoCo has a contact between them)."""
        if self._one:
            return self.batches[0].rods_touch()
        return np.concatenate([b.rods_touch() for b in self.batches])
