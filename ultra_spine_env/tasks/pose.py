"""Set-point tasks: bring the top vertebra to a target pose of the paper's pose family and hold it.

`bend` samples (theta_x, theta_y) with psi = 0; `bend_twist` samples (theta_x, theta_y, psi).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..observation import Entry
from ..plant import Pose, SpineDesign
from ..rotations import log_map_batch
from .base import Task, pose_errors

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


class PoseTask(Task):
    """A target (theta_x, theta_y, psi) [rad per gap] of the pose family, uniform in a workspace box.

    The pose the tip errors are measured against is the reachable one of
    `SpineDesign.reachable_pose` (four spindles cannot put the spine exactly in a family pose);
    `info["family_*_error"]` measure against the family pose itself.

    Args:
        design: the nominal spine (for the reachable poses).
        name: "bend" (psi = 0) or "bend_twist".
        theta_max, psi_max: the workspace box [rad per gap].
        success_orientation, success_position: success thresholds [rad], [m].
        weights: reward term weights, by name.
        spindle_correction: observe the tip error mapped to spindle angles (`correction_map`).
        correction_integral: observe that correction's time integral (the env keeps it; `CORRECTION_INTEGRAL`).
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
        spindle_correction: bool = False,
        correction_integral: bool = False,
    ):
        self.name = name
        super().__init__(weights)
        self.design = design
        #: (n_spindles, 6) map of the tip error to a spindle correction at the target (`spindle_correction`,
        #: `correction_integral`), or None.
        self.correction_map: np.ndarray | None = None
        self._spindle_correction = spindle_correction
        self._correction_integral = correction_integral
        self.theta_max = theta_max
        self.psi_max = psi_max if name.endswith("twist") else 0.0
        self.success_orientation = success_orientation
        self.success_position = success_position
        self.target = np.zeros(3)
        self.target_phi = np.zeros(design.n_spindles)
        self.set_target(np.zeros(3))

    def observation_entries(self) -> list[Entry]:
        """The task's part of the observation."""
        n = self.design.n_spindles
        entries = [
            Entry("target", 3, "rad", "target (theta_x, theta_y, psi) per gap"),
            Entry(
                "target_spindle_angles", n, "rad", "the target's nominal spindle angles (what `ik_open_loop` commands)"
            ),
            Entry("tip_rotation_error", 3, "rad", "tip orientation error, rotation vector from the tip to the target"),
            Entry("tip_position_error", 3, "m", "tip position error, target centroid minus tip centroid"),
        ]
        if self._spindle_correction:
            entries.append(Entry("spindle_correction", n, "rad", SPINDLE_CORRECTION))
        if self._correction_integral:
            entries.append(Entry("correction_integral", n, "rad s", CORRECTION_INTEGRAL))
        return entries

    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        """A start pose (theta_x, theta_y, psi) [rad per gap] of reset option start="ik": uniform in the box."""
        return PoseTask.sample_target(self, rng)

    def sample_target(self, rng: np.random.Generator) -> np.ndarray:
        """A target (theta_x, theta_y, psi) [rad per gap], uniform in the workspace box."""
        theta = rng.uniform(-self.theta_max, self.theta_max, size=2)
        psi = rng.uniform(-self.psi_max, self.psi_max) if self.psi_max > 0 else 0.0
        return np.array([theta[0], theta[1], psi])

    def parse_target(self, target) -> np.ndarray:
        """Reset option `target`: (theta_x, theta_y[, psi]) [rad per gap] as 3 angles; ValueError otherwise."""
        t = np.asarray(target, dtype=float).ravel()
        if t.shape not in ((2,), (3,)) or not np.all(np.isfinite(t)):
            raise ValueError(f"reset option 'target' must be 2 or 3 finite angles [rad], got {target!r}")
        return np.append(t, 0.0) if t.shape == (2,) else t

    def set_target(self, target: np.ndarray) -> None:
        """Make `target` (theta_x, theta_y, psi) [rad per gap] the episode's target."""
        self.target = np.asarray(target, dtype=float)
        self.family_pose: Pose = self.design.family_pose(self.target)
        self.target_phi, self.target_pose = self.design.reachable_pose(self.target, self.family_pose)
        if self._spindle_correction or self._correction_integral:
            self.correction_map = self.design.tip_correction_map(self.target_phi, self.target_pose)
        (Rt, pt), (Rf, pf) = self.target_pose, self.family_pose
        self._refs = (np.stack([Rt[-1], Rf[-1]]), np.stack([pt[-1], pf[-1]]), [pt[-1].tolist(), pf[-1].tolist()])

    def tip_errors(self, R_tip: np.ndarray, p_tip: np.ndarray) -> list[tuple]:
        """[(angle [rad], distance [m], rotation vector + position difference as 6 floats) against the
        target pose, the same against the family pose]."""
        return pose_errors(R_tip, p_tip, self._refs)

    def is_success(self, orientation_error: float, position_error: float) -> bool:
        """Both tip errors under the success thresholds."""
        return orientation_error < self.success_orientation and position_error < self.success_position


class PoseTaskBatch:
    """The `PoseTask`s of a vector env's spines, stacked: their targets, target spindle angles and reference
    tip poses, and the tip errors and success of all of them at once (numpy over the batch)."""

    def __init__(self, tasks: list[PoseTask]):
        self.tasks = tasks
        t0 = tasks[0]
        N, s = len(tasks), t0.design.n_spindles
        self.success_orientation, self.success_position = t0.success_orientation, t0.success_position
        self.target = np.zeros((N, 3))
        self.target_phi = np.zeros((N, s))
        self.ref_R = np.zeros((N, 2, 3, 3))  # target and family pose of the top vertebra
        self.ref_p = np.zeros((N, 2, 3))
        self.correction_map = np.zeros((N, s, 6)) if t0.correction_map is not None else None
        for i in range(N):
            self.update(i)

    def advance(self, idx: np.ndarray) -> None:
        """The envs `idx` took a step (a set-point does not move)."""

    def update(self, i: int) -> None:
        """Copy spine i's task (after its reset) into the stacked arrays."""
        t = self.tasks[i]
        self.target[i] = t.target
        self.target_phi[i] = t.target_phi
        self.ref_R[i], self.ref_p[i] = t._refs[0], t._refs[1]
        if self.correction_map is not None:
            self.correction_map[i] = t.correction_map

    def tip_errors(self, R_tip: np.ndarray, p_tip: np.ndarray, idx=slice(None)):
        """For tips R (n, 3, 3), p (n, 3) of the spines `idx`: orientation and position errors [rad, m] (n,),
        rotation vector + position difference (n, 6) against the target pose, and the two errors against
        the family pose."""
        E = self.ref_R[idx] @ np.swapaxes(R_tip, -1, -2)[:, None]  # (n, 2, 3, 3): R_ref R_tip^T
        rotvec, angle = log_map_batch(E)
        dpos = self.ref_p[idx] - p_tip[:, None]
        dist = np.sqrt(np.sum(dpos * dpos, axis=-1))
        rot = np.sqrt(np.sum(rotvec * rotvec, axis=-1))
        errors = np.concatenate([rotvec[:, 0], dpos[:, 0]], axis=1)
        return rot[:, 0], dist[:, 0], errors, rot[:, 1], dist[:, 1]

    def is_success(self, orientation_error: np.ndarray, position_error: np.ndarray) -> np.ndarray:
        """Both tip errors under the success thresholds, (n,) bool."""
        return (orientation_error < self.success_orientation) & (position_error < self.success_position)
