"""The drum ratios a layout's statics need, and the ratios fitted to them (`candidate.fit_ratios`), beside the
paper's Table 2 (1:2.03:3.26:4.66) and the layout's own (1:2:3:4 on the columns, 1:1:2:3 on the prototype).

For each layout, on a spine config and Bend's workspace: every ratio set's largest mismatch from the needs of the
exact IK at the workspace's edge (`agents.paper.layouts.needed_ratios`, elongating and contracting cables alike),
and the paper's own Tables 1-2 as `ultra-spine paper` reproduces them (`paper_tables`: the segmented bending sweep
to 0.2 rad per gap in both load models, `agents.paper.bending`).
"""

from __future__ import annotations

from collections.abc import Sequence

from ultra_spine_env.config import load_spine_config

from ..paper.bending import bending_columns, bending_sweep, gear_ratio_table
from ..paper.report import ratios_text
from .candidate import LAYOUTS, THETA_MAX, Design, build, layout_ratios, mismatch

#: The ratio sets compared, by name, and what they are.
RATIO_SETS = {
    "layout": "the layout's own drums (1:2:3:4 columns, 1:1:2:3 prototype)",
    "table2": "the paper's Table 2, 1:2.03:3.26:4.66 (columns only)",
    "fitted": "fitted to the exact IK's needs (minimax of the mismatch)",
}


def compare_ratios(
    design: Design, layouts: Sequence[str] = LAYOUTS, theta_max: float = THETA_MAX
) -> dict[str, dict[str, dict]]:
    """Per layout and ratio set (`RATIO_SETS`): each spindle's ratios, the largest mismatch, and the needed ratios
    (elongating, contracting) of `design`'s spine with that layout. Table 2 is left out where it does not apply."""
    out: dict[str, dict[str, dict]] = {}
    for layout in layouts:
        rows: dict[str, dict] = {}
        for name in RATIO_SETS:
            if name == "table2" and layout != "columns":
                continue
            spine, lay = build(design.replace(layout=layout, ratios=name), theta_max)
            worst, needed = mismatch(spine, theta_max)
            rows[name] = {
                "ratios": layout_ratios(lay),
                "largest_mismatch": worst,
                "needed": [
                    {
                        "spindle": r["spindle"],
                        "elongating": r["elongating"]["ratios"],
                        "contracting": r["contracting"]["ratios"],
                        "largest_mismatch": r["largest_mismatch"],
                    }
                    for r in needed
                ],
            }
        out[layout] = rows
    return out


def paper_tables(spine: str = "paper") -> dict[str, dict[str, list[float]]]:
    """The gear ratios of the paper's Tables 1-2 on our model (`ultra-spine paper`'s): per load model ("exact",
    "paper"), the elongating (Table 1) and contracting (Table 2) column's ratios of the segmented bending sweep."""
    cfg = load_spine_config(spine)
    out = {}
    for mode in ("exact", "paper"):
        sweep = bending_sweep(cfg, mode)
        elong, contr = bending_columns(sweep)
        out[mode] = {
            "table1_elongating": gear_ratio_table(sweep, elong).gear_ratios.tolist(),
            "table2_contracting": gear_ratio_table(sweep, contr).gear_ratios.tolist(),
        }
    return out


def markdown_ratios(compared: dict[str, dict[str, dict]]) -> str:
    """The comparison as a markdown table: one row per layout and ratio set; spindles shown in pairs (A for A and
    B, C for C and D: the layouts are symmetric)."""
    lines = [
        "| layout | drum ratios | spindle A (and B) | spindle C (and D) | largest mismatch |",
        "|---|---|---|---|---:|",
    ]
    for layout, rows in compared.items():
        for name, row in rows.items():
            r = row["ratios"]
            lines.append(
                f"| `{layout}` | {name} | {ratios_text(r[0])} | {ratios_text(r[2])} | {row['largest_mismatch']:.0%} |"
            )
        needed = next(iter(rows.values()))["needed"]
        for side in ("elongating", "contracting"):
            lines.append(
                f"| `{layout}` | needed, {side} | {ratios_text(needed[0][side])} | {ratios_text(needed[2][side])} | |"
            )
    return "\n".join(lines)
