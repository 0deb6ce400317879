"""Set-point tasks: bring the top vertebra to a target pose of the paper's pose family and hold it.

`bend` samples (theta_x, theta_y) with psi = 0; `bend_twist` samples (theta_x, theta_y, psi).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..arrays import NUMPY
from ..design import Pose, SpineDesign
from ..observation import Carry, Entry
from ..rotations import mat_to_quat_batch, quat_error_matrix
from .base import Task, tip_errors

SPINDLE_CORRECTION = (
    "the tip error (rotation vector, position difference) mapped to spindle angles by "
    "SpineDesign.tip_correction_map at the target's angles: the nominal model's least-squares correction, "
    "what ik_feedback integrates"
)

#: [success thresholds] the integral of `CORRECTION_INTEGRAL` runs while both tip errors are below this many.
INTEGRAL_GATE = 3.0

CORRECTION_INTEGRAL = (
    "the time integral of spindle_correction since the reset, taken only while both tip errors are within "
    f"{INTEGRAL_GATE:g} times their success thresholds (no wind-up on the way): an integrator state, so that a "
    "policy can remove a steady error that its other inputs cannot tell apart from rest"
)


def _tip_errors(q) -> np.ndarray:
    """The tip's rotation vector and position difference to the target, end to end (n, 6)."""
    return q.tip_errors


