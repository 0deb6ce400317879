"""A design's evaluation over the workspace grid (`evaluate`, the `candidate` module's docstring says what it
solves at each pose), the study's objectives (`OBJECTIVES`, `objectives_of`, `worst_objectives`) and the grid
(`grid_poses`). Units: m, kg, N, N/m, N m, rad.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ultra_spine_env.errors import ConfigError, ForwardStaticsError, InfeasibleStatics
from ultra_spine_env.geometry import node_positions
from ultra_spine_env.plant import SpineDesign

from .spine import _unclipped_angles, build, kind_values, layout_ratios, mismatch, pretension_floor
from .springs import TABLE3_TUBE, Tube
from .variables import GRID, SPRING_KINDS, THETA_MAX, Design

if TYPE_CHECKING:  # for the hints only: `_grid_metrics` imports SpinePhysics where it solves a grid
    from ultra_spine_env.physics import SpinePhysics
    from ultra_spine_env.statics import StaticsSolution

#: Newton steps of a study candidate's reachable poses (`evaluate` with thorough=False).
NEWTON_ITERATIONS = 25


def grid_poses(theta_max: float = THETA_MAX, n: int = GRID) -> list[tuple[float, float]]:
    """The n x n grid of (theta_x, theta_y) over |theta| <= theta_max [rad per gap], row by row."""
    g = np.linspace(-theta_max, theta_max, n)
    return [(float(tx), float(ty)) for tx in g for ty in g]


def evaluate(
    design: Design,
    grid: int = GRID,
    theta_max: float = THETA_MAX,
    tube: Tube = TABLE3_TUBE,
    taut_lp: bool = False,
    strict: bool = False,
    max_stiffness: float | None = None,
    thorough: bool = True,
    slack_margin: float = 0.0,
) -> dict:
    """Everything the study knows of `design` (`candidate`'s module docstring), JSON-ready: its variables, the springs'
    constraints, the per-pose results and the objectives.

    Args:
        grid: poses per axis of the workspace grid.
        theta_max: the workspace [rad per gap].
        tube: where the springs must fit.
        taut_lp: also solve `least_peak_tension` with cables just taut (q >= 0), not only with the pretension.
        strict: a design given by hand: a rating below the pretension, or drum ratios whose spindle angles leave
            the travel somewhere in the workspace, raise a ConfigError (in a study they count against it).
        max_stiffness: the largest spring constant allowed [N/m] (a constraint; None: none).
        slack_margin: the tension [N] a cable must keep above its spring's initial tension to count as taut (0: just
            taut, T > F_i; a margin for the spring maker's tolerances and the controllers' moves about a pose).
        thorough: find each reachable pose as the envs do (`SpineDesign.reachable_pose`: Newton from the IK pose,
            then a continuation from upright where it fails); else by Newton alone from the IK pose, at most
            NEWTON_ITERATIONS steps (a study's candidates: a pose without an equilibrium near its IK counts as not
            reached, and a candidate takes well under a second).

    Returns:
        dict with ``design``, ``constraints`` (each <= 0 when met), ``feasible``, ``metrics``, ``objectives`` and
        ``error`` (why the design could not be built, else None).
    """
    out: dict[str, Any] = {"design": design.to_dict(), "error": None}
    constraints: dict[str, float] = {}
    for kind, spring in design.springs.items():
        for name, v in spring.misfits(tube).items():
            constraints[f"{kind}.{name}"] = float(v)
        if max_stiffness:
            constraints[f"{kind}.stiffness_over_max_N_per_m"] = float(spring.stiffness - max_stiffness)
    out["constraints"] = constraints
    try:
        spine, layout = build(design, theta_max)
        worst_mismatch, ratio_rows = mismatch(spine, theta_max)
    except (ConfigError, InfeasibleStatics, ForwardStaticsError) as err:
        if strict and isinstance(err, ConfigError):
            raise
        if strict:
            raise ConfigError(f"the design cannot hold its workspace's edge: {err}", key="design") from None
        out.update(error=str(err), feasible=False, metrics=None, objectives=worst_objectives())
        return out
    out["ratios"] = layout_ratios(layout)
    out["design"]["drum_radius_m"] = layout.drum_radius  # sized from travel_share where the design gives one
    ratings = kind_values(design, spine, "rated_load")
    opening = kind_values(design, spine, "initial_tension") + slack_margin  # the least tension that keeps a cable taut
    floor = pretension_floor(spine)
    for kind in SPRING_KINDS:
        mask = np.array([c.kind == kind for c in spine.inverse.geometry.cables])
        excess = float(np.max(floor[mask] - ratings[mask]))
        constraints[f"{kind}.pretension_over_rating_N"] = excess
        if strict and excess >= 0:
            raise ConfigError(
                f"rating {design.springs[kind].rated_load:.4g} N is below the pretension: q_min = {design.q_min:g} N/m "
                f"pulls the upright {kind} cables with up to {float(np.max(floor[mask])):.4g} N",
                key=f"springs.{kind}.rated_load",
            )
    metrics = _grid_metrics(design, spine, grid, theta_max, ratings, opening, slack_margin, taut_lp, strict, thorough)
    metrics.update(
        mismatch=worst_mismatch,
        needed_ratios=ratio_rows,
        vertebra_mass_kg=float(design.mass),
        moving_mass_kg=float(np.sum(spine.spine_cfg.vertebra_masses())),
        springs={k: s.to_dict() for k, s in design.springs.items()},
    )
    out["metrics"] = metrics
    out["feasible"] = all(v <= 0.0 for v in constraints.values())
    out["objectives"] = objectives_of(metrics)
    return out


#: The study's objectives: (name, direction, what it is).
OBJECTIVES = (
    (
        "held",
        "maximize",
        "share of the workspace grid held within the springs' ratings (module docstring), plus a tie-break worth "
        "less than one pose: each pose not held by its share of cables working",
    ),
    ("peak_over_rating", "minimize", "largest cable tension over its rating at the grid's reachable poses"),
    ("torque_margin", "maximize", "1 - largest holding torque / the motor's current limit"),
    ("mass", "maximize", "vertebra mass the design holds [kg] (the projected 0.8 kg times its safety factor)"),
    ("mismatch", "minimize", "largest relative mismatch of a drum ratio from the exact IK's need"),
)


def objectives_of(metrics: dict) -> dict[str, float]:
    """The objectives (`OBJECTIVES`) from `evaluate`'s metrics."""
    return {
        "held": metrics["held_score"],
        "peak_over_rating": metrics["peak_over_rating"],
        "torque_margin": metrics["torque_margin"],
        "mass": metrics["vertebra_mass_kg"],
        "mismatch": metrics["mismatch"],
    }


