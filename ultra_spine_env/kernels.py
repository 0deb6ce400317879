"""The C engine's per-timestep loops, compiled (numba): the cable law and the drive's free timestep.

Between MuJoCo's two stages of every timestep the plant evaluates NTRT's cable law for every cable of its
spines and turns their spindles (`physics.SpineBatch.advance`, `motor.Drive`): a few dozen numbers, for which
numpy's cost per call (a microsecond each, a dozen calls a timestep) was most of a step. Each loop here is one
call over the whole batch instead, with the same operations in the same order as the numpy it replaces, so
the bits are numpy's (no fused multiply-adds: numba's default, `fastmath` off). Compiled once and cached beside
this file (`cache=True`); MuJoCo Warp's backend has its own kernels (`warp_physics`).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def cable_law(L, V, rest, K, b, T, bias, ctrl, ks_max, implicit):  # pragma: no cover - compiled
    """NTRT's spring-cable for cables (n, c) of lengths L [m], rates V [m/s], rest lengths, spring constants K
    [N/m] and damping b [N s/m]: with stretch s = L - rest, T = min(max(b V + K max(s, 0), 0), 2 K max(s, 0)) [N]
    into `T`. A NaN takes the bound it is compared with (a diverged spine's cables pull nothing) and the spring
    force stays below `ks_max`, so no tension is NaN or huge: MuJoCo would zero every spine's ctrl otherwise.

    With `implicit` (MuJoCo's implicit integrators) the damping is active (its derivative b) where |b V| < K s:
    `bias` gets -b there (0 elsewhere) and `ctrl` T - b_eff V, so that MuJoCo's actuator force -ctrl - b_eff V
    is -T and the damping integrates implicitly; otherwise `ctrl` is `T` itself (the caller passes the same
    array) and `bias` is not written."""
    n, c = L.shape
    for i in range(n):
        for j in range(c):
            ks = (L[i, j] - rest[i, j]) * K[i, j]
            if not ks > 0.0:  # slack, or NaN
                ks = 0.0
            elif ks > ks_max:
                ks = ks_max
            damping = V[i, j] * b[i, j]
            t = damping + ks
            if not t > 0.0:
                t = 0.0
            twice = ks + ks
            if t > twice:
                t = twice
            T[i, j] = t
            if implicit:
                active = abs(damping) < ks
                b_eff = b[i, j] if active else 0.0
                bias[i, j] = -b_eff
                ctrl[i, j] = t - b_eff * V[i, j]


@numba.njit(cache=True)
def free_timestep(T, GsX, free, rest, drest, phi, dphi):  # pragma: no cover - compiled
    """One timestep of the drive while every spindle turns freely (`motor.Drive`): each spindle's load torque along
    its motion, sum_c T_c GsX[c, s] [N m] (tensions T (n, c), GsX (n, c, s) = X G sign(command)), against its
    bound `free` (n, s); if no spindle reaches it, the rest lengths and spindle angles take their increments
    (`drest` (n, c) [m], `dphi` (n, s) [rad]) and True is returned, else False and nothing changes (the motor's
    law takes over at this timestep)."""
    n, c = T.shape
    s = GsX.shape[2]
    for i in range(n):
        for k in range(s):
            along = 0.0
            for j in range(c):
                along += T[i, j] * GsX[i, j, k]
            if along >= free[i, k]:
                return False
    for i in range(n):
        for j in range(c):
            rest[i, j] += drest[i, j]
        for k in range(s):
            phi[i, k] += dphi[i, k]
    return True


def warm_up() -> None:
    """Compile (or load from the cache) both loops for float64 arrays (the first env of a process would)."""
    z = np.zeros((1, 1))
    cable_law(z, z, z, z, z, z, z, z, 1.0, False)
    free_timestep(z, np.zeros((1, 1, 1)), np.ones((1, 1)), z, z, z, z)
