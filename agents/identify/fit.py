"""Identification: the hardware that best explains a recorded log, by least squares over the project's own
statics, with intervals and an honest account of what the data determine (docs/lab.md).

**The data.** The log's holds (`find_holds`: stretches where every spindle stands still for at least
`min_hold` [s]; the first `skip` [s] of each dropped) give, per hold, the spindle angles and each measured
vertebra's mean position and orientation.

**The model.** At hold h the spine rests at the equilibrium of forward statics (`ForwardStatics.solve`) for
the rest lengths L0 = L0_neutral + offset - X G phi_h, spring constants K and masses m. The parameters
(`Parameters`), each with a Gaussian prior centred on the nominal value (`Priors`, the robot's tolerances):

| parameter | count (`columns`) | unit | prior sd (default) |
|---|---:|---|---|
| drum ratio error G / G_nominal - 1 of each wound drum | 16 | - | 0.1 |
| spring constant error K / K_nominal - 1 of each cable | 32 | - | 0.1 |
| rest-length offset of each cable | 32 | m | 0.003 |
| mass error m / m_nominal - 1 of each moving vertebra | 4 | - | 0.1 |

The residual is each hold's measured minus predicted centroid [m] and rotation vector [rad] of the measured
vertebrae, each over its noise (white noise estimated from the log's sample-to-sample differences within the
holds, over the square root of the hold's samples), and the priors' (parameter - nominal) / prior sd. It is
minimised by `mujoco.minimize.least_squares` (Levenberg-Marquardt with box bounds) with the analytic Jacobian
(forward statics' sensitivity: dx = -J^-1 dr/dtheta, `StaticsModel.jacobian`), then reweighted once so that
position and rotation residuals each match their noise.

**The intervals.** The posterior covariance is (J^T J + P)^-1 at the optimum (P the priors' precision), scaled by
the residual's reduced chi-square where it exceeds 1 (sway left in the holds, model error); 95 % intervals are
+-1.96 sd. No kinematic data determine the common scale of all springs and all masses (K -> aK, m -> am leaves
every equilibrium and every motion alone: statics and dynamics see K/m), so the report reparameterises
(`Parameters.reported`): each spring as K / K_nominal over the mean mass scale (`stiffness_per_mass`, what the
data see), each vertebra's share of the mass (`mass_share`), and the common `mass_scale`, which only the priors
fix (or the masses weighed: `--masses`, a mass prior of 0.5 %). The hardware file holds the estimates of K and
m themselves, whose ratios are the identified ones. A reported quantity is **determined** when the data shrink
its prior sd at least `DETERMINED` times (3); the others keep their intervals, marked undetermined, and the
directions of parameter space the data hardly see (`Identification.undetermined`, eigenvectors of the
prior-whitened information below 1) are named. Also not determined: damping and eyelet friction (the holds are
static and the statics frictionless); the actuation delay is identified apart, from the spindle angles' lag
behind recorded commands (`estimate_delay`). A log of the top vertebra alone gives 6 of
the 24 numbers per hold: the drum ratios are still determined, the springs and offsets of cables between
lower vertebrae largely not (the report says which).

`mujoco.sysid` is not used: its residuals come from rollouts of an `MjModel` (`mujoco.rollout`), and this
model's cable law runs in Python between MuJoCo's stages (its custom rollout hook could call `SpineBatch`,
but the holds are a statics problem: one forward statics solve per hold, against a 30 s rollout per
parameter for a finite-difference Jacobian); its `calculate_intervals` has one noise level for every
residual and no priors. `mujoco.minimize.least_squares`, which it uses, is used directly.

The job is split by module: the data (the holds, `find_holds`, `Holds`) in `ultra_spine_agents.identify.holds`,
the model (`Parameters`, `Priors`, `StaticsModel`) in `ultra_spine_agents.identify.model`; this module holds the
fit itself (`identify`: the least squares, the posterior, the reports), the actuation delay (`estimate_delay`) and
`equilibrium_tip`, and re-exports the other two's public names.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.hardware_file import HardwareSpec
from ultra_spine_env.rotations import log_map

from .holds import NOISE_FLOOR, SWAY_GRID, SWAY_ZETA, Holds, find_holds, sway_fit
from .mocap import LogError, MocapLog
from .model import SOLVE_TOL, Parameters, Priors, StaticsModel

#: A parameter is determined when the data shrink its prior sd at least this many times.
DETERMINED = 3.0
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: The fit's stages: the priors' sd times these (module docstring of `identify`'s homotopy).
PRIOR_HOMOTOPY = (0.2, 1.0)


@dataclass
class ParameterReport:
    """One parameter of an identification: estimate, 95 % interval half-width, prior and posterior sd, whether
    the data determine it, and (in a study) the true value."""

    name: str
    kind: str
    estimate: float
    half_width: float
    prior_sd: float
    posterior_sd: float
    determined: bool
    truth: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d = {
            "name": self.name,
            "kind": self.kind,
            "estimate": self.estimate,
            "ci95": [self.estimate - self.half_width, self.estimate + self.half_width],
            "prior_sd": self.prior_sd,
            "posterior_sd": self.posterior_sd,
            "determined": self.determined,
        }
        if self.truth is not None:
            d["truth"] = self.truth
        return d


@dataclass
class Identification:
    """What `identify` found: the hardware (`spec`, the estimates), each parameter's report, the fit's figures and
    what the data do not determine."""

    spec: HardwareSpec
    parameters: list[ParameterReport]
    theta: np.ndarray
    covariance: np.ndarray
    holds: Holds
    residual_rms: tuple[float, float]  # [m, rad] per hold mean, over the measured vertebrae
    chi2_scale: float
    undetermined: list[str]
    seconds: float
    iterations: int
    delay: tuple[float, float] | None = None  # (estimate, 95 % half-width) [s], from recorded commands
    predictions: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready account (what the hardware file's `identification` holds)."""
        kinds = {}
        for kind in Parameters.REPORTED:
            rows = [p for p in self.parameters if p.kind == kind]
            kinds[kind] = {
                "count": len(rows),
                "determined": sum(p.determined for p in rows),
                "median_half_width": float(np.median([p.half_width for p in rows])) if rows else None,
            }
        return {
            "holds": len(self.holds),
            "vertebrae": list(self.holds.vertebrae),
            "noise_per_sample": {"position_m": self.holds.noise[0], "rotation_rad": self.holds.noise[1]},
            "residual_rms": {"position_m": self.residual_rms[0], "rotation_rad": self.residual_rms[1]},
            "chi2_scale": self.chi2_scale,
            "seconds": self.seconds,
            "iterations": self.iterations,
            "kinds": kinds,
            "undetermined": self.undetermined,
            "actuation_delay_s": None
            if self.delay is None
            else {"estimate": self.delay[0], "ci95_half": self.delay[1]},
            "not_identified": [
                "damping (the holds are static)",
                "eyelet friction (the statics are frictionless)",
                "the common scale of springs and masses (only K/m is seen: set by the priors, or by weighed masses)",
            ],
            "parameters": [p.to_dict() for p in self.parameters],
        }


