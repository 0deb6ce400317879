"""Tracking: follow a moving reference of the pose family with the top vertebra.

The reference (theta_x, theta_y, psi)(t) [rad per gap] spans the episode: `random` (a smooth spline
from upright through waypoints drawn in the workspace, slowed down where its nominal spindle angles
would move faster than `max_speed_fraction` of the spindles' speed) or `bend_and_return` (the fixed
profile of the model-predictive control work on this spine: theta_x rises smoothly to
`bend_amplitude` and returns, theta_x(t) = A sin^2(pi t / T)).

As for the set-point tasks, the pose the tip errors are measured against at time t is the reachable
one: the nominal spine's equilibrium at the least-squares spindle angles of the reference's exact IK
(`SpineDesign.reachable_pose`), computed at knots every `knot_spacing` [s] and interpolated between
them (spindle angles and positions linearly, rotations along the geodesic). Its spindle angles are
the feed-forward command (what `ik_open_loop` drives to); the observation holds them now and at
`preview` instants ahead.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..arrays import NUMPY
from ..design import Pose, SpineDesign
from ..observation import Entry
from ..rotations import exp_map, log_map_batch, mat_to_quat_batch, quat_error_matrix
from .pose import PoseTask

ROTATION_ERROR = "rotation vector from the tip to the reference's"
POSITION_ERROR = "the reference's tip centroid minus the tip's"


class TrackTask(PoseTask):
    """A reference trajectory to follow (module docstring); reward terms, success and the tip errors are
    `PoseTask`'s, against the reference at the current step.

    Args:
        design, args, kwargs: as for `PoseTask` (name "track", psi = 0, or "track_twist"; theta_max, psi_max: the
            workspace box of the random references [rad per gap]; the success thresholds, the reward's weights, N
            and the episode's length).
        control_dt: the control period [s]; steps: the reference's length in control periods (the episode's).
        reference: the reference's profile, waypoints, bend amplitude, largest speed, knot spacing [s] and preview
            times [s] (an `env_config.TrackConfig`; module docstring).
    """

    tracks = True

    def __init__(
        self,
        design: SpineDesign,
        *args: Any,
        control_dt: float,
        steps: int,
        reference: Any,
        n_spines: int = 1,
        xp: Any = NUMPY,
        **kwargs: Any,
    ):
        self.xp = xp
        self.control_dt, self.steps = control_dt, steps
        self.profile, self.waypoints = reference.profile, reference.waypoints
        self.bend_amplitude, self.max_speed_fraction = reference.bend_amplitude, reference.max_speed_fraction
        self.knot_spacing = reference.knot_spacing
        self.preview_times = tuple(reference.preview)
        self._offsets = [int(round(t / control_dt)) for t in self.preview_times]
        self.design = design
        # d(nominal spindle angles)/d(theta_x, theta_y, psi) at upright, to estimate a reference's speed.
        h = 1e-3
        self._phi_per_theta = np.stack(
            [(self._phi_of(h * np.eye(3)[j]) - self._phi_of(-h * np.eye(3)[j])) / (2 * h) for j in range(3)], axis=1
        )
        N, s = n_spines, design.n_spindles
        S = steps + 1 + max(self._offsets, default=0)  # per step, past the end by the longest preview
        self.ref_theta = xp.zeros((N, S, 3))  # [rad per gap] each spine's reference at every step
        self.ref_phi = xp.zeros((N, S, s))  # [rad] its nominal spindle angles (the feed-forward command)
        self.ref_preview = xp.zeros((N, S, s * len(self.preview_times)))
        self.refs_E = xp.zeros((N, S, 2, 4, 4))  # the reachable and the family pose's top vertebra (quat_error_matrix)
        self.refs_p = xp.zeros((N, S, 2, 3))
        self.waypoints_value: list[np.ndarray] = [np.zeros((0, 3))] * N
        self.reference_scale = np.ones(N)
        self._knots: list = [None] * N  # (knot times, reachable poses, family poses) per spine
        super().__init__(design, *args, n_spines=n_spines, xp=xp, **kwargs)

    per_spine = PoseTask.per_spine + (
        "ref_theta",
        "ref_phi",
        "ref_preview",
        "refs_E",
        "refs_p",
        "reference_scale",
        "waypoints_value",
        "_knots",
    )

    def observation_entries(self) -> list[Entry]:
        n = self.design.n_spindles
        return [
            Entry("target", 3, "rad", "the reference (theta_x, theta_y, psi) per gap now", lambda q: q.target),
            Entry(
                "target_spindle_angles",
                n,
                "rad",
                "the reference's nominal spindle angles now (feed-forward)",
                lambda q: q.target_phi,
            ),
            Entry(
                "preview_spindle_angles",
                n * len(self.preview_times),
                "rad",
                f"the reference's nominal spindle angles {', '.join(f'{t:g}' for t in self.preview_times)} s ahead",
                lambda q: q.preview,
            ),
            *self._error_entries(ROTATION_ERROR, POSITION_ERROR),
        ]

    # --- the reference ---
    def sample_target(self, rng: np.random.Generator) -> np.ndarray:
        """The reference's waypoints (waypoints, 3) [rad per gap] (none for `bend_and_return`)."""
        if self.profile == "bend_and_return":
            return np.zeros((0, 3))
        theta = rng.uniform(-self.theta_max, self.theta_max, size=(self.waypoints, 2))
        psi = rng.uniform(-self.psi_max, self.psi_max, size=(self.waypoints, 1)) if self.psi_max > 0 else None
        return np.hstack([theta, psi if psi is not None else np.zeros((self.waypoints, 1))])

    def parse_target(self, target) -> np.ndarray:
        """Reset option `target`: the reference's waypoints, (k, 2) or (k, 3) [rad per gap]; ValueError otherwise."""
        try:
            w = np.asarray(target, dtype=float)
        except (TypeError, ValueError):
            w = np.zeros((0, 0, 0))
        w = w.reshape(1, -1) if w.ndim == 1 else w
        if w.ndim != 2 or w.shape[1] not in (2, 3) or not np.all(np.isfinite(w)):
            raise ValueError(
                f"reset option 'target' of a tracking task: waypoints (k, 2) or (k, 3) [rad], got {target!r}"
            )
        w = np.hstack([w, np.zeros((len(w), 1))]) if w.shape[1] == 2 else w
        self.check_in_workspace(w, "reset option 'target' (waypoints)")
        return w

    def reference(self, t: np.ndarray, waypoints: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """The reference (len(t), 3) [rad per gap] at times `t` [s], amplitudes scaled by `scale`."""
        T = self.steps * self.control_dt
        t = np.clip(np.asarray(t, dtype=float), 0.0, T)
        if self.profile == "bend_and_return" or len(waypoints) == 0:
            out = np.zeros((len(t), 3))
            out[:, 0] = self.bend_amplitude * np.sin(np.pi * t / T) ** 2
            return scale * out
        from scipy.interpolate import CubicSpline

        knots = np.linspace(0.0, T, len(waypoints) + 1)
        spline = CubicSpline(knots, np.vstack([np.zeros(3), waypoints]), bc_type="clamped")
        return scale * spline(t)

    def reset(self, i: int, target: np.ndarray) -> None:
        """Build spine i's reference from waypoints (`sample_target`) and go to its start."""
        waypoints = np.asarray(target, dtype=float).reshape(-1, 3)
        self.waypoints_value[i] = waypoints
        d, dt = self.design, self.control_dt
        T = self.steps * dt
        t_knots = np.arange(0.0, T + 1e-9, self.knot_spacing)
        if t_knots[-1] < T - 1e-9:
            t_knots = np.append(t_knots, T)
        # Slow a reference down (scale its amplitude) until its nominal spindle angles move at most
        # max_speed_fraction of max_speed: estimated through the map's linearisation at upright, checked
        # on the spline through the solved knots (and solved again, up to 3 times, where that was off by 2 %).
        limit = self.max_speed_fraction * d.max_speed
        fine = np.linspace(0.0, T, 201)
        lin = self.reference(fine, waypoints) @ self._phi_per_theta.T
        speed = np.max(np.abs(np.diff(lin, axis=0))) / (fine[1] - fine[0])
        scale = min(1.0, limit / speed) if speed > 0 else 1.0
        n = self.ref_theta.shape[1]
        t = np.minimum(np.arange(n) * dt, T)
        for attempt in range(4):
            theta = self.reference(t_knots, waypoints, scale)
            phi, poses, families = self._knots_of(theta)
            ref_phi = _interp(t, t_knots, phi)
            speed = np.max(np.abs(np.diff(ref_phi, axis=0))) / dt
            if speed <= limit * 1.02 or attempt == 3:
                break
            scale *= 0.98 * limit / speed
        xp = self.xp
        self.reference_scale[i] = scale
        self.ref_theta[i] = xp.asarray(self.reference(t, waypoints, scale))
        self.ref_phi[i] = xp.asarray(ref_phi)
        (R, p), (FR, Fp) = _interp_poses(t, t_knots, poses), _interp_poses(t, t_knots, families)
        self.refs_E[i, :, 0] = xp.asarray(quat_error_matrix(mat_to_quat_batch(R[:, -1])))
        self.refs_E[i, :, 1] = xp.asarray(quat_error_matrix(mat_to_quat_batch(FR[:, -1])))
        self.refs_p[i, :, 0], self.refs_p[i, :, 1] = xp.asarray(p[:, -1]), xp.asarray(Fp[:, -1])
        preview = np.concatenate([ref_phi[np.minimum(np.arange(n) + k, n - 1)] for k in self._offsets], 1)
        self.ref_preview[i] = xp.asarray(preview)
        self._knots[i] = (t_knots, poses, families)

    def _phi_of(self, theta: np.ndarray) -> np.ndarray:
        d = self.design
        return d.actuation.fit_angles(d.inverse.solve_pose(*d.family_pose(theta)).rest_lengths)

    def _knots_of(self, theta: np.ndarray):
        """Nominal spindle angles (k, s), reachable poses and family poses (R (k, n, 3, 3), p (k, n, 3)) of the
        references `theta` (k, 3), each equilibrium started from the previous one."""
        d = self.design
        phis, Rs, ps, FR, Fp = [], [], [], [], []
        init = d.neutral_pose
        for th in theta:
            family = d.family_pose(th)
            sol = d.inverse.solve_pose(*family)
            phi = d.actuation.fit_angles(sol.rest_lengths)
            R, p = d.equilibrium(phi, init=init if init is not None else (sol.R, sol.p))
            init = (R, p)
            phis.append(phi)
            Rs.append(R)
            ps.append(p)
            FR.append(family[0])
            Fp.append(family[1])
        return np.array(phis), (np.array(Rs), np.array(ps)), (np.array(FR), np.array(Fp))

    def _rows(self, idx, steps):
        """The rows of the spines `idx` (None: all) and their steps along the reference (held at its end)."""
        xp = self.xp
        rows = xp.arange(self.ref_theta.shape[0]) if idx is None else xp.asarray(idx)
        return rows, xp.minimum(steps, self.ref_theta.shape[1] - 1)

    def current(self, idx=None, steps=None) -> tuple[Any, Any]:
        """(the references at control steps `steps` (n, 3) [rad per gap], their nominal spindle angles (n,
        n_spindles) [rad])."""
        rows, k = self._rows(idx, steps)
        return self.ref_theta[rows, k], self.ref_phi[rows, k]

    def references(self, idx=None, steps=None) -> tuple[Any, Any]:
        """As `PoseTask.references`, the reference's poses at control steps `steps`."""
        rows, k = self._rows(idx, steps)
        return self.refs_E[rows, k], self.refs_p[rows, k]

    def preview(self, idx=None, steps=None) -> Any:
        """The references' nominal spindle angles `preview_times` ahead of control steps `steps`, (n, n_spindles *
        len(preview_times))."""
        rows, k = self._rows(idx, steps)
        return self.ref_preview[rows, k]

    def quantities(self, q_tip: Any, p_tip: Any, steps: Any, idx=None) -> dict[str, Any]:
        """`PoseTask.quantities`, against the reference at control steps `steps`, with its preview."""
        out = super().quantities(q_tip, p_tip, steps, idx)
        out["preview"] = self.preview(idx, steps)
        return out

    def target_pose(self, i: int = 0, step: int = 0) -> Pose:
        """Spine i's reference pose at control step `step`: every vertebra's (R, p) [m]."""
        t_knots, poses, _ = self._knots[i]
        t = min(step, self.ref_theta.shape[1] - 1) * self.control_dt
        R, p = _interp_poses(np.array([t]), t_knots, poses)
        return R[0], p[0]

    def family_pose(self, i: int = 0, step: int = 0) -> Pose:
        """The pose family pose of spine i's reference at control step `step` (R, p) [m]."""
        t_knots, _, families = self._knots[i]
        t = min(step, self.ref_theta.shape[1] - 1) * self.control_dt
        R, p = _interp_poses(np.array([t]), t_knots, families)
        return R[0], p[0]


def _interp(t: np.ndarray, knots: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Values (k, ...) at `knots` interpolated to times `t` (a cubic spline, not-a-knot)."""
    from scipy.interpolate import CubicSpline

    return CubicSpline(knots, values, axis=0)(t)


def _interp_poses(t: np.ndarray, knots: np.ndarray, poses) -> tuple[np.ndarray, np.ndarray]:
    """Vertebra poses (R (k, n, 3, 3), p (k, n, 3)) at `knots` interpolated to times `t`: positions and the
    rotation vectors of each vertebra's rotation from its first knot, by cubic splines."""
    R, p = poses
    rel, _ = log_map_batch(np.einsum("knij,nlj->knil", R, R[0]))  # log(R_k R_0^T), (k, n, 3)
    R_out = np.einsum("tnij,njk->tnik", exp_map(_interp(t, knots, rel)), R[0])
    return R_out, _interp(t, knots, p)
