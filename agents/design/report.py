"""The design study's presentation: the Pareto front as markdown (`markdown_front`) and as a figure
(`plot_front`), one design's numbers (`markdown_design`), and the chosen design as a spine config and its layout
file (`write_rated_configs`, `rated_yaml`)."""

from __future__ import annotations

from pathlib import Path

from ..paper.report import ratios_text
from .candidate import OBJECTIVES, PROJECTED_MASS

#: Rows of the front the markdown shows (results.json holds them all).
MAX_ROWS = 30


def _spring(d: dict) -> str:
    if d["kind"] == "stated":
        return f"{d['name']}: {d['stiffness_N_per_m']:.0f} N/m, {d['rated_load_N']:.1f} N"
    return (
        f"{d['wire_diameter_in']:.3f} in × {d['outer_diameter_in']:.3f} in OD × {d['active_coils']:g}: "
        f"{d['stiffness_N_per_m']:.0f} N/m, {d['rated_load_N']:.1f} N, F_i {d['initial_tension_N']:.1f} N"
    )


def _ratios(record: dict) -> str:
    r = record.get("ratios")
    if not r:
        return str(record["design"]["ratios"])
    return f"{record['design']['ratios']}: {ratios_text(r[0])} / {ratios_text(r[2])}"


def design_row(name: str, record: dict) -> str:
    """One markdown row of a design: variables, springs, objectives."""
    d, o, m = record["design"], record["objectives"], record.get("metrics") or {}
    qv = d.get("q_min_vertical_N_per_m")
    q = f"{d['q_min_N_per_m']:g}" + ("" if qv is None else f" / {qv:g}")
    torque = m.get("max_torque_Nm")
    return (
        f"| {name} | `{d['layout']}` | {_ratios(record)} | {d['drum_radius_m'] * 1e3:.1f} | {d['mass_kg']:.2f} | "
        f"{d['spacing_m'] * 1e3:.1f} | {q} | {_spring(d['springs']['vertical'])} | {_spring(d['springs']['saddle'])} | "
        f"{m.get('held_share', 0.0):.0%} | {o['peak_over_rating']:.2f} | "
        + (f"{torque:.2f} ({o['torque_margin']:.0%})" if torque is not None and torque < 1e3 else "–")
        + f" | {o['mismatch']:.0%} |"
    )


HEADER = (
    "| design | layout | drum ratios (A / C) | X [mm] | vertebra [kg] | spacing [mm] | q_min / vertical [N/m] "
    "| vertical springs | saddle springs | workspace held | peak / rating | holding torque [N m] (margin) "
    "| ratio mismatch |\n|---|---|---|---:|---:|---:|---|---|---|---:|---:|---:|---:|"
)


def markdown_front(results: dict) -> str:
    """The study as markdown: its settings, the references, the Pareto front (the best `MAX_ROWS` by workspace
    held), the chosen design and the rule that chose it."""
    spec = results["spec"]
    tube = spec["tube"]
    lines = [
        f"Design study ({results['status']}, {results['written']}): {results['candidates']} candidates "
        f"({results['feasible']} feasible), {results['seconds'] / 60:.1f} CPU-minutes; sampler {spec['sampler']} "
        f"(seed {spec['seed']}); workspace |theta| <= {spec['theta_max']:g} rad per gap on a {spec['grid']} x "
        f"{spec['grid']} grid; springs in a tube of {tube['inner_diameter_in']:.3f} in bore, {tube['length_in']:.2f} "
        f"in long, {tube['springs']} springs per tube.",
        "",
        "Objectives: "
        + "; ".join(f"**{n}** ({d}): {what}" for n, d, what in OBJECTIVES)
        + ". A pose is held when it is reached (an equilibrium near the fitted spindle angles, inside their travel, "
        "rods apart) with every cable between its spring's initial tension (taut) and its rating.",
        "",
        "References (the paper's spine and springs):",
        "",
        HEADER,
    ]
    for name, ref in results["references"].items():
        lines.append(design_row(name, ref))
    by_number = {r["number"]: r for r in results["records"]}
    front = [by_number[n] for n in results["front"]]
    lines += [
        "",
        f"Pareto front: {len(front)} designs"
        + (f" (the first {MAX_ROWS} shown)" if len(front) > MAX_ROWS else "")
        + ":",
        "",
        HEADER,
    ]  # noqa: E501
    for r in front[:MAX_ROWS]:
        mark = " **(chosen)**" if r["number"] == results["chosen"] else ""
        lines.append(design_row(f"#{r['number']}{mark}", r))
    chosen = by_number.get(results["chosen"]) if results["chosen"] is not None else None
    lines += ["", f"Choice rule: {results['choice_rule']}."]
    if chosen is not None:
        o = chosen["objectives"]
        lines.append(
            f"Chosen: #{chosen['number']}: holds {chosen['metrics']['held_share']:.0%} of the grid, peak tension "
            f"{o['peak_over_rating']:.2f} "
            f"of its rating, torque margin {o['torque_margin']:.0%} of the motor's current limit, "
            f"{o['mass']:.2f} kg a vertebra ({o['mass'] / PROJECTED_MASS:.2f} times the projected 0.8 kg), "
            f"ratio mismatch {o['mismatch']:.0%}."
        )
    return "\n".join(lines)