def _describe_direction(v: np.ndarray, params: Parameters, top: int = 4) -> str:
    """A direction `v` (n,) of parameter space by its largest parameters (signed, at most `top`, until 80 % of its
    square), and the kinds of parameter it touches."""
    order = np.argsort(-np.abs(v))
    total = float(np.sum(v * v))
    parts, share = [], 0.0
    for i in order[:top]:
        share += float(v[i] ** 2) / total
        parts.append(f"{'+' if v[i] > 0 else '-'}{params.names[i]}")
        if share > 0.8:
            break
    kinds = sorted({params.kinds[i] for i in order[: max(top, 8)] if v[i] ** 2 / total > 0.02})
    return f"{' '.join(parts)} (kinds: {', '.join(kinds)})"


def identify(
    log: MocapLog,
    design: Any,
    priors: Priors = Priors(),  # noqa: B008 (a frozen dataclass, in .model: ruff cannot see it is immutable)
    base: HardwareSpec | None = None,
    holds: Holds | None = None,
    max_iter: int = 40,
    truth: HardwareSpec | None = None,
) -> Identification:
    """Fit the hardware of `design`'s robot to `log` (module docstring).

    Args:
        log: the recorded log (checked).
        design: the nominal robot (`plant.SpineDesign`) the log was recorded on.
        priors: each parameter's prior sd.
        base: the hardware the priors centre on and the undetermined parts keep (damping, friction, delay);
            default nominal.
        holds: the holds (default `find_holds(log)`).
        max_iter: Levenberg-Marquardt iterations.
        truth: the robot's true hardware, where known (a study): reported beside each estimate.

    Raises:
        LogError: the log is not usable (`find_holds`, `MocapLog.check`), or no equilibrium fits it.
    """
    start = time.perf_counter()
    log.check(design.spine_cfg.n_vertebrae, design.actuation.travel)
    if log.phi.shape[1] != design.n_spindles:
        raise LogError(
            f"log {log.source} has {log.phi.shape[1]} spindles, layout {design.layout.name!r} {design.n_spindles}"
        )
    holds = find_holds(log) if holds is None else holds
    params = Parameters(design, base)
    model = StaticsModel(design, holds, params)
    sd = params.prior_sd(priors)
    theta, poses, iterations = _fit(model, sd, log.source, max_iter)
    C, JtJ, scale = _posterior(model, theta, poses, sd)
    undetermined = _undetermined(JtJ, sd, params)
    reports = _parameter_reports(params, theta, C, sd, truth)
    pred, residual_rms = _predictions(model, theta)
    delay = estimate_delay(log, design.timestep) if log.commands is not None else None
    elapsed = time.perf_counter() - start
    ident = Identification(
        spec=params.spec(theta, source=f"identified from {log.source}"),
        parameters=reports,
        theta=theta,
        covariance=C,
        holds=holds,
        residual_rms=residual_rms,
        chi2_scale=scale,
        undetermined=undetermined,
        seconds=elapsed,
        iterations=iterations,
        delay=delay,
        predictions=pred,
    )
    spec = ident.spec
    if delay is not None:
        spec = spec.with_changes(delay=max(0.0, delay[0]))
    ident.spec = spec.with_changes(identification=ident.summary())
    return ident


