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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.hardware_file import HardwareSpec
from ultra_spine_env.rotations import exp_map, log_map

from .mocap import LogError, MocapLog

#: A parameter is determined when the data shrink its prior sd at least this many times.
DETERMINED = 3.0
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: Forward statics' tolerance in the fit [N, N m]: near a cable's slack point the residual is not smooth and Newton
#: may stall short of the default 1e-9; 1e-7 N moves a vertebra by some 0.1 nm, far below any motion capture's noise.
SOLVE_TOL = 1e-7
#: The fit's stages: the priors' sd times these (module docstring of `identify`'s homotopy).
PRIOR_HOMOTOPY = (0.2, 1.0)
#: Floors of the white-noise estimates [m, rad] (an exact simulated log has none).
NOISE_FLOOR = (2e-6, 1e-5)


@dataclass(frozen=True)
class Priors:
    """The robot's tolerances: each parameter's prior sd about its nominal value (relative, or [m])."""

    gear: float = 0.1
    stiffness: float = 0.1
    rest_offset: float = 0.003
    mass: float = 0.1

    def __post_init__(self):
        for name in ("gear", "stiffness", "rest_offset", "mass"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"prior {name} must be a positive number, got {v!r}")


class Parameters:
    """The parameter vector theta of a design: drum ratio errors, spring errors, rest-length offsets [m], mass
    errors, in that order (module docstring), relative to `base` (default: the nominal robot)."""

    KINDS = ("gear", "stiffness", "rest_offset", "mass")

    def __init__(self, design: Any, base: HardwareSpec | None = None):
        self.design = design
        self.base = base if base is not None else HardwareSpec.nominal(design)
        G0 = design.actuation.G
        self.wound = np.argwhere(G0 != 0)  # (n_w, 2): cable, spindle
        self.n_c = len(design.cable_names)
        self.n_m = design.spine_cfg.n_vertebrae - 1
        n_w = len(self.wound)
        sizes = (n_w, self.n_c, self.n_c, self.n_m)
        bounds = np.cumsum([0, *sizes])
        self.slices = {k: slice(int(bounds[i]), int(bounds[i + 1])) for i, k in enumerate(self.KINDS)}
        self.n = int(bounds[-1])
        names, spindles = design.cable_names, design.layout.spindle_names
        self.names = (
            [f"gear {names[c]}@{spindles[s]}" for c, s in self.wound]
            + [f"stiffness {n}" for n in names]
            + [f"rest_offset {n}" for n in names]
            + [f"mass vertebra_{v}" for v in range(1, self.n_m + 1)]
        )
        self.kinds = [k for k in self.KINDS for _ in range(sizes[self.KINDS.index(k)])]
        self.G_base = self.base.G[self.wound[:, 0], self.wound[:, 1]]
        self.K_base = self.base.stiffness.copy()
        self.m_base = self.base.masses(design)

    def prior_sd(self, priors: Priors) -> np.ndarray:
        """Each parameter's prior sd (n,)."""
        return np.array([getattr(priors, k) for k in self.kinds], dtype=float)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds of theta: ratio, spring and mass errors in [-0.6, 1.5], offsets within 3 cm."""
        lo = np.where(np.array(self.kinds) == "rest_offset", -0.03, -0.6)
        hi = np.where(np.array(self.kinds) == "rest_offset", 0.03, 1.5)
        return lo, hi

    def unpack(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(G (n_c, n_s), K (n_c,) [N/m], offsets (n_c,) [m], masses (n_m,) [kg]) at theta."""
        sl = self.slices
        G = self.base.G.copy()
        G[self.wound[:, 0], self.wound[:, 1]] = self.G_base * (1.0 + theta[sl["gear"]])
        K = self.K_base * (1.0 + theta[sl["stiffness"]])
        off = self.base.rest_offset + theta[sl["rest_offset"]]
        m = self.m_base * (1.0 + theta[sl["mass"]])
        return G, K, off, m

    def spec(self, theta: np.ndarray, source: str = "", identification: dict | None = None) -> HardwareSpec:
        """The hardware at theta (damping, friction and delay from `base`)."""
        G, K, off, m = self.unpack(theta)
        return self.base.with_changes(
            G=G,
            stiffness=K,
            rest_offset=off,
            mass_scale=m / self.design.spine_cfg.vertebra_masses(),
            source=source,
            identification=identification,
        )

    #: The reported quantities' kinds (`reported`).
    REPORTED = ("gear", "stiffness_per_mass", "rest_offset", "mass_share", "mass_scale")

    def reported(self, theta: np.ndarray) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
        """What an identification reports of theta, and d(reported)/d(theta): the drum ratio errors and rest-length
        offsets as they are; each spring's K / K_nominal over the mean mass scale minus 1 (`stiffness_per_mass`:
        what the data see, K/m); each vertebra's mass scale over the mean one minus 1 (`mass_share`); and the mean
        mass scale minus 1 (`mass_scale`: the common scale of springs and masses, which no kinematic data see).

        Returns:
            (names, kinds, values (n_rep,), Jacobian (n_rep, n)).
        """
        sl = self.slices
        k, mu = theta[sl["stiffness"]], theta[sl["mass"]]
        scale = 1.0 + float(np.mean(mu))
        n_m, n_c = self.n_m, self.n_c
        rows_g = np.eye(self.n)[sl["gear"]]
        rows_o = np.eye(self.n)[sl["rest_offset"]]
        rows_k = np.zeros((n_c, self.n))
        rows_k[:, sl["stiffness"]] = np.eye(n_c) / scale
        rows_k[:, sl["mass"]] = -((1.0 + k) / scale**2)[:, None] / n_m
        rows_m = np.zeros((n_m, self.n))
        rows_m[:, sl["mass"]] = np.eye(n_m) / scale - ((1.0 + mu) / scale**2)[:, None] / n_m
        rows_s = np.zeros((1, self.n))
        rows_s[0, sl["mass"]] = 1.0 / n_m
        per_mass, share = (1.0 + k) / scale - 1.0, (1.0 + mu) / scale - 1.0
        values = np.concatenate([theta[sl["gear"]], per_mass, theta[sl["rest_offset"]], share, [scale - 1.0]])
        names_k = [n.replace("stiffness ", "stiffness_per_mass ") for n in self.names[sl["stiffness"]]]
        names_m = [n.replace("mass ", "mass_share ") for n in self.names[sl["mass"]]]
        names = [*self.names[sl["gear"]], *names_k, *self.names[sl["rest_offset"]], *names_m, "mass_scale (all)"]
        kinds = (
            ["gear"] * len(self.wound)
            + ["stiffness_per_mass"] * n_c
            + ["rest_offset"] * n_c
            + ["mass_share"] * n_m
            + ["mass_scale"]
        )
        return names, kinds, values, np.vstack([rows_g, rows_k, rows_o, rows_m, rows_s])

    def truth(self, spec: HardwareSpec) -> np.ndarray:
        """The theta of a known hardware `spec` (to compare an identification with the robot it came from)."""
        out = np.empty(self.n)
        sl = self.slices
        out[sl["gear"]] = spec.G[self.wound[:, 0], self.wound[:, 1]] / self.G_base - 1.0
        out[sl["stiffness"]] = spec.stiffness / self.K_base - 1.0
        out[sl["rest_offset"]] = spec.rest_offset - self.base.rest_offset
        out[sl["mass"]] = spec.masses(self.design) / self.m_base - 1.0
        return out