def worst_objectives() -> dict[str, float]:
    """The objectives of a design that could not be built: the worst of each (finite, for the optimiser)."""
    return {"held": 0.0, "peak_over_rating": 1e3, "torque_margin": -1e3, "mass": 0.0, "mismatch": 1e3}


def _grid_metrics(
    design: Design,
    spine: SpineDesign,
    grid: int,
    theta_max: float,
    ratings: np.ndarray,
    opening: np.ndarray,
    slack_margin: float,
    taut_lp: bool,
    strict: bool,
    thorough: bool,
) -> dict:
    """`evaluate`'s metrics over the grid but the ratios': every pose's results, their shares, peaks and margins.

    `ratings` and `opening` are each cable's rated load and least taut tension [N]; the rest are `evaluate`'s.
    """
    from ultra_spine_env.physics import SpinePhysics

    physics = SpinePhysics.from_config(spine.spine_cfg, spine.cable_set)
    poses = [
        _pose_result(spine, physics, tx, ty, ratings, opening, slack_margin, taut_lp, strict, thorough)
        for tx, ty in grid_poses(theta_max, grid)
    ]
    metrics = _grid_summary(design, spine, poses, grid, theta_max, slack_margin)
    _least_peak_summary(metrics, spine, poses, ratings, taut_lp)
    return metrics


