"""The oracle of an episode: the best any controller could do on that episode's hardware.

Per episode (after its reset has drawn the hardware: gear ratios, springs, masses):
- `phi`: the static spindle angles that bring *that* hardware's top vertebra closest to the target pose
  (least squares over the angles, each error over its success threshold, through forward statics of
  the hardware itself; Levenberg-Marquardt from the nominal target angles);
- `reachable`: whether that best static pose meets the success thresholds;
- `travel_time`: the least time the spindles need to get there, max |phi - phi_start| / max_speed [s].

No controller can settle within the thresholds on an unreachable episode, nor sooner than the travel
time: the evaluation reports success over the reachable episodes and the settling time in excess of
the travel bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.rotations import log_map

#: Largest change of a spindle angle per iteration [rad]: each trial stays near the last equilibrium.
MAX_STEP = 0.1


@dataclass(frozen=True)
class Oracle:
    """The oracle of one episode (module docstring). Errors [rad, m], angles [rad], time [s]."""

    phi: tuple[float, ...]
    orientation_error: float
    position_error: float
    reachable: bool
    travel_time: float

    def to_dict(self) -> dict:
        return {
            "phi_rad": list(self.phi),
            "orientation_error_rad": self.orientation_error,
            "position_error_m": self.position_error,
            "reachable": self.reachable,
            "travel_time_s": self.travel_time,
        }


def episode_oracle(env: gym.Env, iterations: int = 30, spine: int = 0) -> Oracle:
    """The oracle of the episode that `env` (a gym env, possibly wrapped, or a vector env) has just been reset to
    (of its spine `spine`)."""
    u = env.unwrapped
    design, plant, task = u.design, u.plant, u.task
    hw = plant.hardware.spine(spine)
    mass = design.spine_cfg.vertebra_masses() * hw.mass_scale
    target_pose = task.target_pose(spine)
    R_t, p_t = target_pose[0][-1], target_pose[1][-1]
    scale = task.error_scales
    travel = design.actuation.travel
    phi0 = plant.phi[spine].copy()

    fs, act = design.forward, design.actuation
    dL0_dphi = -act.X * hw.G  # (n_cables, n_spindles)
    n_move = plant.n_moving
    # Each cable's rest-length offset [m], where the hardware has them (a pinned robot's; none drawn today).
    offsets = getattr(plant.hardware, "rest_offset", None)
    offset = 0.0 if offsets is None else np.asarray(offsets)[spine]

    def rest(phi: np.ndarray) -> np.ndarray:
        return act.rest_lengths(phi, hw.G) + offset

    def solve(phi: np.ndarray, init, weights: np.ndarray, continuation: bool = False):
        """(weighted residual, equilibrium pose) at `phi`, or (None, None) without an equilibrium near `init`."""
        try:
            R, p, _ = fs.solve(rest(phi), init=init, stiffness=hw.stiffness, mass=mass, continuation=continuation)
        except ForwardStaticsError:
            return None, None
        return np.concatenate([log_map(R_t @ R[-1].T), p_t - p[-1]]) * weights, (R, p)

    def jacobian(phi: np.ndarray, pose, weights: np.ndarray) -> np.ndarray:
        """d(residual)/d(phi) from the forward statics' sensitivity (the rotation error's to first order)."""
        S = fs.sensitivity(*pose, rest(phi), hw.stiffness, mass)
        tip = S[6 * (n_move - 1) : 6 * n_move] @ dL0_dphi  # (dp, dr) of the top vertebra per spindle
        return -np.concatenate([tip[3:], tip[:3]]) * weights[:, None]

    def least_squares(phi: np.ndarray, r: np.ndarray, pose, weights: np.ndarray):
        """Levenberg-Marquardt from `phi` on the residual weighted by `weights`: (phi, residual, pose)."""
        lam = 1e-6
        for _ in range(iterations):
            J = jacobian(phi, pose, weights)
            accepted = False
            for _ in range(10):  # raise the damping until the step helps
                step = np.linalg.solve(J.T @ J + lam * np.eye(len(phi)), -J.T @ r)
                step *= min(1.0, MAX_STEP / max(np.max(np.abs(step)), 1e-12))
                for _ in range(4):  # no equilibrium near the last one: a shorter step
                    trial = np.clip(phi + step, travel[:, 0], travel[:, 1])
                    rt, pt = solve(trial, pose, weights)
                    if rt is not None:
                        break
                    step = step / 2.0
                if rt is not None and rt @ rt < r @ r:
                    phi, r, pose, lam, accepted = trial, rt, pt, max(lam / 3.0, 1e-9), True
                    break
                lam = max(lam * 10.0, 1e-4)
            if not accepted or np.max(np.abs(step)) < 1e-6:
                break  # a minimum
        return phi, r, pose

    def errors(r: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
        return float(np.linalg.norm(r[:3] / weights[:3])), float(np.linalg.norm(r[3:] / weights[3:]))

    phi = np.clip(task.target_phi[spine].copy(), travel[:, 0], travel[:, 1])
    r, pose = solve(phi, target_pose, 1.0 / scale, continuation=True)
    if r is None:
        phi = phi0.copy()
        r, pose = solve(phi, None, 1.0 / scale, continuation=True)
    if r is None:
        return Oracle(tuple(phi0.tolist()), math.nan, math.nan, False, 0.0)
    phi, r, pose = least_squares(phi, r, pose, 1.0 / scale)
    rot, pos = errors(r, 1.0 / scale)
    reachable = task.is_success(rot, pos)
    # The least-squares angles miss a threshold: weigh that error more, in case other angles meet both.
    for w_rot, w_pos in ((1.0, 2.0), (1.0, 4.0), (2.0, 1.0), (4.0, 1.0)):
        if reachable:
            break
        weights = np.array([w_rot] * 3 + [w_pos] * 3) / scale
        r_w, pose_w = solve(phi, pose, weights)
        if r_w is None:
            continue
        phi_w, r_w, pose_w = least_squares(phi, r_w, pose_w, weights)
        rot_w, pos_w = errors(r_w, weights)
        if task.is_success(rot_w, pos_w):
            phi, rot, pos, reachable = phi_w, rot_w, pos_w, True
    travel_time = float(np.max(np.abs(phi - phi0))) / design.max_speed
    return Oracle(tuple(float(x) for x in phi), rot, pos, bool(reachable), travel_time)
