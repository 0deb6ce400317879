"""The nominal spine: what a model-based controller knows, and no MuJoCo.

`SpineDesign` is the robot as designed (spine config, cable model, spindle layout) with its statics and
actuation: the exact inverse statics of any pose of the pose family, forward statics, the reachable target
poses, the tip Jacobian and the feedback law's correction map, the sway modes. Cheap to share: controllers,
wrappers and envs built for the same config use one object (`design_of`).
"""

from __future__ import annotations

import numpy as np

from .actuation import Actuation, ActuationLayout, load_layout
from .config import SpineConfig, load_spine_config
from .errors import ConfigError, ForwardStaticsError, InfeasibleStatics
from .geometry import pose_family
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
        J, Gc, taut = self.forward.linearization(*pose, self.actuation.rest_lengths(phi))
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
