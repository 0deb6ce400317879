"""An identification as text and as a figure: the parameter table and the fit against the data (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ultra_spine_env.rotations import log_map

from .fit import Identification

UNITS = {
    "gear": ("%", 100.0),
    "stiffness_per_mass": ("%", 100.0),
    "rest_offset": ("mm", 1e3),
    "mass_share": ("%", 100.0),
    "mass_scale": ("%", 100.0),
}


def format_identification(ident: Identification, every: bool = False) -> str:
    """The identification in lines: the fit's figures, each kind's determined count and median interval, the
    drum ratios one by one (every parameter with `every`), what the data do not determine."""
    h = ident.holds
    s = ident.summary()
    lines = [
        f"{len(h)} holds of vertebrae {', '.join(map(str, h.vertebrae))}; noise per sample {h.noise[0] * 1e3:.3f} mm, "
        f"{h.noise[1] * 1e3:.3f} mrad; fit residual (hold means) {ident.residual_rms[0] * 1e3:.3f} mm, "
        f"{ident.residual_rms[1] * 1e3:.3f} mrad rms; intervals scaled by {ident.chi2_scale:.2f}; "
        f"{ident.iterations} iterations, {ident.seconds:.1f} s",
    ]
    for kind, k in s["kinds"].items():
        unit, f = UNITS[kind]
        lines.append(
            f"  {kind}: {k['determined']} of {k['count']} determined (posterior sd <= prior sd / 3); median 95 % "
            f"half-width {k['median_half_width'] * f:.3g} {unit}"
        )
    lines.append("  parameter (error from nominal)            estimate      95 % interval       determined")
    for p in ident.parameters:
        if not every and p.kind != "gear":
            continue
        unit, f = UNITS[p.kind]
        truth = "" if p.truth is None else f"   true {p.truth * f:+.3f}"
        lines.append(
            f"  {p.name:<40s} {p.estimate * f:+8.3f} {unit:<2s} [{(p.estimate - p.half_width) * f:+8.3f}, "
            f"{(p.estimate + p.half_width) * f:+8.3f}]  {'yes' if p.determined else 'no '}{truth}"
        )
    if ident.delay is not None:
        lines.append(f"  actuation delay: {ident.delay[0] * 1e3:.0f} ms +- {ident.delay[1] * 1e3:.0f} ms")
    else:
        lines.append("  actuation delay: not determined (the log records no commands)")
    lines.append("not determined by these data (directions of parameter space, largest loadings first):")
    lines += [f"  {u}" for u in ident.undetermined[:4]] or ["  (none)"]
    lines += [f"  {x}" for x in s["not_identified"]]
    return "\n".join(lines)


def plot_fit(ident: Identification, path: str | Path, dpi: int = 110) -> Path:
    """The fit against the data: per hold, the top measured vertebra's measured and fitted centroid, every
    measured vertebra's position and rotation residual (against the noise of a hold's mean), and the drum ratio
    errors with their 95 % intervals (and true values, where known). Written whole or not at all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = ident.holds
    pred = ident.predictions
    rows = [v - 1 for v in h.vertebrae]
    top = len(rows) - 1
    k = np.arange(len(h))
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    ax = axes[0, 0]
    for c, name in enumerate("xyz"):
        ax.plot(k, h.p[:, top, c] * 1e3, "o", label=f"{name} measured", color=f"C{c}")
        ax.plot(k, [pred[i][1][rows[top] + 1][c] * 1e3 for i in k], "x", color=f"C{c}", ms=9, label=f"{name} fitted")
    ax.set(xlabel="hold", ylabel="mm", title=f"vertebra {h.vertebrae[top]}: centroid at each hold")
    ax.legend(fontsize=7, ncol=3)
    ax = axes[0, 1]
    for j, v in enumerate(rows):
        err = [np.linalg.norm(h.p[i, j] - pred[i][1][v + 1]) * 1e3 for i in k]
        ax.plot(k, err, "o-", label=f"vertebra {v + 1}")
    ax.plot(k, h.noise[0] * 1e3 * np.sqrt(3.0 / h.n), "k--", label="noise of a hold's mean (3 axes)")
    ax.set(xlabel="hold", ylabel="mm", title="position residual |measured - fitted|")
    ax.legend(fontsize=7)
    ax = axes[1, 0]
    for j, v in enumerate(rows):
        err = [np.linalg.norm(log_map(h.R[i, j] @ pred[i][0][v + 1].T)) * 1e3 for i in k]
        ax.plot(k, err, "o-", label=f"vertebra {v + 1}")
    ax.plot(k, h.noise[1] * 1e3 * np.sqrt(3.0 / h.n), "k--", label="noise of a hold's mean (3 axes)")
    ax.set(xlabel="hold", ylabel="mrad", title="rotation residual")
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    gear = [p for p in ident.parameters if p.kind == "gear"]
    x = np.arange(len(gear))
    ax.errorbar(
        x,
        [100 * p.estimate for p in gear],
        yerr=[100 * p.half_width for p in gear],
        fmt="o",
        capsize=3,
        label="identified, 95 % interval",
    )
    if gear and gear[0].truth is not None:
        ax.plot(x, [100 * p.truth for p in gear], "rx", label="true")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xticks(x, [p.name.split(" ")[1].split("@")[0] for p in gear], rotation=90, fontsize=6)
    ax.set(ylabel="%", title="drum ratio error G / G_nominal - 1")
    ax.legend(fontsize=7)
    fig.suptitle(ident.spec.source or "identification", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(path)
    return path