def _pose_result(
    spine: SpineDesign,
    physics: SpinePhysics,
    tx: float,
    ty: float,
    ratings: np.ndarray,
    opening: np.ndarray,
    slack_margin: float,
    taut_lp: bool,
    strict: bool,
    thorough: bool,
) -> dict:
    """One grid pose's results: its status, the IK's loads, and where reached its tensions, torque and contacts.

    (tx, ty) is the pose [rad per gap]; `ratings`, `opening` each cable's rating and least taut tension [N];
    `physics` the spine's MuJoCo model, for the rods' contacts.
    """
    act = spine.actuation
    lo, hi = act.travel[:, 0], act.travel[:, 1]
    pose: dict[str, Any] = {"pose_rad": [tx, ty]}
    try:
        sol = spine.inverse.solve(tx, ty, 0.0)
    except InfeasibleStatics as err:
        pose.update(status="no_ik", reason=str(err))
        return pose
    pose.update(_ik_loads(spine, sol, tx, ty, ratings, opening, taut_lp))
    phi_free = _unclipped_angles(spine, sol.rest_lengths)
    if np.any(phi_free < lo - 1e-9) or np.any(phi_free > hi + 1e-9):
        s = int(np.argmax(np.maximum(lo - phi_free, phi_free - hi)))
        if strict:
            raise ConfigError(
                f"the drums do not reach the workspace: at theta = ({tx:g}, {ty:g}) rad per gap spindle "
                f"{spine.layout.spindles[s].name} needs {phi_free[s]:.3g} rad, its travel is "
                f"[{lo[s]:g}, {hi[s]:g}] rad (drum radius {act.X:g} m, ratios "
                f"{layout_ratios(spine.layout)[s]}): larger drums or ratios",
                key="ratios",
            )
        pose.update(status="out_of_travel", phi_needed_rad=phi_free.tolist())
        return pose
    try:
        if thorough:  # the envs' target: Newton from the IK pose, then a continuation from upright
            phi, (R, p) = spine.reachable_pose(np.array([tx, ty, 0.0]))
        else:  # Newton alone from the IK pose: an equilibrium near it, or none (a study's many candidates)
            phi = act.fit_angles(sol.rest_lengths)
            R, p, _ = spine.forward.solve(
                act.rest_lengths(phi), init=(sol.R, sol.p), max_iter=NEWTON_ITERATIONS, continuation=False
            )
    except (ForwardStaticsError, InfeasibleStatics) as err:
        pose.update(status="no_equilibrium", reason=str(err))
        return pose
    pose.update(_held_at(spine, physics, phi, R, p, ratings, opening, slack_margin))
    return pose


def _ik_loads(
    spine: SpineDesign,
    sol: StaticsSolution,
    tx: float,
    ty: float,
    ratings: np.ndarray,
    opening: np.ndarray,
    taut_lp: bool,
) -> dict[str, Any]:
    """The exact IK's tensions `sol` at (tx, ty) [rad per gap] against the ratings and openings [N], and the least
    peak load factors (tension over rating) with pretension and, with `taut_lp`, with cables just taut."""
    out: dict[str, Any] = {
        "ik_held": bool(np.all((sol.tensions >= opening) & (sol.tensions <= ratings))),
        "ik_peak_over_rating": float(np.max(sol.tensions / ratings)),
    }
    try:
        factor, _ = spine.inverse.least_peak_tension(tx, ty, 0.0, pretension=True, ratings=ratings)
    except InfeasibleStatics:
        factor = math.inf
    out["lp_over_rating"] = factor
    if taut_lp:
        try:
            out["lp_taut_over_rating"] = spine.inverse.least_peak_tension(
                tx, ty, 0.0, pretension=False, ratings=ratings
            )[0]
        except InfeasibleStatics:
            out["lp_taut_over_rating"] = math.inf
    return out


def _held_at(
    spine: SpineDesign,
    physics: SpinePhysics,
    phi: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    ratings: np.ndarray,
    opening: np.ndarray,
    slack_margin: float,
) -> dict[str, Any]:
    """At a reached pose (spindle angles `phi` [rad], vertebra rotations `R` and positions `p` [m]): the cables'
    tensions against opening and rating [N], the holding torque [N m], whether rods touch."""
    act = spine.actuation
    K = np.broadcast_to(spine.forward.stiffness, ratings.shape)
    geometry, local = spine.inverse.geometry, spine.inverse.local_nodes
    rest = act.rest_lengths(phi)
    lengths = geometry.lengths(node_positions(R, p, local).reshape(-1, 3))
    T = K * np.maximum(lengths - rest, 0.0)
    physics.reset()
    physics.set_vertebra_poses(R, p)
    physics.forward()
    torque = act.X * (T @ act.G)
    working = (T >= opening) & (T > 0.0) & (T <= ratings)
    collide = bool(physics.rods_touch())
    return dict(
        status="collide" if collide else "reached",
        phi_rad=phi.tolist(),
        peak_over_rating=float(np.max(T / ratings)),
        max_tension_N=float(np.max(T)),
        min_tension_N=float(np.min(T)),
        below_opening=int(np.sum((T < opening) | (T <= 0.0))),
        slack_N=float(np.min(T - opening + slack_margin)),
        over_rating=int(np.sum(T > ratings)),
        max_torque_Nm=float(np.max(np.abs(torque))),
        held=bool(not collide and np.all(working)),
        working_share=0.0 if collide else float(np.mean(working)),
    )