@dataclass
class Holds:
    """The log's holds: per hold h, the spindle angles phi[h] [rad], the measured vertebrae's mean centroids
    p[h] (n_v, 3) [m] and mean orientations R[h] (n_v, 3, 3), the samples averaged n[h], the time span
    [start, end] [s]; the white noise per sample (position [m], rotation [rad]) estimated from the log."""

    phi: np.ndarray
    p: np.ndarray
    R: np.ndarray
    n: np.ndarray
    start: np.ndarray
    end: np.ndarray
    vertebrae: tuple[int, ...]
    noise: tuple[float, float]

    def __len__(self) -> int:
        return len(self.phi)


def _mean_rotation(R: np.ndarray) -> np.ndarray:
    """The chordal mean of rotations (k, 3, 3): the nearest rotation to their average."""
    U, _, Vt = np.linalg.svd(R.mean(axis=0))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


#: The sway frequencies a hold's estimate searches [Hz] (the spine's lowest modes: 1.1-2 Hz bent, 3.5 Hz next).
SWAY_GRID = np.arange(0.6, 4.01, 0.05)
#: The sway modes' damping ratio assumed in a hold's estimate (the nominal spine's lowest modes: about 0.045).
SWAY_ZETA = 0.045


def sway_fit(tau: np.ndarray, Y: np.ndarray, noise: np.ndarray, max_modes: int = 2) -> tuple[np.ndarray, float, int]:
    """A hold's rest value under its sway: Y (n, k) sampled at `tau` [s] from the hold's start, fitted as
    c + sum over m modes of exp(-zeta w_m tau) (a_m cos w_m tau + b_m sin w_m tau), every column with the same
    modes (frequencies from `SWAY_GRID`, zeta `SWAY_ZETA`), m = 0..`max_modes` chosen by BIC with each column
    weighted by 1 / `noise` (k,).

    Returns:
        (c (k,): the rest values, the variance factor of c over noise^2 (1 / n without modes), modes used).
    """
    n, k = Y.shape
    W = Y / noise
    best = None

    def fit(freqs: tuple[float, ...]):
        cols = [np.ones(n)]
        for f in freqs:
            w = 2.0 * math.pi * f
            e = np.exp(-SWAY_ZETA * w * tau)
            cols += [e * np.cos(w * tau), e * np.sin(w * tau)]
        X = np.column_stack(cols)
        coef, res, rank, _ = np.linalg.lstsq(X, W, rcond=None)
        if rank < X.shape[1]:
            return None
        rss = float(np.sum((W - X @ coef) ** 2))
        return rss, X, coef

    base = fit(())
    rss0 = base[0]
    best = (n * k * math.log(max(rss0, 1e-300) / (n * k)), (), base)
    if n > 8:
        singles = []
        for f in SWAY_GRID:
            out = fit((float(f),))
            if out is not None:
                singles.append((out[0], float(f), out))
        singles.sort(key=lambda x: x[0])
        if singles:
            rss, f1, out = singles[0]
            bic = n * k * math.log(max(rss, 1e-300) / (n * k)) + 2 * k * math.log(n * k)
            if bic < best[0]:
                best = (bic, (f1,), out)
            if max_modes >= 2 and n > 12:
                for f2 in SWAY_GRID:
                    if abs(f2 - f1) < 0.2:
                        continue
                    out2 = fit((f1, float(f2)))
                    if out2 is None:
                        continue
                    bic2 = n * k * math.log(max(out2[0], 1e-300) / (n * k)) + 4 * k * math.log(n * k)
                    if bic2 < best[0]:
                        best = (bic2, (f1, float(f2)), out2)
    _, freqs, (rss, X, coef) = best
    factor = float(np.linalg.inv(X.T @ X)[0, 0])
    return coef[0] * noise, factor, len(freqs)