def _fit(
    model: StaticsModel, sd: np.ndarray, source: str, max_iter: int
) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], int]:
    """The least-squares fit of theta to `model`'s holds under the priors' sd `sd` (n,) (module docstring): from
    the nominal robot, through the priors' homotopy (`PRIOR_HOMOTOPY`), then reweighted (at most twice) so that
    position and rotation residuals each match their noise.

    Args:
        source: the log's name, for the errors.
        max_iter: Levenberg-Marquardt iterations per stage.

    Returns:
        (theta (n,), the holds' equilibria (R, p) at theta, Levenberg-Marquardt iterations in all).

    Raises:
        LogError: the nominal or the fitted robot has no equilibrium at some hold.
    """
    import mujoco.minimize as mjmin

    params, holds = model.params, model.holds
    lo, hi = params.bounds()
    n_data = len(holds) * len(holds.vertebrae) * 6
    state: dict[bytes, Any] = {}  # the equilibria of the last residual evaluations, for the Jacobian
    prior_sd = [sd]  # the priors' sd of the current stage

    def full_residual(theta: np.ndarray) -> np.ndarray:
        try:
            poses = model.poses(theta)
        except ForwardStaticsError:
            return np.full(n_data + params.n, 1e6)
        state[theta.tobytes()] = poses
        return np.concatenate([model.residual(theta, poses), theta / prior_sd[0]])

    def residual(x: np.ndarray) -> np.ndarray:
        return np.stack([full_residual(x[:, k]) for k in range(x.shape[1])], axis=1)

    def jacobian(x: np.ndarray, r: np.ndarray) -> np.ndarray:
        theta = x[:, 0]
        poses = state.get(theta.tobytes())
        if poses is None:
            poses = model.poses(theta)
        model.accept(poses)
        state.clear()
        return np.vstack([model.jacobian(theta, poses), np.diag(1.0 / prior_sd[0])])

    theta = np.zeros(params.n)
    try:
        model.accept(model.poses(theta, robust=True))
    except ForwardStaticsError:
        raise LogError(f"log {source}: the nominal robot has no equilibrium at some hold's spindle angles") from None
    iterations = 0

    def fit(theta: np.ndarray, prior_scale: float) -> tuple[np.ndarray, list]:
        nonlocal iterations
        prior_sd[0] = sd * prior_scale
        x, trace = mjmin.least_squares(
            theta, residual, bounds=(lo, hi), jacobian=jacobian, max_iter=max_iter, verbose=0, xtol=1e-10, gtol=1e-10
        )
        iterations += len(trace)
        theta = np.asarray(x, dtype=float).ravel()
        try:
            poses = model.poses(theta, robust=True)
        except ForwardStaticsError:
            raise LogError(f"log {source}: no equilibrium of the fitted hardware at some hold") from None
        model.accept(poses)
        return theta, poses

    # A homotopy in the priors: first near the nominal robot (priors PRIOR_HOMOTOPY times as tight), then free. A
    # fit from the nominal robot straight away can wander where a cable goes slack at every hold, its parameters
    # lose their gradient, and Levenberg-Marquardt stops in a local minimum.
    for scale in PRIOR_HOMOTOPY:
        theta, poses = fit(theta, scale)
    for _ in range(2):  # reweigh position against rotation by their residuals, fit again
        r = model.residual(theta, poses).reshape(len(holds), len(holds.vertebrae), 6)
        rms_pos = float(np.sqrt(np.mean(r[..., :3] ** 2)))
        rms_rot = float(np.sqrt(np.mean(r[..., 3:] ** 2)))
        new = (model.noise[0] * max(rms_pos, 1.0), model.noise[1] * max(rms_rot, 1.0))
        if np.allclose(new, model.noise, rtol=0.05):
            break
        model.set_noise(*new)
        theta, poses = fit(theta, 1.0)
    return theta, poses, iterations


