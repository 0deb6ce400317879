"""What friction in the routing costs the model-based controllers: `ik_open_loop` and `ik_feedback` on Bend's
paired episodes at each eyelet friction coefficient (the capstan law of docs/design.md §2), and a plot of
their final errors against it.

The paper's conclusion names friction in the cable routing as the first thing the prototype must face; the
open-loop IK assumes frictionless eyelets (a cable's tension is the same on every segment), feedback can
correct what friction leaves. Errors [rad, m], coefficients dimensionless.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from ..evaluation.paired import EVAL_SEED, ControllerSpec, evaluate_many

#: The coefficients of the sweep: frictionless, PTFE-like (0.05-0.1), steel on steel or aluminium (0.2-0.3).
COEFFICIENTS = (0.0, 0.05, 0.1, 0.2, 0.3)
CONTROLLERS = ("ik_open_loop", "ik_feedback")
ENV_ID = "UltraSpine/Bend-v3"


def friction_sweep(
    coefficients: Sequence[float] = COEFFICIENTS,
    episodes: int = 50,
    seed: int = EVAL_SEED,
    env_kwargs: dict | None = None,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """`CONTROLLERS` on `episodes` paired episodes of Bend per eyelet friction coefficient (`env_kwargs` besides,
    e.g. a randomisation; default: exact hardware, so that friction is the only mismatch besides the ratios').

    Returns a JSON-ready dict: per coefficient and controller, the success rate and the mean, median and 95th
    percentile of the final orientation [rad] and position [m] errors.
    """
    specs = [ControllerSpec("baseline", name) for name in CONTROLLERS]
    rows = []
    for mu in coefficients:
        kwargs = {**(env_kwargs or {}), "eyelet_friction": float(mu)}
        results = evaluate_many(specs, ENV_ID, episodes, seed, kwargs, workers=workers)
        row: dict = {"eyelet_friction": float(mu)}
        for label, (summary, _) in results.items():
            row[label] = {
                "success_rate": summary["success_rate"],
                "orientation_error_rad": summary["orientation_error_rad"],
                "position_error_m": summary["position_error_m"],
                "peak_motor_torque_Nm": summary["peak_motor_torque_Nm"],
            }
        rows.append(row)
        if progress is not None:
            progress(
                f"eyelet friction {mu:g}: "
                + ", ".join(f"{c} {row[c]['success_rate']:.0%} success" for c in CONTROLLERS if c in row)
            )
    return {
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs or {},
        "episodes": episodes,
        "seed": seed,
        "controllers": list(CONTROLLERS),
        "rows": rows,
    }


def markdown_friction(sweep: dict) -> str:
    """The sweep as a markdown table: one row per coefficient, success and mean final errors per controller."""
    head = ["eyelet friction μ"] + [
        f"`{c}` success / orientation error mean [mrad] / position error mean [mm]" for c in sweep["controllers"]
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in sweep["rows"]:
        cells = [f"{row['eyelet_friction']:g}"]
        for c in sweep["controllers"]:
            r = row[c]
            cells.append(
                f"{r['success_rate']:.0%} / {r['orientation_error_rad']['mean'] * 1e3:.1f} / "
                f"{r['position_error_m']['mean'] * 1e3:.2f}"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_friction(sweep: dict, path: str | Path) -> Path:
    """Final orientation and position errors (mean, with the 95th percentile dashed) and success against the
    eyelet friction coefficient, one line per controller; written to `path` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mu = [r["eyelet_friction"] for r in sweep["rows"]]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for c, color in zip(sweep["controllers"], ("tab:orange", "tab:blue")):
        rows = [r[c] for r in sweep["rows"]]
        for ax, key, scale in ((axes[0], "orientation_error_rad", 1e3), (axes[1], "position_error_m", 1e3)):
            ax.plot(mu, [r[key]["mean"] * scale for r in rows], "o-", color=color, label=f"{c} mean")
            ax.plot(mu, [r[key]["p95"] * scale for r in rows], "--", color=color, alpha=0.6, label=f"{c} p95")
        axes[2].plot(mu, [100 * r["success_rate"] for r in rows], "o-", color=color, label=c)
    axes[0].set_ylabel("final tip orientation error [mrad]")
    axes[1].set_ylabel("final tip position error [mm]")
    axes[2].set_ylabel("success [%]")
    for ax in axes:
        ax.set_xlabel("eyelet friction coefficient μ")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[2].legend(fontsize=7)
    fig.suptitle(
        f"{sweep['env_id']}: {sweep['episodes']} paired episodes per μ from seed {sweep['seed']}"
        + (f", {sweep['env_kwargs']}" if sweep["env_kwargs"] else ", exact hardware"),
        fontsize=9,
    )
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