def find_holds(
    log: MocapLog,
    min_hold: float = 0.5,
    skip: float = 0.1,
    still_speed: float = 0.01,
    min_holds: int = 3,
    sway: bool = True,
) -> Holds:
    """The holds of `log` (module docstring): runs of samples whose spindles all move slower than `still_speed`
    [rad/s], at least `min_hold` [s] long; their first `skip` [s] dropped. Each hold's pose is the rest value
    under the sway left by the move into it (`sway_fit`: the lightly damped 1-2 Hz modes take seconds to die,
    and a hold's plain mean keeps a part of them), or with `sway=False` the plain mean.

    Raises:
        LogError: fewer than `min_holds` holds (a log too short, or without still periods, to identify anything).
    """
    t, phi = log.time, log.phi
    speed = np.max(np.abs(np.diff(phi, axis=0)), axis=1) / np.diff(t)
    still = np.concatenate([[True], speed < still_speed]) & np.concatenate([speed < still_speed, [True]])
    runs, k, T = [], 0, len(t)
    while k < T:
        if not still[k]:
            k += 1
            continue
        j = k
        while j + 1 < T and still[j + 1]:
            j += 1
        if t[j] - t[k] >= min_hold:
            first = int(np.searchsorted(t, t[k] + skip))
            if j - first >= 2:
                runs.append((first, j))
        k = j + 1
    if len(runs) < min_holds:
        raise LogError(
            f"log {log.source}: {len(runs)} hold(s) of at least {min_hold} s with the spindles still (slower than "
            f"{still_speed} rad/s) in {log.duration:.1f} s; identification needs at least {min_holds} "
            "(`ultra-spine excite` plans 11 in 30 s)"
        )
    Rs = log.rotations()
    n_v = len(log.vertebrae)
    dp, dr = [], []
    for a, b in runs:
        dp.append(np.diff(log.poses[a : b + 1, :, :3], axis=0).reshape(-1))
        rel = np.einsum("kvij,kvlj->kvil", Rs[a + 1 : b + 1], Rs[a:b])  # R_{k+1} R_k^T
        dr.append(np.array([log_map(M) for M in rel.reshape(-1, 3, 3)]).reshape(-1))
    # White noise per sample from first differences: var(x_{k+1} - x_k) = 2 sigma^2 (slow sway adds little).
    sp = max(float(np.sqrt(np.mean(np.concatenate(dp) ** 2) / 2.0)), NOISE_FLOOR[0])
    sr = max(float(np.sqrt(np.mean(np.concatenate(dr) ** 2) / 2.0)), NOISE_FLOOR[1])
    noise = np.tile(np.r_[np.full(3, sp), np.full(3, sr)], n_v)
    phis, ps, Rm, ns, starts, ends = [], [], [], [], [], []
    for a, b in runs:
        sl = slice(a, b + 1)
        R0 = np.array([_mean_rotation(Rs[sl, j]) for j in range(n_v)])
        pos = log.poses[sl, :, :3]
        rot = np.einsum("kvij,vlj->kvil", Rs[sl], R0)  # R_k R0^T
        rv = np.array([log_map(M) for M in rot.reshape(-1, 3, 3)]).reshape(-1, n_v, 3)
        Y = np.concatenate([pos, rv], axis=2).reshape(b - a + 1, -1)
        if sway:
            c, factor, _ = sway_fit(t[sl] - t[a], Y, noise)
        else:
            c, factor = Y.mean(axis=0), 1.0 / (b - a + 1)
        c = c.reshape(n_v, 6)
        phis.append(phi[sl].mean(axis=0))
        ps.append(c[:, :3])
        Rm.append(np.array([exp_map(c[j, 3:]) @ R0[j] for j in range(n_v)]))
        ns.append(1.0 / factor)  # the hold's effective number of samples
        starts.append(t[a])
        ends.append(t[b])
    return Holds(
        np.array(phis),
        np.array(ps),
        np.array(Rm),
        np.array(ns),
        np.array(starts),
        np.array(ends),
        tuple(log.vertebrae),
        (sp, sr),
    )


