"""The paper's two spindle layouts side by side (§4's column spindles on the base, §5.4's prototype with its
spindles on vertebrae 1 and 3), and what the rated springs can hold.

- `needed_ratios`: for each spindle, the gear ratios its cables would need to follow the exact inverse statics
  to a workspace edge, elongating and contracting (the paper's Tables 1-2 for any layout), beside the ratios
  its drums have.
- `open_loop_errors`: `ik_open_loop` (the spindle angles that best fit the IK rest lengths through the fixed
  ratios) at the workspace's corners, in the env of that layout with exact hardware: the error the ratios
  alone leave.
- `gap_bends`: how one spindle's turn spreads over the gaps (routed cables set a cable's length, not each
  gap's: the gaps a cable spans share its change by their stiffness), the reason a layout's fixed ratios
  miss the pose family's even bend.
- `holding_torques`: the torque each spindle holds at those corners [N m], X sum_c G[c, s] T_c with the exact
  IK's tensions, against the motor's limit.
- `rated_springs`: over a grid of the workspace, the smallest rating [N] every cable would need to hold the
  pose (`InverseStatics.least_peak_tension`), with the model's pretension and with cables just taut, and
  the share of the grid the config's springs hold.

Vertebra 0 is the fixed base (the paper's first vertebra). Angles [rad per gap], lengths [m], forces [N],
torques [N m].
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from ultra_spine_env.design import SpineDesign
from ultra_spine_env.errors import InfeasibleStatics

LAYOUTS = ("columns", "prototype")
#: Bend's workspace: |theta_x|, |theta_y| <= 0.15 rad per gap.
THETA_MAX = 0.15
ENV_ID = "UltraSpine/Bend-v3"


def corner_poses(theta_max: float = THETA_MAX) -> list[tuple[float, float]]:
    """The workspace's edges and corners: (theta_x, theta_y) at +-theta_max on each axis and on both [rad]."""
    t = theta_max
    return [(t, 0.0), (-t, 0.0), (0.0, t), (0.0, -t), (t, t), (t, -t), (-t, t), (-t, -t)]


def _design(spine: str, layout: str) -> SpineDesign:
    return SpineDesign(spine, "routed", layout)


def needed_ratios(design: SpineDesign, theta_max: float = THETA_MAX) -> list[dict]:
    """Per spindle: its drums' ratios and the ratios its cables need at the workspace's edge.

    A spindle at angle phi shortens cable c by X G[c, s] phi. At an axis pose (theta on x or y) the exact IK
    asks cable c to shorten by d_c; the ratios that would follow it are d_c over the first winding's d,
    times that winding's ratio (the paper's "each change over the 1-2 change"). Of the four axis poses, the
    one that lengthens the spindle's cables most is its elongating side, the one that shortens them most its
    contracting side.
    """
    act = design.actuation
    neutral = act.neutral_rest_lengths
    poses = corner_poses(theta_max)[:4]
    shortening = {p: (neutral - design.inverse.solve(p[0], p[1], 0.0).rest_lengths) / act.X for p in poses}
    out = []
    for s, spindle in enumerate(design.layout.spindles):
        wound = np.flatnonzero(act.G[:, s])
        had = act.G[wound, s]
        total = {p: float(np.sum(d[wound])) for p, d in shortening.items()}
        sides = {"elongating": min(total, key=total.get), "contracting": max(total, key=total.get)}
        row = {
            "spindle": spindle.name,
            "vertebra": spindle.vertebra,
            "cables": [design.cable_names[c] for c in wound],
            "ratios": had.tolist(),
        }
        for side, pose in sides.items():
            d = shortening[pose][wound]
            row[side] = {"pose_rad": list(pose), "ratios": (had[0] * d / d[0]).tolist()}
        row["largest_mismatch"] = max(
            float(np.max(np.abs(np.asarray(row[side]["ratios"]) / had - 1.0))) for side in sides
        )
        out.append(row)
    return out


def gap_bends(design: SpineDesign, step: float = 0.05) -> list[dict]:
    """Per spindle, each gap's bend per radian of that spindle alone at the upright pose [rad/rad] (the
    relative rotation of consecutive vertebrae, central differences of forward statics by +-`step` rad),
    and the largest over the smallest gap's."""
    from ultra_spine_env.rotations import log_map

    n = design.n_spindles
    out = []
    for s, spindle in enumerate(design.layout.spindles):
        phi = np.zeros(n)
        per_side = []
        for sign in (1.0, -1.0):
            phi[s] = sign * step
            R, _ = design.equilibrium(phi, init=design.neutral_pose)
            per_side.append(np.array([log_map(R[i].T @ R[i + 1]) for i in range(len(R) - 1)]))
        per_gap = np.linalg.norm((per_side[0] - per_side[1]) / (2 * step), axis=1)
        out.append(
            {
                "spindle": spindle.name,
                "gap_bend_rad_per_rad": per_gap.tolist(),
                "spread": float(per_gap.max() / max(per_gap.min(), 1e-12)),
            }
        )
    return out