def plot_front(results: dict, path: str | Path) -> Path:
    """Four panels, the workspace held against each other objective: every candidate (grey: infeasible), the
    front, the chosen design and the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = [r for r in results["records"] if r.get("metrics") is not None]
    front = set(results["front"])
    others = [(n, d, w) for n, d, w in OBJECTIVES if n != "held"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    paper = results["references"].get("paper")
    for ax, (name, direction, _) in zip(axes.ravel(), others):

        def xy(rs, name=name):
            return [r["objectives"][name] for r in rs], [(r.get("metrics") or {}).get("held_share", 0.0) for r in rs]

        bad = [r for r in records if not r["feasible"]]
        ok = [r for r in records if r["feasible"] and r["number"] not in front]
        on = [r for r in records if r["number"] in front]
        ax.scatter(*xy(bad), s=8, c="0.8", label="infeasible (tube, stiffness or pretension)")
        ax.scatter(*xy(ok), s=10, c="tab:blue", alpha=0.6, label="feasible")
        ax.scatter(*xy(on), s=22, c="tab:red", label="Pareto front")
        chosen = [r for r in records if r["number"] == results["chosen"]]
        if chosen:
            ax.scatter(*xy(chosen), s=160, marker="*", c="gold", edgecolors="k", zorder=5, label="chosen")
        if paper is not None:
            ax.scatter(*xy([paper]), s=60, marker="X", c="k", zorder=5, label="the paper's design")
        ax.set_xlabel(f"{name} ({direction})")
        ax.set_ylabel("workspace held")
        if name in ("peak_over_rating", "mismatch"):
            from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
        if name == "torque_margin":
            ax.set_xlim(left=max(-1.0, ax.get_xlim()[0]))
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"ultra-spine design: {results['candidates']} candidates, {len(front)} on the front")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def markdown_design(result: dict) -> str:
    """One evaluated design (`candidate.evaluate`'s result) in a few lines of markdown."""
    if result.get("metrics") is None:
        return f"design could not be built: {result['error']}"
    m = result["metrics"]
    lines = [HEADER, design_row("design", result), ""]
    c = m["counts"]
    lines.append(
        f"Grid {m['grid']} x {m['grid']} of |theta| <= {m['theta_max_rad']:g} rad per gap: {c['reached']} reached, "
        f"{c['collide']} with rods touching, {c['out_of_travel']} out of the spindles' travel, {c['no_equilibrium']} "
        f"without an equilibrium near the fitted angles, {c['no_ik']} without inverse statics. "
        f"Held: {m['held_share']:.0%} "
        f"(the IK's own tensions within the ratings: {m['ik_held_share']:.0%}; some tension set within them, "
        f"least_peak_tension with the pretension: {m['lp_held_share']:.0%}). The least-loaded cable keeps "
        f"{m['min_slack_N']:.1f} N above its spring's initial tension (taut: {m['slack_margin_N']:g} N or more)."
    )
    lp = m.get("least_peak_tension_N")
    if lp:
        parts = [f"{k}: {v['upright']:.1f} N upright, {v['workspace']:.1f} N over the workspace" for k, v in lp.items()]
        lines.append("Least peak tension (the rating every cable would need): " + "; ".join(parts) + ".")
    lines.append(
        f"Holding torque up to {m['max_torque_Nm']:.2f} N m against the motor's {m['motor_max_torque_Nm']:g} N m "
        f"(margin {m['torque_margin']:.0%}) and stall {m['motor_stall_torque_Nm']:g} N m "
        f"(margin {m['stall_margin']:.0%})."
    )
    worst = ", ".join(f"{r['spindle']} {r['largest_mismatch']:.0%}" for r in m["needed_ratios"])
    lines.append(f"Ratio mismatch at the workspace's edge: {worst}.")
    return "\n".join(lines)


def rated_yaml(result: dict, name: str = "rated", layout_ref: str | None = None) -> tuple[str, str]:
    """The chosen design (`candidate.evaluate`'s full result) as (spine config YAML, layout YAML), each number
    with its reason in a comment; the spine config names its layout `layout_ref` (default `name`: the shipped
    configs/actuation/<name>.yaml), the layout file is called `name`."""
    from .candidate import design_from_mapping  # noqa: F401  (the same keys)

    return _spine_yaml(result, name, layout_ref or name), _layout_yaml(result, name)


def _spring_note(x: dict) -> str:
    """A spring (its `to_dict`) in words for a config's comment: a stated one's name, K [N/m] and rating [N];
    a music-wire one's wire and outer diameters [in], coils, initial tension [N] and length at its rating [in]."""
    if x["kind"] == "stated":
        return f"{x['name']} spring, {x['stiffness_N_per_m']:.0f} N/m, {x['rated_load_N']:.1f} N"
    return (
        f"music wire (ASTM A228) {x['wire_diameter_in']:.3f} in, {x['outer_diameter_in']:.3f} in OD, "
        f"{x['active_coils']:g} active coils, initial tension {x['initial_tension_N']:.1f} N; "
        f"{x['rated_length_in']:.2f} in long at its rating"
    )


def _spine_yaml(result: dict, name: str, layout_ref: str) -> str:
    """`rated_yaml`'s spine config: the design's spacing [m], mass [kg], springs' K [N/m] and ratings [N] and
    pretension [N/m] over its base spine config's other numbers, naming its layout `layout_ref`."""
    from ultra_spine_env.config import load_spine_config

    d, m, o = result["design"], result["metrics"], result["objectives"]
    base = load_spine_config(d["base_spine"])
    v, s = d["springs"]["vertical"], d["springs"]["saddle"]

    qv = d.get("q_min_vertical_N_per_m")
    c = m["counts"]
    lines = [
        "# The ULTRA Spine as `ultra-spine design` chose it (docs/design-study.md): a spine whose springs,",
        "# pretension,"
        f" drums and mass hold Bend's workspace (|theta| <= {m['theta_max_rad']:g} rad per gap, a {m['grid']} x "
        f"{m['grid']} grid) within their ratings:",
        f"# {m['held_share']:.0%} of the grid held ({c['reached']} poses reached, {c['collide']} with rods touching), "
        f"the largest tension {o['peak_over_rating']:.2f} of its rating,",
        f"# holding torque up to {m['max_torque_Nm']:.2f} N m ({o['torque_margin']:.0%} below the motor's "
        f"{m['motor_max_torque_Nm']:g} N m), drum ratios within {o['mismatch']:.0%} of the exact IK's.",
        f"# The other numbers are the paper's (configs/spine/{d['base_spine']}.yaml). Units: m, kg, N, s.",
        f"n_vertebrae: {base.n_vertebrae}",
        f"edge_length: {base.edge_length:g}     # [m] the paper's tetrahedra",
        f"spacing: {d['spacing_m']:g}         # [m] upright centroid spacing (the paper: 0.075)",
        f"mass: {d['mass_kg']:g}              # [kg] per vertebra: what these springs hold "
        f"({d['mass_kg'] / PROJECTED_MASS:.2f} x the paper's projected 0.8 kg)",
        f"stiffness: {v['stiffness_N_per_m']:.1f}     # [N/m] K of the vertical cables: {_spring_note(v)}",
    ]
    if s["stiffness_N_per_m"] != v["stiffness_N_per_m"]:
        lines += [
            "spring_stiffnesses:     # [N/m] K per cable kind where it differs from `stiffness`",
            f"  saddle: {s['stiffness_N_per_m']:.1f}        # {_spring_note(s)}",
        ]
    lines += [
        f"damping: {base.damping:g}           # [N s/m] NTRT's value (not in the paper)",
        f"q_min: {d['q_min_N_per_m']:g}            # [N/m] minimum force density of the inverse statics: the "
        "saddles' pretension",
    ]
    if qv is not None and qv != d["q_min_N_per_m"]:
        lines += [
            "q_mins:                 # [N/m] per cable kind over q_min",
            f"  vertical: {qv:g}        # the actuated verticals pretensioned "
            + ("harder" if qv > d["q_min_N_per_m"] else "less")
            + ": the drums' mismatch leaves them taut",
        ]
    lines += [
        f"gravity: {base.gravity:g}",
        "cable_model: routed     # the prototype's cables (the envs' default)",
        f"rod_radius: {base.rod_radius:g}  # [m] Table 3's 0.5 in tubes",
        f"tension_limit: {base.tension_limit:g}    # [N] the simulation's overload limit, far above any rating",
        f"spring_rating: {v['rated_load_N']:.1f}     # [N] the vertical springs' rated load (45 % of the wire's "
        "strength, Wahl-corrected)",
    ]
    if s["rated_load_N"] != v["rated_load_N"]:
        lines += [
            "spring_ratings:         # [N] per cable kind over spring_rating",
            f"  saddle: {s['rated_load_N']:.1f}",
        ]
    where = f"configs/actuation/{layout_ref}.yaml" if layout_ref == name else "the layout file beside this one"
    lines.append(f"layout: {layout_ref}          # {where}: its drums and radius (an env uses it unless given one)")
    return "\n".join(lines) + "\n"


def _layout_yaml(result: dict, name: str) -> str:
    """`rated_yaml`'s layout file `name`: the design's layout with its drum ratios and drum radius [m], the layout's
    motor [N m, rad/s] and spindles' travel [rad]."""
    from ultra_spine_env.actuation import load_layout

    d, m, o = result["design"], result["metrics"], result["objectives"]
    layout = load_layout(d["layout"])
    ratios = result["ratios"]
    how = {
        "layout": f"the layout's own ratios ({d['layout']}.yaml)",
        "table2": "the paper's Table 2 ratios, 1:2.03:3.26:4.66",
        "fitted": "ratios fitted to the exact IK's needs at the workspace's edge",
    }.get(d["ratios"] if isinstance(d["ratios"], str) else "", "the ratios given")
    ll = [
        f"# The drums of the `{name}` spine (configs/spine/{name}.yaml, docs/design-study.md): the `{d['layout']}`",
        f"# layout with {how} (within {o['mismatch']:.0%} of what the exact IK needs at the workspace's edge,",
        "# elongating and contracting cables alike), on a drum radius at which the workspace's farthest pose takes",
        f"# {m['max_travel_share']:.0%} of the spindles' travel.",
        f"name: {name}",
        f"drum_radius: {d['drum_radius_m']:.5f}     # [m] smallest drum radius X (the paper's Eq. 12: 0.01116)",
        f"motor:                    # at the spindle, as configs/actuation/{d['layout']}.yaml",
        f"  max_torque: {layout.motor.max_torque:g}       # [N m] the paper's current limit",
        f"  stall_torque: {layout.motor.stall_torque:g}     # [N m]",
        f"  no_load_speed: {layout.motor.no_load_speed:g}     # [rad/s]",
        f"  max_speed: {layout.motor.max_speed:g}          # [rad/s] spindle speed at action 1",
        "spindles:",
    ]
    for sp, rs in zip(layout.spindles, ratios):
        ll.append(f"  - name: {sp.name}")
        if sp.vertebra:
            ll.append(f"    vertebra: {sp.vertebra}")
            ll.append(f"    mass: {sp.mass:g}")
        ll.append(f"    travel: [{sp.travel[0]:g}, {sp.travel[1]:g}]   # [rad]")
        ll.append("    windings:")
        for w, r in zip(sp.windings, rs):
            ll.append(f"      - {{column: {w.column}, vertebra: {w.vertebra}, ratio: {r:g}}}")
    return "\n".join(ll) + "\n"


def write_rated_configs(result: dict, folder: str | Path, name: str = "rated") -> tuple[Path, Path]:
    """Write the chosen design's spine config (rated_spine.yaml, naming its layout by a path beside it) and layout
    (rated_layout.yaml) into `folder`; copy them to configs/spine/<name>.yaml and configs/actuation/<name>.yaml
    (naming the layout `name`) to ship them."""
    folder = Path(folder)
    spine_text, layout_text = rated_yaml(result, name, layout_ref="rated_layout.yaml")
    spine_path, layout_path = folder / "rated_spine.yaml", folder / "rated_layout.yaml"
    spine_path.write_text(spine_text)
    layout_path.write_text(layout_text)
    return spine_path, layout_path