def _grid_summary(
    design: Design, spine: SpineDesign, poses: list[dict], grid: int, theta_max: float, slack_margin: float
) -> dict:
    """The grid's counts, shares held, peaks over rating, torque and travel margins from its poses' results."""
    motor = spine.layout.motor
    lo, hi = spine.actuation.travel[:, 0], spine.actuation.travel[:, 1]
    n = len(poses)
    held = sum(bool(p.get("held")) for p in poses)
    reached = [p for p in poses if p["status"] in ("reached", "collide")]
    solved = [p for p in poses if "ik_held" in p]
    statuses = ("reached", "collide", "out_of_travel", "no_equilibrium", "no_ik")
    counts = {s: sum(p["status"] == s for p in poses) for s in statuses}
    torque = max((p["max_torque_Nm"] for p in reached), default=math.inf)
    peak = max((p["peak_over_rating"] for p in reached), default=1e3)
    lp = [p["lp_over_rating"] for p in solved]
    return {
        "grid": grid,
        "theta_max_rad": theta_max,
        "poses": poses,
        "counts": counts,
        "held_share": sum(bool(p.get("held")) for p in poses) / n,
        # The held share with a tie-break worth less than one pose: the poses not held, each by its share of
        # cables working (0 where not reached or rods touch), so that the sampler sees designs come closer.
        "held_score": (held + sum(p.get("working_share", 0.0) for p in poses if not p.get("held")) / n) / n,
        "ik_held_share": sum(bool(p.get("ik_held")) for p in poses) / n,
        "lp_held_share": sum(f <= 1.0 + 1e-9 for f in lp) / n,
        "peak_over_rating": min(peak, 1e3),
        "lp_peak_over_rating": min(max(lp, default=1e3), 1e3),
        "max_torque_Nm": torque,
        "motor_max_torque_Nm": motor.max_torque,
        "motor_stall_torque_Nm": motor.stall_torque,
        "torque_margin": max(1.0 - torque / motor.max_torque, -1e3),
        "stall_margin": max(1.0 - torque / motor.stall_torque, -1e3),
        "ratings_N": {k: float(s.rated_load) for k, s in design.springs.items()},
        "max_travel_share": max(
            (float(np.max(np.abs(p["phi_rad"]) / np.minimum(-lo, hi))) for p in reached), default=math.nan
        ),
        "slack_margin_N": slack_margin,
        "min_slack_N": min((p["slack_N"] for p in reached), default=-math.inf),
    }


def _least_peak_summary(
    metrics: dict, spine: SpineDesign, poses: list[dict], ratings: np.ndarray, taut_lp: bool
) -> None:
    """Add to `metrics` the least peak load factors upright and over the grid (with cables just taut: `taut_lp`),
    and in newtons where every cable has one rating."""
    n = len(poses)
    solved = [p for p in poses if "ik_held" in p]
    upright = spine.inverse.least_peak_tension(0.0, 0.0, 0.0, pretension=True, ratings=ratings)[0]
    metrics["lp_upright_over_rating"] = upright
    if taut_lp:
        taut = [p["lp_taut_over_rating"] for p in solved]
        metrics["lp_taut_peak_over_rating"] = min(max(taut, default=1e3), 1e3)
        metrics["lp_taut_held_share"] = sum(f <= 1.0 + 1e-9 for f in taut) / n
        metrics["lp_taut_upright_over_rating"] = spine.inverse.least_peak_tension(
            0.0, 0.0, 0.0, pretension=False, ratings=ratings
        )[0]
    if np.ptp(ratings) == 0:  # one rating for every cable: the load factors are tensions over it
        r = float(ratings[0])
        metrics["least_peak_tension_N"] = {
            "pretensioned": {"upright": upright * r, "workspace": metrics["lp_peak_over_rating"] * r},
        }
        if taut_lp:
            metrics["least_peak_tension_N"]["taut"] = {
                "upright": metrics["lp_taut_upright_over_rating"] * r,
                "workspace": metrics["lp_taut_peak_over_rating"] * r,
            }