class StaticsModel:
    """The holds' predicted poses and their derivatives in theta (module docstring)."""

    def __init__(self, design: Any, holds: Holds, params: Parameters):
        self.design, self.holds, self.params = design, holds, params
        self.fs, self.act = design.forward, design.actuation
        self.rows = np.array([v - 1 for v in holds.vertebrae])  # moving-vertebra index of each measured one
        n = design.spine_cfg.n_vertebrae
        # Warm starts: the measured poses where all vertebrae are measured, else the nominal equilibrium.
        self._init: list[tuple[np.ndarray, np.ndarray] | None] = []
        for h in range(len(holds)):
            if len(holds.vertebrae) == n - 1:
                R = np.concatenate([np.eye(3)[None], holds.R[h]])
                p = np.concatenate([np.zeros((1, 3)), holds.p[h]])
                self._init.append((R, p))
            else:
                self._init.append(None)
        self.w = np.ones(6)  # per-residual weights (position x3, rotation x3), set by `set_noise`
        self.set_noise(*holds.noise)
        self.solves = 0

    def set_noise(self, position: float, rotation: float) -> None:
        """Weigh residuals by 1 / (noise per sample / sqrt(samples)) for position [m] and rotation [rad]."""
        self.noise = (position, rotation)
        self.w = np.concatenate([np.full(3, 1.0 / position), np.full(3, 1.0 / rotation)])

    def poses(self, theta: np.ndarray, robust: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
        """The equilibrium (R, p) of every hold at theta, by Newton's method from the last accepted poses (with
        `robust`, where that fails, by forward statics' continuation from upright); raises ForwardStaticsError."""
        G, K, off, m = self.params.unpack(theta)
        out = []
        for h, phi in enumerate(self.holds.phi):
            rest = self.act.rest_lengths(phi, G) + off
            try:
                R, p, _ = self.fs.solve(
                    rest, init=self._init[h], stiffness=K, mass=m, tol=SOLVE_TOL, max_iter=25, continuation=False
                )
            except ForwardStaticsError:
                if not robust:
                    raise
                R, p, _ = self.fs.solve(rest, init=None, stiffness=K, mass=m, tol=SOLVE_TOL)
            self.solves += 1
            out.append((R, p))
        return out

    def accept(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> None:
        """Warm-start the next solves from these poses."""
        self._init = [(R.copy(), p.copy()) for R, p in poses]

    def residual(self, theta: np.ndarray, poses=None) -> np.ndarray:
        """The weighted data residual (n_holds * n_v * 6,): (measured - predicted) centroid and rotation vector."""
        poses = self.poses(theta) if poses is None else poses
        H = self.holds
        out = np.empty((len(H), len(self.rows), 6))
        for h, (R, p) in enumerate(poses):
            for j, v in enumerate(self.rows):
                out[h, j, :3] = H.p[h, j] - p[v + 1]
                out[h, j, 3:] = log_map(H.R[h, j] @ R[v + 1].T)
        out *= np.sqrt(H.n)[:, None, None] * self.w
        return out.ravel()

    def jacobian(self, theta: np.ndarray, poses) -> np.ndarray:
        """d residual / d theta (n_res, n_params) at theta, whose equilibria are `poses`."""
        G, K, off, m = self.params.unpack(theta)
        P = self.params
        sl = P.slices
        X, G0 = self.act.X, P.G_base
        grav = self.design.spine_cfg.gravity
        n_m = P.n_m
        out = []
        for h, ((R, p), phi) in enumerate(zip(poses, self.holds.phi)):
            rest = self.act.rest_lengths(phi, G) + off
            _, parts = self.fs._residual(R, p, rest, K, m)
            J, Gc = self.fs._jacobian(parts, K, cable_gradients=True)
            stretch = parts[4]
            taut = stretch > 0.0
            dr_dL0 = (Gc * np.where(taut, K, 0.0)[:, None]).T  # (n_dof, n_c)
            B = np.zeros((J.shape[0], P.n))
            # L0_c = ... - X G0 (1 + g) phi_s: dL0_c / dg = -X G0 phi_s
            B[:, sl["gear"]] = dr_dL0[:, P.wound[:, 0]] * (-X * G0 * phi[P.wound[:, 1]])
            B[:, sl["stiffness"]] = -(Gc * np.where(taut, stretch, 0.0)[:, None]).T * P.K_base
            B[:, sl["rest_offset"]] = dr_dL0
            for v in range(n_m):
                B[6 * v + 2, sl["mass"].start + v] = -grav * P.m_base[v]
            dx = -np.linalg.solve(J, B)  # (n_dof, n_params): (dp, dr) of each moving vertebra
            rows = np.concatenate([np.arange(6 * v, 6 * v + 6) for v in self.rows])
            # residual = measured - predicted: d/dtheta = -d predicted (rotations to first order).
            out.append(-dx[rows].reshape(len(self.rows), 6, P.n) * (math.sqrt(self.holds.n[h]) * self.w)[None, :, None])
        return np.concatenate(out).reshape(-1, P.n)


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
    priors: Priors = Priors(),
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
]
