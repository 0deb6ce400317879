"""The fault map's outputs (`ultra-spine faults`): faults.json's text (`dumps`, written whole or not at all by
`write_atomic`), faults.md's tables (`fault_map_markdown`: per condition the oracle's reachable share and each
controller's success rate with its Wilson 95 % interval, then the final tip errors) and faults.png's figure
(`plot_fault_map`), each from the map's document (what faults.json holds).

`ultra_spine_agents.evaluation.faults` writes them (`FaultMap.write`) and re-exports the public names here.
"""

from __future__ import annotations

import json
import math
import os
import re
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .fault_plan import AXES

#: What the oracle's reachable share is, as the outputs say it.
ORACLE_NOTE = (
    "oracle: the share of episodes whose target the best static spindle angles of the episode's drawn hardware "
    "reach within the success thresholds, by the frictionless statics; with eyelet friction an estimate"
)


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def dumps(document: Mapping[str, Any]) -> str:
    """JSON, indented, with lists of plain values (an episode's successes) on one line each."""
    text = json.dumps(document, indent=2, ensure_ascii=False)
    scalar = r"(?:true|false|null|-?[0-9.eE+-]+)"
    return re.sub(rf"\[\s+({scalar}(?:,\s+{scalar})*)\s+\]", lambda m: "[" + re.sub(r",\s+", ", ", m[1]) + "]", text)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def _levels(doc: Mapping[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """(fault, level as shown, level entry) of every condition of a map's document, axes then presets."""
    rows = []
    for name, axis in doc["axes"].items():
        for lv in axis["levels"]:
            rows.append((name, AXES[name].label(lv["level"]) if name in AXES else str(lv["level"]), lv))
    for name, lv in doc["presets"].items():
        rows.append((f"{name} preset", "all its faults", lv))
    return rows


def fault_map_markdown(doc: Mapping[str, Any]) -> str:
    """The map's tables (Markdown): per condition the oracle's reachable share and each controller's success rate
    with its Wilson 95 % interval; then the means of the final tip errors."""
    labels = list(doc["controllers"])
    head = (
        f"Fault map on {doc['env_id']}: {doc['episodes']} paired episodes per condition and controller from seed "
        f"{doc['seed']} (episode i reset with seed + i in every condition); each fault alone, the others at the env "
        f"id's defaults. Success rate (Wilson 95 % interval); * differs from the fault-free condition at p < 0.05 "
        f"(exact McNemar on the paired episodes); {ORACLE_NOTE} (marked ≈)."
    )
    if not any(lv.get("fault_free") for _, _, lv in _levels(doc)):
        head += " The map has no fault-free condition (a level 0): no comparison."
    if not doc.get("complete"):
        head += " Not run yet: -."
    lines = [head, "", "| fault | level | oracle: reachable | " + " | ".join(labels) + " |"]
    lines.append("|---|---|---|" + "---|" * len(labels))
    errors = ["| fault | level | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
    for fault, level, lv in _levels(doc):
        oracle = lv.get("oracle")
        reach = "-" if oracle is None else ("≈ " if oracle.get("estimate") else "") + _pct(oracle["reachable_share"])
        cells, errs = [], []
        for label in labels:
            c = lv["controllers"].get(label)
            if c is None:
                cells.append("-")
                errs.append("-")
                continue
            lo, hi = c["success_ci95"]
            star = "*" if (c.get("vs_fault_free") or {}).get("mcnemar_p", 1.0) < 0.05 else ""
            cells.append(f"{_pct(c['success_rate'])}{star} ({100 * lo:.0f}-{100 * hi:.0f})")
            rot, pos = c["orientation_error_mean_rad"], c["position_error_mean_m"]
            errs.append("-" if rot is None else f"{1e3 * rot:.1f} / {1e3 * pos:.2f}")
        lines.append(f"| {fault} | {level} | {reach} | " + " | ".join(cells) + " |")
        errors.append(f"| {fault} | {level} | " + " | ".join(errs) + " |")
    lines += ["", "Final tip errors, mean over the episodes: orientation [mrad] / position [mm].", "", *errors]
    return "\n".join(lines)


def plot_fault_map(doc: Mapping[str, Any], path: str | Path) -> None:
    """The map's figure: one panel per axis, success rate against the fault's level, a line per controller with its
    Wilson 95 % band and the oracle's reachable share dashed; the presets as a last panel of bars (with their
    intervals). Drawn with matplotlib's Agg canvas: no display needed."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    labels = list(doc["controllers"])
    panels = list(doc["axes"]) + (["presets"] if doc["presets"] else [])
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    inches = max(4.6 * cols, 6.4)  # a single panel wide enough for the title and the legend
    fig = Figure(figsize=(inches, 3.6 * rows + 1.1), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    grid = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    colours = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    for ax in grid[len(panels) :]:
        ax.set_visible(False)
    for ax, name in zip(grid, panels):
        ax.set_ylim(-0.02, 1.02)
        ax.yaxis.set_major_formatter(lambda y, _: f"{100 * y:.0f} %")
        ax.grid(alpha=0.3)
        if name == "presets":
            presets = doc["presets"]
            width = 0.8 / max(1, len(labels))
            for j, lv in enumerate(presets.values()):
                for k, label in enumerate(labels):
                    c = lv["controllers"].get(label)
                    if c is None:
                        continue
                    lo, hi = c["success_ci95"]
                    x = j - 0.4 + width * (k + 0.5)
                    y = c["success_rate"]
                    ax.bar(x, y, width * 0.9, color=colours[label], yerr=[[y - lo], [hi - y]], capsize=3)
                oracle = lv.get("oracle")
                if oracle is not None:
                    ax.hlines(oracle["reachable_share"], j - 0.45, j + 0.45, colors="black", linestyles="--")
            ax.set_xticks(range(len(presets)))
            ax.set_xticklabels([f"{p} preset" for p in presets])
            ax.set_title("the preset: every fault at once", fontsize=10)
            continue
        axis = AXES[name]
        levels = doc["axes"][name]["levels"]
        for label in labels:
            pts = [(lv["level"] * axis.scale, lv["controllers"][label]) for lv in levels if label in lv["controllers"]]
            if not pts:
                continue
            x = np.array([p for p, _ in pts])
            y = np.array([c["success_rate"] for _, c in pts])
            band = np.array([c["success_ci95"] for _, c in pts])
            ax.plot(x, y, "o-", color=colours[label], lw=1.5, ms=3.5)
            ax.fill_between(x, band[:, 0], band[:, 1], color=colours[label], alpha=0.15, lw=0)
        pts = [(lv["level"] * axis.scale, lv["oracle"]) for lv in levels if lv.get("oracle")]
        if pts:
            x = [p for p, _ in pts]
            ax.plot(x, [o["reachable_share"] for _, o in pts], "--", color="black", lw=1.2)
        ax.set_xlabel(axis.title)
        ax.set_title(name, fontsize=10)
    for ax in grid[::cols]:
        ax.set_ylabel("success")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colours[label], marker="o", ms=3.5, label=label) for label in labels]
    handles.append(Line2D([], [], color="black", ls="--", label="oracle: reachable share"))
    entry = 0.6 + 0.065 * max(len(h.get_label()) for h in handles)  # an entry's width at 8 pt [in], roughly
    ncols = max(1, min(len(handles), int(inches // entry)))
    fig.legend(handles=handles, loc="outside lower center", ncols=ncols, fontsize=8, frameon=False)
    title = (
        f"{doc['env_id']}: success as one fault grows (the others off), {doc['episodes']} paired episodes per point "
        f"from seed {doc['seed']}; bands: Wilson 95 %"
    )
    fig.suptitle(textwrap.fill(title, int(inches * 12)), fontsize=10)
    fig.savefig(path)
