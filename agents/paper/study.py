"""Reproduction of the paper's kinematics results (§4: Tables 1-2, Eqs. 11-12, Figs. 3-5): `reproduce` runs
the inverse statics study (`bending`) in both load models and the forward check (`forward`) in both cable
models, as a JSON-ready report; `report.markdown_table` and `figures.plot_figures` present it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ultra_spine_env.config import SpineConfig
from ultra_spine_env.geometry import NODE_NAMES
from ultra_spine_env.statics import InverseStatics

from .bending import (
    CABLE_MODELS,
    LOAD_MODES,
    PAPER,
    BendingSweep,
    bending_columns,
    bending_sweep,
    drum_radius,
    eq12_forces,
    gear_ratio_table,
    holding_torques,
    largest_vertical_tension,
    saddle_forces,
    segment_labels,
    settle_rest_lengths,
)
from .forward import ForwardRun, compare_runs, forward_check
from .layouts import compare_layouts


@dataclass
class Reproduction:
    """All results: the JSON-ready `report` and the arrays the plots need."""

    report: dict
    sweeps: dict[str, BendingSweep]
    runs: dict[str, dict[str, ForwardRun]]


def reproduce(
    cfg: SpineConfig,
    theta: Sequence[float] | None = None,
    ramp_time: float = 10.0,
    hold_time: float = 4.0,
    drag: float = 1.0,
    cable_models: Sequence[str] = CABLE_MODELS,
    max_torque: float = PAPER["motor_max_torque_Nm"],
    layouts_spine: str | None = "paper",
) -> Reproduction:
    """Run the paper's §4 procedure on our model; see the module docstring. `theta` [rad per gap] defaults
    to the paper's sweep; `ramp_time`, `hold_time` [s] and `drag` [N s/m] set the forward check; the report's
    ``layouts`` compares §4's column spindles with §5.4's prototype on the spine config `layouts_spine` (a name
    or path, as the envs take it; None: left out) (`layouts.compare_layouts`)."""
    start = time.perf_counter()
    sweeps = {mode: bending_sweep(cfg, mode, theta) for mode in LOAD_MODES}
    elong, contr = bending_columns(sweeps["paper"])
    labels = segment_labels(cfg.n_vertebrae)
    report = _report_head(sweeps["paper"], elong, contr, labels, max_torque)
    for mode, sw in sweeps.items():
        for section, value in _mode_sections(cfg, sw, elong, contr, labels, max_torque).items():
            report[section][mode] = value
    report["loads"] = _real_loads(cfg, float(sweeps["exact"].theta[-1]), cable_models, max_torque)
    amplitude = _drive_amplitude(report["tables"], float(sweeps["paper"].theta[-1]), elong, contr)
    runs, report["forward_check"] = _forward_checks(
        cfg, amplitude, elong, contr, ramp_time, hold_time, drag, cable_models
    )
    if layouts_spine is not None:
        report["layouts"] = compare_layouts(layouts_spine)
    report["paper"] = PAPER
    report["runtime_s"] = time.perf_counter() - start
    return Reproduction(report=report, sweeps=sweeps, runs=runs)


def _report_head(sweep: BendingSweep, elong: str, contr: str, labels: list[str], max_torque: float) -> dict:
    """The report's sweep and columns, the per-mode sections left empty, and the published spindle [N, m]."""
    return {
        "sweep": {
            "theta_y_rad": sweep.theta.tolist(),
            "cable_model": "segmented",
            "pose_family": "theta_x = psi = 0; theta_y per gap about the upper vertebra's A-B line (docs/design.md §6)",
        },
        "columns": {"elongating": elong, "contracting": contr, "cables": labels},
        "tables": {},
        "gear_ratios": {},
        "residual_N": {},
        "unbalanced": {},
        "forces": {},
        "spindle": {
            "max_torque_Nm": max_torque,
            "published": {
                "forces_N": PAPER["spindle_forces_N"],
                "drum_radius_m": drum_radius(PAPER["spindle_forces_N"], max_torque),
            },
        },
        "settle": {},
    }


