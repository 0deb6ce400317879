"""Forward statics of the spine: given rest lengths, the poses of the moving vertebrae at which the cable forces and
gravity balance on every vertebra (Newton's method on the force and moment residual, with an analytic Jacobian;
docs/design.md §5).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv

from ..config import SpineConfig
from ..errors import ForwardStaticsError
from ..geometry import CableGeometry, CableSet, pose_family, vertebra_nodes
from ..rotations import cross, exp_map
from .inverse import InverseStatics, cable_stiffness


class ForwardStatics:
    """Equilibrium poses for given rest lengths (Newton's method on the force/moment residual).

    Residual of moving vertebra v (world frame): the net force [N] (cables + gravity) and the net
    moment about its centroid [N m]. Poses are updated by left perturbations: p += dp,
    R = exp([dr]) R. The Jacobian is analytic (`residual_jacobian`: the cables' stiffness matrix, the
    negative Hessian of their spring energy, plus the moments' dependence on the lever arms);
    `jacobian_fd` is its finite-difference counterpart, kept as a check.
    """

    def __init__(self, cfg: SpineConfig, cable_model: str | CableSet | None = None):
        self.cfg = cfg
        self.cable_set = CableSet.of(cable_model or cfg.cable_model)
        self.cable_model = self.cable_set.model
        self.geometry = CableGeometry(cfg.n_vertebrae, self.cable_set)
        #: Spring constant K [N/m]: a number, or one per cable where the config sets kinds or cables apart.
        self.stiffness = cable_stiffness(cfg, self.geometry)
        self._masses = cfg.vertebra_masses()
        self.local_nodes = vertebra_nodes(cfg.edge_length)
        n = cfg.n_vertebrae
        g = self.geometry
        n_seg = len(g.seg_cable)
        # Incidence of segments on nodes: node force = S @ segment force (a pulled +, b pulled -).
        S = np.zeros((4 * n, n_seg))
        S[g.seg_a, np.arange(n_seg)] += 1.0
        S[g.seg_b, np.arange(n_seg)] -= 1.0
        self._S = S
        self._n_move = n - 1
        self.n_dof = 6 * (n - 1)
        self._neutral_rest: np.ndarray | None = None
        # Segments of each cable: cable length = C @ segment lengths.
        self._C = np.zeros((g.n_cables, n_seg))
        self._C[g.seg_cable, np.arange(n_seg)] = 1.0
        # dx_k = E_k dq for moving node k: E_k = [I, -[arm_k]x] in the columns of its vertebra.
        m = 4 * (n - 1)
        E0 = np.zeros((m, 3, self.n_dof))
        k = np.arange(m)
        col = 6 * (k // 4)
        for i in range(3):
            E0[k, i, col + i] = 1.0
        self._E0 = E0
        rows, cols = np.repeat(np.arange(3), 3), np.tile(np.arange(3), 3)
        self._E_rot_flat = ((k[:, None] * 3 + rows) * self.n_dof + col[:, None] + 3 + cols).ravel()
        neg_skew = np.zeros((3, 3, 3))  # a @ neg_skew = -[a]x, row-major
        neg_skew[2, 0, 1], neg_skew[1, 0, 2], neg_skew[2, 1, 0] = 1.0, -1.0, -1.0
        neg_skew[0, 1, 2], neg_skew[1, 2, 0], neg_skew[0, 2, 1] = 1.0, 1.0, -1.0
        self._neg_skew = neg_skew.reshape(3, 9)
        self._seg_nodes = -S.T.copy()  # segment vectors = this @ node positions
        self._seg_moving = self._seg_nodes[:, 4:].copy()
        self._seg_cable = g.seg_cable
        self._eye9 = np.eye(3).ravel()
        self._S_moving = S[4:].copy()
        self._S_vertebra = S[4:].reshape(n - 1, 4, n_seg).sum(axis=1)
        cross9 = np.zeros((9, 3))  # (a x F)_x = P_yz - P_zy, ... for P = a F^T flattened row-major
        cross9[[5, 6, 1], [0, 1, 2]] = 1.0
        cross9[[7, 2, 3], [0, 1, 2]] = -1.0
        self._cross9 = cross9
        # Flat indices of the (moment, rotation) diagonal blocks of J, (n-1, 3, 3) row-major.
        v = np.arange(n - 1)[:, None, None]
        i, j = np.arange(3)[None, :, None], np.arange(3)[None, None, :]
        self._J_rot_flat = ((6 * v + 3 + i) * self.n_dof + 6 * v + 3 + j).ravel()

    def neutral(self) -> tuple[np.ndarray, np.ndarray]:
        """The upright pose (R, p)."""
        c = self.cfg
        return pose_family(c.n_vertebrae, c.spacing, c.edge_length)

    def residual_batch(
        self, R: np.ndarray, p: np.ndarray, rest_lengths: np.ndarray, stiffness=None, mass=None
    ) -> np.ndarray:
        """Force/moment residuals (B, 6 (n-1)) for batched poses R (B, n, 3, 3), p (B, n, 3).

        `stiffness` [N/m] (scalar or per cable) and `mass` [kg] (scalar or per moving vertebra)
        default to the config's.
        """
        cfg, g = self.cfg, self.geometry
        stiffness = self.stiffness if stiffness is None else stiffness
        mass = self._masses if mass is None else np.asarray(mass)
        Bn = R.shape[0]
        n = cfg.n_vertebrae
        X = np.einsum("bnij,kj->bnki", R, self.local_nodes) + p[:, :, None, :]  # (B, n, 4, 3)
        Xf = X.reshape(Bn, 4 * n, 3)
        d = Xf[:, g.seg_b] - Xf[:, g.seg_a]
        seg_len = np.sqrt(np.einsum("bij,bij->bi", d, d))
        lengths = np.zeros((Bn, g.n_cables))
        np.add.at(lengths, (slice(None), g.seg_cable), seg_len)
        tension = stiffness * np.maximum(lengths - rest_lengths, 0.0)
        f = d * (tension[:, g.seg_cable] / seg_len)[..., None]
        F_nodes = np.einsum("ks,bsi->bki", self._S, f).reshape(Bn, n, 4, 3)
        force = F_nodes.sum(axis=2)[:, 1:]
        force[..., 2] -= mass * cfg.gravity
        arm = X - p[:, :, None, :]
        moment = cross(arm, F_nodes).sum(axis=2)
        return np.concatenate([force, moment[:, 1:]], axis=2).reshape(Bn, -1)

    def residual(self, R: np.ndarray, p: np.ndarray, rest_lengths: np.ndarray, stiffness=None, mass=None) -> np.ndarray:
        """Force and moment residual per moving vertebra, shape (n-1, 6) [N, N m]."""
        return self.residual_batch(R[None], p[None], rest_lengths, stiffness, mass).reshape(self._n_move, 6)

    def residual_jacobian(
        self,
        R: np.ndarray,
        p: np.ndarray,
        rest_lengths: np.ndarray,
        stiffness=None,
        mass=None,
        jacobian: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The residual (6 (n-1),) [N, N m] at poses R (n, 3, 3), p (n, 3) and its analytic Jacobian
        (6 (n-1), 6 (n-1)) with respect to the left perturbations (dp, dr) of the moving vertebrae
        (None with `jacobian=False`).

        With D_s = dd_s/dq the derivative of segment s's vector, u_s its direction, l_s its length,
        T_c = K_c max(L_c - L0_c, 0) its cable's tension and g_c = sum_{s in c} D_s^T u_s the gradient
        of that cable's length, the cables contribute
            -sum_s D_s^T (T_c / l_s) (I - u_s u_s^T) D_s  -  sum_{taut c} K_c g_c g_c^T,
        and the moment of vertebra v about its centroid, sum_k a_k x F_k, adds
        sum_k (a_k F_k^T - (a_k . F_k) I) in its (moment, rotation) block as its lever arms a_k turn.
        """
        K = self.stiffness if stiffness is None else stiffness
        r, parts = self._residual(R, p, rest_lengths, K, mass)
        return r, (self._jacobian(parts, K) if jacobian else None)

    def _residual(self, R, p, rest_lengths, K, mass):
        """The residual (6 (n-1),) and what `_jacobian` needs of its evaluation."""
        cfg = self.cfg
        mass = self._masses if mass is None else mass
        n = cfg.n_vertebrae
        arm = np.matmul(self.local_nodes, R.transpose(0, 2, 1))  # (n, 4, 3): node minus centroid
        d = self._seg_nodes @ (arm + p[:, None, :]).reshape(4 * n, 3)  # segment vectors a -> b
        seg_len = np.sqrt(np.einsum("ij,ij->i", d, d))
        stretch = self._C @ seg_len - rest_lengths
        w = (K * np.maximum(stretch, 0.0))[self._seg_cable] / seg_len  # tension / length per segment
        f = d * w[:, None]  # force on end a (toward b); end b gets -f
        F = (self._S_moving @ f).reshape(n - 1, 4, 3)  # cable force on each node of the moving vertebrae
        arm = arm[1:]
        P = np.matmul(arm.transpose(0, 2, 1), F).reshape(n - 1, 9)  # sum_k a_k F_k^T per vertebra
        r = np.empty((n - 1, 6))
        r[:, :3] = self._S_vertebra @ f
        r[:, 2] -= mass * cfg.gravity
        r[:, 3:] = P @ self._cross9  # sum_k a_k x F_k
        return r.ravel(), (arm, d, seg_len, w, stretch, P)

    def _jacobian(self, parts, K, cable_gradients: bool = False):
        """The residual's Jacobian (and, with `cable_gradients`, each cable length's gradient g_c, (n_c, n_dof))."""
        arm, d, seg_len, w, stretch, P = parts
        m, nd = 4 * self._n_move, self.n_dof
        # E (m, 3, n_dof): dx_k = E_k dq for the moving nodes, E_k = [I, -[a_k]x] in its vertebra's columns.
        E = self._E0.copy()
        E.flat[self._E_rot_flat] = (arm.reshape(-1, 3) @ self._neg_skew).ravel()
        D = (self._seg_moving @ E.reshape(m, 3 * nd)).reshape(-1, 3, nd)  # D_s = dd_s/dq, (n_seg, 3, n_dof)
        Gs = np.matmul((d / seg_len[:, None])[:, None, :], D)[:, 0, :]  # u_s^T D_s: each segment length's gradient
        Gc = self._C @ Gs  # each cable length's gradient
        # J = -sum_s w_s D_s^T (I - u_s u_s^T) D_s - sum_{taut c} K_c g_c g_c^T + the lever-arm blocks.
        J = (Gs.T * w) @ Gs
        J -= (D * w[:, None, None]).reshape(-1, nd).T @ D.reshape(-1, nd)
        J -= (Gc.T * np.where(stretch > 0.0, K, 0.0)) @ Gc
        lever = P - (P @ self._eye9)[:, None] * self._eye9  # sum_k a_k F_k^T - (a_k . F_k) I
        J.ravel()[self._J_rot_flat] += lever.ravel()
        return (J, Gc) if cable_gradients else J

    def linearization(
        self, R: np.ndarray, p: np.ndarray, rest_lengths: np.ndarray, stiffness=None, mass=None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The residual's Jacobian J (6 (n-1), 6 (n-1)) at poses R, p (`residual_jacobian`), each cable length's
        gradient g_c (n_cables, 6 (n-1)) [m/m, m/rad] and which cables are taut (n_cables,) bool: what a small
        oscillation about an equilibrium needs (`SpineDesign.sway_modes`)."""
        K = self.stiffness if stiffness is None else stiffness
        _, parts = self._residual(R, p, rest_lengths, K, mass)
        J, Gc = self._jacobian(parts, K, cable_gradients=True)
        return J, Gc, parts[4] > 0.0

    def sensitivity(
        self, R: np.ndarray, p: np.ndarray, rest_lengths: np.ndarray, stiffness=None, mass=None
    ) -> np.ndarray:
        """How the equilibrium at poses R, p moves with the rest lengths: d(pose)/d(L0), (6 (n-1), n_cables)
        [m/m, rad/m], in the left perturbations (dp, dr) of the moving vertebrae (as `residual_jacobian`).

        At an equilibrium r(x, L0) = 0, so dx = -J^-1 (dr/dL0) dL0, and a taut cable c's tension
        K_c (L_c - L0_c) enters the residual as -T_c g_c: dr/dL0_c = K_c g_c (a slack cable: 0).
        """
        K = self.stiffness if stiffness is None else stiffness
        _, parts = self._residual(R, p, rest_lengths, K, mass)
        J, Gc = self._jacobian(parts, K, cable_gradients=True)
        stretch = parts[4]
        dr = (Gc * np.where(stretch > 0.0, K, 0.0)[:, None]).T  # (n_dof, n_c)
        return -np.linalg.solve(J, dr)

    def jacobian_fd(
        self, R: np.ndarray, p: np.ndarray, rest_lengths: np.ndarray, stiffness=None, mass=None, h: float = 1e-7
    ) -> np.ndarray:
        """The Jacobian of `residual_jacobian` by central finite differences (step `h`), for checks."""
        n = self.n_dof
        eye = np.eye(n) * h
        Rb, pb = self._perturb(R, p, np.vstack([eye, -eye]))
        rb = self.residual_batch(Rb, pb, rest_lengths, stiffness, mass)
        return ((rb[:n] - rb[n:]) / (2 * h)).T

    def _perturb(self, R: np.ndarray, p: np.ndarray, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply perturbations dx (B, 6 (n-1)) to the moving vertebrae; returns batched poses."""
        dx = dx.reshape(dx.shape[0], self._n_move, 6)
        Bn = dx.shape[0]
        Rb = np.broadcast_to(R, (Bn,) + R.shape).copy()
        pb = np.broadcast_to(p, (Bn,) + p.shape).copy()
        pb[:, 1:] += dx[..., :3]
        Rb[:, 1:] = exp_map(dx[..., 3:]) @ Rb[:, 1:]
        return Rb, pb

    def _moved(self, R: np.ndarray, p: np.ndarray, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One pose moved by dx (6 (n-1),): p += dp, R = exp([dr]) R for the moving vertebrae."""
        dx = dx.reshape(self._n_move, 6)
        Rn, pn = R.copy(), p.copy()
        pn[1:] += dx[:, :3]
        Rn[1:] = _exp_rows(dx[:, 3:]) @ R[1:]
        return Rn, pn

    def solve(
        self,
        rest_lengths: np.ndarray,
        init: tuple[np.ndarray, np.ndarray] | None = None,
        tol: float = 1e-9,
        max_iter: int = 60,
        stiffness: float | np.ndarray | None = None,
        mass: float | np.ndarray | None = None,
        continuation: bool = True,
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The equilibrium pose for `rest_lengths` [m], starting from `init` (default upright).

        Newton's method from `init` first; where it fails (far starts, cables going slack), a
        continuation in the rest lengths from the upright equilibrium of the neutral (exact IK)
        rest lengths, with the step halved where a stage fails (`continuation=False`: raise instead).
        `stiffness` [N/m] (scalar or per cable) and `mass` [kg] (scalar or per moving vertebra)
        default to the config's.

        Returns:
            (R, p, residual): poses and the largest force/moment residual [N, N m].

        Raises:
            ForwardStaticsError: no equilibrium was reached to `tol`.
        """
        rest_lengths = np.asarray(rest_lengths, dtype=float)
        if stiffness is not None:
            stiffness = np.asarray(stiffness, dtype=float)
        if mass is not None:
            mass = np.asarray(mass, dtype=float)
        try:
            return self._newton(rest_lengths, init, tol, max_iter, stiffness, mass)
        except ForwardStaticsError as err:
            if not continuation:
                raise
            first_error = err
        if self._neutral_rest is None:
            self._neutral_rest = InverseStatics(self.cfg, self.cable_set, "exact").solve().rest_lengths
        start = self._neutral_rest
        pose = self.neutral()
        if stiffness is not None or mass is not None:  # the neutral rest lengths balance the nominal spine only
            pose = self._newton(start, pose, tol, max_iter, stiffness, mass)[:2]
        t, dt = 0.0, 0.25
        while t < 1.0:
            t_next = min(1.0, t + dt)
            try:
                R, p, err = self._newton(start + t_next * (rest_lengths - start), pose, tol, max_iter, stiffness, mass)
            except ForwardStaticsError:
                dt /= 2.0
                if dt < 1.0 / 256:
                    raise first_error from None
                continue
            pose, t, dt = (R, p), t_next, min(2 * dt, 0.5)
        return pose[0], pose[1], err

    def _newton(self, rest_lengths, init, tol, max_iter, stiffness, mass):
        R, p = init if init is not None else self.neutral()
        n = self.n_dof
        K = self.stiffness if stiffness is None else stiffness
        r, parts = self._residual(R, p, rest_lengths, K, mass)
        err = float(np.max(np.abs(r)))
        for _ in range(max_iter):
            if err < tol:
                return R.copy(), p.copy(), err
            J = self._jacobian(parts, K)
            merit = float(r @ r)
            accepted = None
            # Newton with backtracking first; Levenberg-Marquardt steps where that fails (slack cables
            # make the residual non-smooth, and far from equilibrium J may be near singular).
            for lam in (0.0, 1e-6, 1e-4, 1e-2, 1.0, 1e2):
                if lam == 0.0:
                    _, _, step, info = _dgesv(J, -r)
                else:
                    JTJ = J.T @ J
                    _, _, step, info = _dgesv(JTJ + lam * np.trace(JTJ) / n * np.eye(n), -J.T @ r)
                if info != 0:  # singular
                    continue
                alpha = 1.0
                for _ in range(12 if lam == 0.0 else 4):
                    Rn, pn = self._moved(R, p, alpha * step)
                    rn, parts_n = self._residual(Rn, pn, rest_lengths, K, mass)
                    mn = float(rn @ rn)
                    if np.isfinite(mn) and mn < merit:
                        accepted = (Rn, pn, rn, parts_n)
                        break
                    alpha *= 0.5
                if accepted is not None:
                    break
            if accepted is None:
                break
            R, p, r, parts = accepted
            err = float(np.max(np.abs(r)))
        if err < tol:
            return R.copy(), p.copy(), err
        raise ForwardStaticsError(f"forward statics did not converge: largest residual {err:.3g} N")


def _exp_rows(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (m, 3, 3) of a few rotation vectors (m, 3) (Rodrigues; scalar code is faster
    than numpy's per-call overhead at this size)."""
    out = []
    for x, y, z in r.tolist():
        t2 = x * x + y * y + z * z
        if t2 < 1e-8:  # |r| < 1e-4: the series, exact to double precision
            a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
            b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        else:
            t = math.sqrt(t2)
            a = math.sin(t) / t
            b = (1.0 - math.cos(t)) / t2
        c = 1.0 - b * t2
        bx, by, bz = b * x, b * y, b * z
        ax, ay, az = a * x, a * y, a * z
        out.append(
            (
                (c + bx * x, bx * y - az, bx * z + ay),
                (bx * y + az, c + by * y, by * z - ax),
                (bx * z - ay, by * z + ax, c + bz * z),
            )
        )
    return np.array(out)
