"""The model of an identification (`ultra_spine_agents.identify.fit`, docs/lab.md): the parameters and their
priors (`Parameters`, `Priors`: drum ratio errors, spring errors, rest-length offsets [m], mass errors, each
relative to a base hardware, and what a report shows of them), and the holds' predicted equilibria by forward
statics with the residual and its analytic Jacobian in the parameters (`StaticsModel`).

`ultra_spine_agents.identify.fit` fits them and re-exports the public names here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.hardware_file import HardwareSpec
from ultra_spine_env.rotations import log_map

from .holds import Holds

#: Forward statics' tolerance in the fit [N, N m]: near a cable's slack point the residual is not smooth and Newton
#: may stall short of the default 1e-9; 1e-7 N moves a vertebra by some 0.1 nm, far below any motion capture's noise.
SOLVE_TOL = 1e-7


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