def _mode_sections(
    cfg: SpineConfig, sw: BendingSweep, elong: str, contr: str, labels: list[str], max_torque: float
) -> dict:
    """One load model's entry of each per-mode section of the report (tables, gear ratios, residuals,
    unbalanced loads, forces, spindle, settle), keyed by section."""
    t_el, t_co = gear_ratio_table(sw, elong), gear_ratio_table(sw, contr)
    F = {"elongating": eq12_forces(sw, elong), "contracting": eq12_forces(sw, contr)}
    return {
        "tables": {"elongating": t_el.to_dict(), "contracting": t_co.to_dict()},
        "gear_ratios": {"elongating": t_el.gear_ratios.tolist(), "contracting": t_co.gear_ratios.tolist()},
        "residual_N": {"max": float(sw.residual.max()), "per_theta": sw.residual.tolist()},
        "unbalanced": {
            "max_force_N": float(sw.unbalanced_force.max()),
            "max_moment_Nm": float(sw.unbalanced_moment.max()),
            "force_N_per_theta": sw.unbalanced_force.tolist(),
            "moment_Nm_per_theta": sw.unbalanced_moment.tolist(),
        },
        "forces": _forces(sw, F, labels),
        "spindle": _spindle(F, max_torque),
        "settle": settle_rest_lengths(cfg, sw),
    }


def _forces(sw: BendingSweep, F: dict[str, np.ndarray], labels: list[str]) -> dict:
    """The report's forces of one load model [N]: Eq. 12's per cable and side `F`, the bottom saddles, the
    largest of Eq. 12, of a vertical segment and of any cable."""
    biggest = max((float(F[side].max()), side, labels[int(np.argmax(F[side].max(axis=0)))]) for side in F)
    seg_forces = sw.tensions[:, [i for c in NODE_NAMES for i in sw.column(c)]]
    return {
        "vertical_eq12_N": {side: {lab: F[side][:, k].tolist() for k, lab in enumerate(labels)} for side in F},
        "saddle_bottom_N": {name: t.tolist() for name, t in saddle_forces(sw, 0).items()},
        # Eq. 12's F_1-k sums a segment's force and the changes above it: the paper's formula for the
        # spindle's torque balance, not the tension of any cable.
        "eq12_max_N": biggest[0],
        "eq12_max_cable": f"{biggest[1]} {biggest[2]}",
        "max_vertical_segment_N": float(seg_forces.max()),
        "max_tension_N": float(sw.tensions.max()),
    }


def _spindle(F: dict[str, np.ndarray], max_torque: float) -> dict:
    """The spindle one load model asks for: each cable's peak Eq. 12 force [N] over the sweep (the contracting
    column's, and the larger of both columns') and the drum radius [m] that `max_torque` [N m] holds it with."""
    peak_contr = F["contracting"].max(axis=0)  # each cable's largest force over the sweep [N]
    peak_both = np.maximum(peak_contr, F["elongating"].max(axis=0))
    return {
        "forces_N": np.sort(peak_contr).tolist(),
        "drum_radius_m": drum_radius(peak_contr, max_torque),
        "forces_both_columns_N": np.sort(peak_both).tolist(),
        "drum_radius_both_columns_m": drum_radius(peak_both, max_torque),
    }