class PoseTask(Task):
    """Targets (theta_x, theta_y, psi) [rad per gap] of the pose family, uniform in a workspace box, for N spines.

    The task owns its targets, their success thresholds and what its observation entries hold; every
    per-spine array has a leading axis N (N = 1 for one env). The pose the tip errors are measured against
    is the reachable one of `SpineDesign.reachable_pose` (four spindles cannot put the spine exactly in a
    family pose); `info["family_*_error"]` measure against the family pose itself.

    Args:
        design: the nominal spine (for the reachable poses).
        name: "bend" (psi = 0) or "bend_twist".
        theta_max, psi_max: the workspace box [rad per gap].
        success_orientation, success_position: success thresholds [rad], [m].
        weights: reward term weights, by name.
        n_spines: N.
        spindle_correction: observe the tip error mapped to spindle angles (`correction_map`).
        correction_integral: observe that correction's time integral (`CORRECTION_INTEGRAL`), a carried entry.
        episode_steps: the episode's length in control steps (truncation; None: no end).
        xp: the array namespace of the per-spine state (`ultra_spine_env.arrays`: numpy, or torch on the warp
            backend's device); a reset's statics run in numpy on the host and write their rows into it.
    """

    name = "pose"

    def __init__(
        self,
        design: SpineDesign,
        name: str,
        theta_max: float,
        psi_max: float,
        success_orientation: float,
        success_position: float,
        weights: Mapping[str, float],
        n_spines: int = 1,
        spindle_correction: bool = False,
        correction_integral: bool = False,
        episode_steps: int | None = None,
        xp: Any = NUMPY,
    ):
        self.xp = xp
        self.name = name
        super().__init__(weights, episode_steps)
        self.design = design
        self.n = N = n_spines
        s = design.n_spindles
        self.spindle_correction = spindle_correction
        self.correction_integral = correction_integral
        self.theta_max = theta_max
        self.psi_max = psi_max if name.endswith("twist") else 0.0
        self.success_orientation = success_orientation
        self.success_position = success_position
        self._thresholds = (xp.asarray(success_orientation), xp.asarray(success_position))  # 0-d: quicker
        #: The divisors of the tip errors in threshold units: success_orientation [rad] x 3, success_position [m] x 3.
        self.error_scales = np.array([success_orientation] * 3 + [success_position] * 3)
        #: The orientation [rad] and position [m] errors below which `correction_integral` integrates.
        self.integral_gate = (INTEGRAL_GATE * success_orientation, INTEGRAL_GATE * success_position)
        self.target = xp.zeros((N, 3))  # [rad per gap]
        self.target_phi = xp.zeros((N, s))  # [rad] the targets' nominal spindle angles
        self.ref_E = xp.zeros((N, 2, 4, 4))  # the target's and the family pose's top vertebra (quat_error_matrix)
        self.ref_p = xp.zeros((N, 2, 3))  # [m]
        #: (N, n_spindles, 6) map of the tip error to a spindle correction at each target, or None.
        self.correction_map = xp.zeros((N, s, 6)) if spindle_correction or correction_integral else None
        self._poses: list[tuple[Pose, Pose]] = [None] * N  # (target pose, family pose) per spine
        self.reset(0, np.zeros((1, 3)) if self.tracks else np.zeros(3))
        for name in self.per_spine:  # every spine starts as the first (upright), until its reset
            value = getattr(self, name)
            if isinstance(value, list):
                value[1:] = [value[0]] * (N - 1)
            elif value is not None:
                value[1:] = value[0]

    #: The attributes that hold one row or item per spine (every spine starts as the first, until its reset).
    per_spine = ("target", "target_phi", "ref_E", "ref_p", "correction_map", "_poses")

    def observation_entries(self) -> list[Entry]:
        """The task's part of the observation, each entry with its value (`ultra_spine_env.core`)."""
        n = self.design.n_spindles
        entries = [
            Entry("target", 3, "rad", "target (theta_x, theta_y, psi) per gap", lambda q: q.target, per_episode=True),
            Entry(
                "target_spindle_angles",
                n,
                "rad",
                "the target's nominal spindle angles (what `ik_open_loop` commands)",
                lambda q: q.target_phi,
                per_episode=True,
            ),
            *self._error_entries(),
        ]
        if self.spindle_correction:
            entries.append(Entry("spindle_correction", n, "rad", SPINDLE_CORRECTION, lambda q: q.correction))
        if self.correction_integral:
            gate_rot, gate_pos = self.integral_gate
            xp = self.xp

            def integrate(q, before):
                """Add correction * dt [rad s] to the integrals of the spines past their first step and within the
                gate (`INTEGRAL_GATE`)."""
                on = (q.steps > 0) & (q.orientation_error < gate_rot) & (q.position_error < gate_pos)
                return xp.where(xp.reshape(on, (-1, 1)), before + q.correction * q.dt, before)

            carry = Carry(lambda q: xp.zeros((q.n, n)), integrate)
            entries.append(
                Entry("correction_integral", n, "rad s", CORRECTION_INTEGRAL, _carried("correction_integral"),
                      carry=carry)
            )  # fmt: skip
        return entries

    def _error_entries(
        self,
        rotation: str = "tip orientation error, rotation vector from the tip to the target",
        position: str = "tip position error, target centroid minus tip centroid",
    ) -> list[Entry]:
        """The tip's errors against the target (or reference) now, written as one block: `rotation`, `position` are
        their docs."""
        return [
            Entry("tip_rotation_error", 3, "rad", rotation, _tip_errors, span=2),  # both error entries, end to end
            Entry("tip_position_error", 3, "m", position),
        ]

    # --- targets ---
    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        """A start pose (theta_x, theta_y, psi) [rad per gap] of reset option start="ik": uniform in the box."""
        return PoseTask.sample_target(self, rng)

    def sample_target(self, rng: np.random.Generator) -> np.ndarray:
        """A target (theta_x, theta_y, psi) [rad per gap], uniform in the workspace box."""
        theta = rng.uniform(-self.theta_max, self.theta_max, size=2)
        psi = rng.uniform(-self.psi_max, self.psi_max) if self.psi_max > 0 else 0.0
        return np.array([theta[0], theta[1], psi])

    def parse_target(self, target) -> np.ndarray:
        """Reset option `target`: (theta_x, theta_y[, psi]) [rad per gap] as 3 angles, inside the workspace box;
        ValueError otherwise, naming the bound."""
        try:
            t = np.asarray(target, dtype=float).ravel()
        except (TypeError, ValueError):
            t = np.zeros(0)
        if t.shape not in ((2,), (3,)) or not np.all(np.isfinite(t)):
            raise ValueError(f"reset option 'target' must be 2 or 3 finite angles [rad], got {target!r}")
        t = np.append(t, 0.0) if t.shape == (2,) else t
        self.check_in_workspace(t, "reset option 'target'")
        return t

    def check_in_workspace(self, angles: np.ndarray, what: str) -> None:
        """ValueError unless every (theta_x, theta_y, psi) row of `angles` [rad per gap] is inside the workspace box
        (|theta| <= theta_max, |psi| <= psi_max; psi 0 for the bend tasks), naming the bound."""
        a = np.atleast_2d(angles)
        tol = 1e-12
        if np.abs(a[:, :2]).max(initial=0.0) > self.theta_max + tol:
            raise ValueError(
                f"{what} {np.round(angles, 4).tolist()}: |theta_x|, |theta_y| must be <= {self.theta_max:g} rad "
                f"per gap (the {self.name} workspace, workspace.theta_max)"
            )
        if np.abs(a[:, 2]).max(initial=0.0) > self.psi_max + tol:
            if self.psi_max == 0:
                raise ValueError(
                    f"{what} {np.round(angles, 4).tolist()}: psi must be 0, a bend task has no twist (BendTwist and "
                    "TrackTwist have)"
                )
            raise ValueError(
                f"{what} {np.round(angles, 4).tolist()}: |psi| must be <= {self.psi_max:g} rad per gap (the "
                f"{self.name} workspace, workspace.psi_max)"
            )

    def reset(self, i: int, target: np.ndarray) -> None:
        """Make `target` (theta_x, theta_y, psi) [rad per gap] spine i's target, and start its episode."""
        d, xp = self.design, self.xp
        target = np.asarray(target, dtype=float)
        family = d.family_pose(target)
        phi, pose = d.reachable_pose(target, family)
        self.target[i], self.target_phi[i] = xp.asarray(target), xp.asarray(phi)
        self._poses[i] = (pose, family)
        if self.correction_map is not None:
            self.correction_map[i] = xp.asarray(d.tip_correction_map(phi, pose))
        (Rt, pt), (Rf, pf) = pose, family
        self.ref_E[i] = xp.asarray(quat_error_matrix(mat_to_quat_batch(np.array((Rt[-1], Rf[-1])))))
        self.ref_p[i] = xp.asarray(np.array((pt[-1], pf[-1])))

    def target_pose(self, i: int = 0, step: int = 0) -> Pose:
        """Spine i's target pose at control step `step` of its episode: every vertebra's (R, p) [m] (the reachable
        pose of its target; a set-point's at every step)."""
        return self._poses[i][0]

    def family_pose(self, i: int = 0, step: int = 0) -> Pose:
        """The pose family pose of spine i's target (R, p) [m] at control step `step`."""
        return self._poses[i][1]

    # --- what a step reads (spines `idx`; None: all) ---
    def current(self, idx=None, steps=None) -> tuple[Any, Any]:
        """(targets (n, 3) [rad per gap], their nominal spindle angles (n, n_spindles) [rad]) at control steps
        `steps` (n,) of the episodes (a set-point's at every step)."""
        if idx is None:
            return self.target, self.target_phi
        return self.target[idx], self.target_phi[idx]

    def references(self, idx=None, steps=None) -> tuple[Any, Any]:
        """The top vertebra's poses to measure the tip against at control steps `steps`, of the target pose and the
        family pose: their `rotations.quat_error_matrix` (n, 2, 4, 4) and centroids (n, 2, 3) [m]."""
        if idx is None:
            return self.ref_E, self.ref_p
        return self.ref_E[idx], self.ref_p[idx]

    def quantities(self, q_tip: Any, p_tip: Any, steps: Any, idx=None) -> dict[str, Any]:
        """The task's part of a step's `StepQuantities` for tips q (n, 4) (quaternions w x y z), p (n, 3) [m] of
        the spines `idx` (None: all) at control steps `steps` (n,) of their episodes: the tip errors against the
        target pose and the family pose (`tasks.base.tip_errors`), success, the targets now and their correction
        maps."""
        ref_E, ref_p = self.references(idx, steps)
        e_rot, e_pos, errors, f_rot, f_pos = tip_errors(q_tip, p_tip, ref_E, ref_p, self.xp)
        target, target_phi = self.current(idx, steps)
        maps = self.correction_map
        return {
            "orientation_error": e_rot,
            "position_error": e_pos,
            "tip_errors": errors,
            "family_orientation_error": f_rot,
            "family_position_error": f_pos,
            "success": self.is_success(e_rot, e_pos),
            "target": target,
            "target_phi": target_phi,
            "correction_map": maps if maps is None or idx is None else maps[idx],
        }

    def is_success(self, orientation_error, position_error):
        """Both tip errors [rad, m] under the success thresholds (elementwise)."""
        rot, pos = self._thresholds
        return (orientation_error < rot) & (position_error < pos)


def _carried(name: str):
    """An entry's value that is its carried state after the step (`observation.Carry`)."""
    return lambda q: q.carried[name]