def _posterior(
    model: StaticsModel, theta: np.ndarray, poses: list[tuple[np.ndarray, np.ndarray]], sd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """The posterior covariance of theta at the optimum (module docstring: (J^T J + P)^-1, P the priors' precision
    from their sd `sd` (n,), scaled by the reduced chi-square where it exceeds 1).

    Returns:
        (covariance (n, n), the data's information J^T J (n, n), the chi-square scale >= 1).
    """
    J = model.jacobian(theta, poses)
    r = model.residual(theta, poses)
    P = np.diag(1.0 / sd**2)
    JtJ = J.T @ J
    H = JtJ + P
    Hinv = np.linalg.inv(H)
    p_eff = float(np.trace(JtJ @ Hinv))
    dof = max(len(r) - p_eff, 1.0)
    chi2 = float(r @ r) / dof
    scale = max(chi2, 1.0)
    return Hinv * scale, JtJ, scale


def _undetermined(JtJ: np.ndarray, sd: np.ndarray, params: Parameters) -> list[str]:
    """What the data hardly see: the prior-whitened information's eigenvectors with eigenvalue below 1, each named
    by its largest parameters (`_describe_direction`), the least seen first. `sd` (n,) is the priors' sd."""
    Dm = np.diag(sd)
    lam, V = np.linalg.eigh(Dm @ JtJ @ Dm)
    return [
        f"{_describe_direction(Dm @ V[:, i], params)}: data information {max(float(lam[i]), 0.0):.2g} of the prior's"
        for i in np.argsort(lam)
        if lam[i] < 1.0
    ]


def _parameter_reports(
    params: Parameters, theta: np.ndarray, C: np.ndarray, sd: np.ndarray, truth: HardwareSpec | None
) -> list[ParameterReport]:
    """Each reported quantity (`Parameters.reported`) at theta: its estimate, 95 % interval from the covariance
    `C` (n, n), prior sd (from `sd` (n,)) and posterior sd, whether determined (`DETERMINED`), and the true value
    where `truth` is known."""
    names, kinds, values, T = params.reported(theta)
    C_rep = T @ C @ T.T
    prior_rep = np.sqrt(np.diag(T @ np.diag(sd**2) @ T.T))
    post_rep = np.sqrt(np.diag(C_rep))
    true_rep = params.reported(params.truth(truth))[2] if truth is not None else None
    return [
        ParameterReport(
            names[i],
            kinds[i],
            float(values[i]),
            float(Z95 * post_rep[i]),
            float(prior_rep[i]),
            float(post_rep[i]),
            bool(post_rep[i] * DETERMINED <= prior_rep[i]),
            None if true_rep is None else float(true_rep[i]),
        )
        for i in range(len(names))
    ]


def _predictions(
    model: StaticsModel, theta: np.ndarray
) -> tuple[list[tuple[np.ndarray, np.ndarray]], tuple[float, float]]:
    """The holds' predicted equilibria (R, p) at theta, and the rms of measured minus predicted centroid [m] and
    rotation vector [rad] over the holds' measured vertebrae."""
    H = model.holds
    pred = model.poses(theta)
    err_p = np.concatenate([H.p[h, j] - pred[h][1][v + 1] for h in range(len(H)) for j, v in enumerate(model.rows)])
    err_r = np.concatenate(
        [log_map(H.R[h, j] @ pred[h][0][v + 1].T) for h in range(len(H)) for j, v in enumerate(model.rows)]
    )
    return pred, (float(np.sqrt(np.mean(err_p**2))), float(np.sqrt(np.mean(err_r**2))))


def estimate_delay(log: MocapLog, timestep: float, most: float = 0.3) -> tuple[float, float] | None:
    """The actuation delay [s] (estimate, 95 % half-width) from the spindle angles' lag behind the recorded
    commands: the delay d on a grid of `timestep` [s] up to `most` [s] whose delayed commands, integrated, best
    match the angles' increments (least squares), its interval from the curvature of that fit. None without
    commands or without motion."""
    if log.commands is None:
        return None
    t, w, phi = log.time, log.commands, log.phi
    inc = np.diff(phi, axis=0)
    if np.max(np.abs(inc)) < 1e-9:
        return None
    grid = np.arange(0.0, most + 0.5 * timestep, timestep)
    sse = []
    fine = np.arange(t[0], t[-1], timestep / 4)
    # The command at time tau is the last sample's command at or before tau.
    for d in grid:
        idx = np.searchsorted(t, fine - d, side="right") - 1
        wd = np.where((idx >= 0)[:, None], w[np.clip(idx, 0, len(t) - 1)], 0.0)
        cum = np.concatenate([np.zeros((1, w.shape[1])), np.cumsum(wd, axis=0) * (timestep / 4)])
        at = np.searchsorted(fine, t, side="left")
        pred = np.diff(cum[np.clip(at, 0, len(cum) - 1)], axis=0)
        sse.append(float(np.sum((inc - pred) ** 2)))
    sse = np.array(sse)
    k = int(np.argmin(sse))
    m = inc.size
    s2 = sse[k] / max(m - 1, 1)
    if 0 < k < len(grid) - 1:
        curv = (sse[k - 1] - 2 * sse[k] + sse[k + 1]) / timestep**2
        half = Z95 * math.sqrt(2.0 * s2 / curv) if curv > 0 else timestep
    else:
        half = timestep
    return float(grid[k]), float(max(half, timestep / 2))


def equilibrium_tip(design: Any, spec: HardwareSpec, phi: np.ndarray, init=None) -> tuple[np.ndarray, np.ndarray]:
    """The top vertebra's rotation (3, 3) and centroid (3,) [m] at rest with the spindles at `phi` [rad], for the
    hardware `spec` (forward statics)."""
    rest = spec.rest_lengths(design, phi)
    R, p, _ = design.forward.solve(rest, init=init, stiffness=spec.stiffness, mass=spec.masses(design))
    return R[-1], p[-1]


__all__ = [
    "DETERMINED",
    "NOISE_FLOOR",
    "PRIOR_HOMOTOPY",
    "SOLVE_TOL",
    "SWAY_GRID",
    "SWAY_ZETA",
    "Z95",
    "Holds",
    "Identification",
    "ParameterReport",
    "Parameters",
    "Priors",
    "StaticsModel",
    "equilibrium_tip",
    "estimate_delay",
    "find_holds",
    "identify",
    "sway_fit",
]
