"""The data of an identification (`ultra_spine_agents.identify.fit`, docs/lab.md): a log's holds (`find_holds`:
stretches where every spindle stands still for at least `min_hold` [s], the first `skip` [s] of each dropped), each
hold's rest pose under the sway left by the move into it (`sway_fit`), and the white noise per sample [m, rad]
estimated from the log's sample-to-sample differences within the holds (`Holds`).

`ultra_spine_agents.identify.fit` re-exports the public names here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ultra_spine_env.rotations import exp_map, log_map

from .mocap import LogError, MocapLog

#: Floors of the white-noise estimates [m, rad] (an exact simulated log has none).
NOISE_FLOOR = (2e-6, 1e-5)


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