def _real_loads(cfg: SpineConfig, theta: float, cable_models: Sequence[str], max_torque: float) -> dict:
    """The real loads (exact IK, each cable model) at the sweep's last angle `theta` [rad]: the largest vertical
    tension, the torques the paper's column spindles hold there with its drum, and the springs' rating."""
    upright = {cm: InverseStatics(cfg, cm, "exact").solve(0.0, 0.0, 0.0) for cm in cable_models}
    loads: dict = {
        "theta_rad": theta,
        "drum_radius_m": PAPER["drum_radius_m"],
        "spring_rating_N": cfg.spring_rating,
        "tension_limit_N": cfg.tension_limit,
    }
    for cm in cable_models:
        sol = InverseStatics(cfg, cm, "exact").solve(0.0, theta, 0.0)
        tau = holding_torques(cfg, cm, sol.tensions, PAPER["drum_radius_m"])
        tension, cable = largest_vertical_tension(cfg, cm, theta)
        saddles = [t for n, t in zip(upright[cm].cable_names, upright[cm].tensions) if n.startswith("saddle")]
        loads[cm] = {
            "max_vertical_tension_N": tension,
            "max_vertical_cable": cable,
            "holding_torques_Nm": tau.tolist(),
            "max_holding_torque_Nm": float(np.max(np.abs(tau))),
            "share_of_max_torque": float(np.max(np.abs(tau)) / max_torque),
            "max_tension_N": float(sol.tensions.max()),
            "upright_max_tension_N": float(upright[cm].tensions.max()),
            "upright_max_saddle_N": float(max(saddles)),
            "upright_min_saddle_N": float(min(saddles)),
        }
    return loads


def _drive_amplitude(tables: dict, theta: float, elong: str, contr: str) -> dict:
    """§4.2: the drive's unit, the paper load model's 1-2 rest-length change [m] at the last angle `theta`
    [rad] of each column (from the report's `tables`), and how it was found."""
    t_el = tables["paper"]["elongating"]
    t_co = tables["paper"]["contracting"]
    d_el, d_co = float(t_el["change_m"][0]), float(-t_co["change_m"][0])
    exact_el = float(tables["exact"]["elongating"]["change_m"][0])
    return {
        "delta_elongating_m": d_el,
        "delta_contracting_m": d_co,
        "source": "paper",
        "how": (
            f"the 1-2 rest-length change at theta = {theta:g} rad of the paper load model's IK "
            f"(segmented), the unit of its gear ratios: column {elong} lengthens its cable 1-k by r_k x "
            f"{d_el * 1000:.2f} mm, column {contr} shortens it by r_k x {d_co * 1000:.2f} mm (the paper's procedure). "
            f"The exact model gives no such unit: its elongating column's 1-2 change is {exact_el * 1000:+.2f} mm "
            "(that column carries the lean's moment, so its tension grows faster than its length)."
        ),
    }


def _forward_checks(
    cfg: SpineConfig,
    amplitude: dict,
    elong: str,
    contr: str,
    ramp_time: float,
    hold_time: float,
    drag: float,
    cable_models: Sequence[str],
) -> tuple[dict[str, dict[str, ForwardRun]], dict]:
    """Fig. 5: each cable model driven by the paper's elongation and contraction ratios times the drive's
    `amplitude`, ramped over `ramp_time` and held for `hold_time` [s] with `drag` [N s/m]. Returns (the runs
    per cable model and ratios, the report's ``forward_check``)."""
    d_el, d_co = amplitude["delta_elongating_m"], amplitude["delta_contracting_m"]
    runs: dict[str, dict[str, ForwardRun]] = {}
    fig5: dict = {
        "amplitude": amplitude,
        "ramp_time_s": ramp_time,
        "hold_time_s": hold_time,
        "drag_N_s_per_m": drag,
        "timestep_s": {cm: cfg.simulation(cm)[1] for cm in cable_models},
        "relative_difference": "(L_elongation_ratios - L_contraction_ratios) / L_contraction_ratios",
    }
    for cm in cable_models:
        runs[cm] = {
            key: forward_check(
                cfg, cm, PAPER[f"fig5_ratios_{key}"], d_el, d_co, elong, contr, ramp_time, hold_time, drag
            )
            for key in ("elongation", "contraction")
        }
        fig5[cm] = {
            "ratios_elongation": runs[cm]["elongation"].summary(),
            "ratios_contraction": runs[cm]["contraction"].summary(),
            **compare_runs(runs[cm]["elongation"], runs[cm]["contraction"]),
        }
    return runs, fig5