def reachable_collides(design: SpineDesign, theta_max: float = THETA_MAX) -> list[dict]:
    """At `corner_poses`: the reachable pose (where the nominal spine settles with the spindles at the
    least-squares fit of the exact IK, `SpineDesign.reachable_pose`: the env's target) and whether its rods
    interpenetrate (MuJoCo's contacts; the statics know no contact, the simulation does: a colliding target
    cannot be reached), with the tip's distance from the pose family's [m] and angle [rad]."""
    from ultra_spine_env.physics import SpinePhysics
    from ultra_spine_env.rotations import log_map

    physics = SpinePhysics.from_config(design.spine_cfg, design.cable_set)
    out = []
    for tx, ty in corner_poses(theta_max):
        target = np.array([tx, ty, 0.0])
        R_f, p_f = design.family_pose(target)
        _, (R, p) = design.reachable_pose(target)
        physics.reset()
        physics.set_vertebra_poses(R, p)
        physics.forward()
        out.append(
            {
                "pose_rad": [tx, ty],
                "rods_collide": bool(physics.rods_touch()),
                "tip_from_family_m": float(np.linalg.norm(p[-1] - p_f[-1])),
                "tip_from_family_rad": float(np.linalg.norm(log_map(R_f[-1].T @ R[-1]))),
            }
        )
    return out


def open_loop_errors(layout: str, theta_max: float = THETA_MAX, spine: str = "paper") -> list[dict]:
    """`ik_open_loop`'s final tip errors at `corner_poses` in Bend's env of `layout`, exact hardware (no
    randomisation), from the upright start: orientation [rad] and position [m] after the episode (5 s)."""
    from ..controllers.registry import make_baseline

    env = gym.make(ENV_ID, layout=layout, spine=spine)
    out = []
    for k, (tx, ty) in enumerate(corner_poses(theta_max)):
        controller = make_baseline("ik_open_loop", env)
        controller.reset()
        obs, info = env.reset(seed=k, options={"target": (tx, ty)})
        start = np.array([True])
        while True:
            action, _ = controller.predict(obs, None, start, True)
            start = np.array([False])
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        out.append(
            {
                "pose_rad": [tx, ty],
                "orientation_error_rad": float(info["tip_orientation_error"]),
                "position_error_m": float(info["tip_position_error"]),
                "success": bool(info["is_success"]),
                "diverged": bool(info["diverged"]),
            }
        )
    env.close()
    return out


def holding_torques(design: SpineDesign, theta_max: float = THETA_MAX) -> dict:
    """The torque each spindle holds [N m] at `corner_poses` (exact IK tensions, no friction), the largest, and
    its share of the motor's current limit."""
    act = design.actuation
    per_pose = []
    for tx, ty in corner_poses(theta_max):
        tensions = design.inverse.solve(tx, ty, 0.0).tensions
        per_pose.append({"pose_rad": [tx, ty], "torques_Nm": (act.X * tensions @ act.G).tolist()})
    largest = max(float(np.max(np.abs(p["torques_Nm"]))) for p in per_pose)
    limit = design.layout.motor.max_torque
    return {"per_pose": per_pose, "max_Nm": largest, "motor_limit_Nm": limit, "share_of_limit": largest / limit}


def rated_springs(design: SpineDesign, theta_max: float = THETA_MAX, n_grid: int = 7) -> dict:
    """Which poses of an n_grid x n_grid grid of the workspace the config's springs hold.

    For each pose the smallest rating [N] that holds it (`least_peak_tension`), with the model's pretension
    (q >= q_min) and with cables just taut (q >= 0); a pose is held when that rating is at most the springs'
    (`spring_rating_of`, every cable's own). Returns the largest needed rating over the grid, the upright
    pose's, and the share of the grid held, for both.
    """
    cfg = design.spine_cfg
    ratings = cfg.spring_rating_of(design.inverse.geometry.cables)
    grid = np.linspace(-theta_max, theta_max, n_grid)
    out: dict = {"spring_rating_N": float(ratings.min()), "grid": n_grid, "theta_max_rad": theta_max}
    for key, pretension in (("pretensioned", True), ("taut", False)):
        needed, held = [], 0
        for tx in grid:
            for ty in grid:
                try:
                    _, tensions = design.inverse.least_peak_tension(tx, ty, 0.0, pretension=pretension)
                except InfeasibleStatics:
                    needed.append(float("nan"))
                    continue
                needed.append(float(tensions.max()))
                # The LP minimises the largest tension, not each against its own rating: with one rating
                # for all (Table 3's) the two questions are the same.
                held += bool(np.all(tensions <= ratings + 1e-9))
        upright, _ = design.inverse.least_peak_tension(0.0, 0.0, 0.0, pretension=pretension)
        out[key] = {
            "max_needed_N": float(np.nanmax(needed)),
            "upright_needed_N": upright,
            "share_held": held / len(needed),
        }
    return out


def compare_layouts(
    spine: str = "paper", layouts: Sequence[str] = LAYOUTS, theta_max: float = THETA_MAX, episodes: bool = True
) -> dict:
    """The layouts side by side, JSON-ready: `needed_ratios`, `gap_bends`, `reachable_collides`,
    `open_loop_errors` (with `episodes`), `holding_torques` and `rated_springs` of each, with its spindles'
    mounted mass [kg]."""
    out = {}
    for name in layouts:
        design = _design(spine, name)
        out[name] = {
            "spindle_vertebrae": [sp.vertebra for sp in design.layout.spindles],
            "mounted_mass_kg": list(design.layout.mounted_mass(design.spine_cfg.n_vertebrae)),
            "ratios": needed_ratios(design, theta_max),
            "gap_bends": gap_bends(design),
            "reachable": reachable_collides(design, theta_max),
            "holding": holding_torques(design, theta_max),
            "springs": rated_springs(design, theta_max),
        }
        if episodes:
            errors = open_loop_errors(name, theta_max, spine)
            out[name]["ik_open_loop"] = {
                "corners": errors,
                "max_orientation_error_rad": max(e["orientation_error_rad"] for e in errors),
                "max_position_error_m": max(e["position_error_m"] for e in errors),
                "successes": sum(e["success"] for e in errors),
            }
    return out
