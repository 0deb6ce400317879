"""Inverse statics of the spine (the paper's §4.1 force density method, docs/design.md §5).

Given vertebra poses, find cable force densities q that hold them,
    minimise ||q_cables||^2  subject to  A q = p,  q_cables >= q_min        (paper Eqs. 7-9)
with A the equilibrium matrix of the nodes (cables as paths, the six edges of each vertebra as bars)
and p the gravity loads, M/4 on each node. The equality is handled as the paper does: q = A+ p + V w
with V a basis of A's null space, and the remaining QP in w is solved with DAQP. Then
tension = q * length and rest length = length - tension / K (Eq. 10).

Load models:
- ``exact``: the base vertebra is anchored: its node equations are dropped. A q = p holds exactly.
- ``paper``: the 2015 script: the base is free and each of its nodes carries an upward load of
  (n-1) M g / 4; A q = p is solved in the least-squares sense and its residual reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import daqp
import numpy as np
from scipy.linalg.lapack import dgeqrf as _dgeqrf
from scipy.linalg.lapack import dorgqr as _dorgqr
from scipy.linalg.lapack import dtrtrs as _dtrtrs

from ..config import SpineConfig
from ..errors import InfeasibleStatics
from ..geometry import EDGES, CableGeometry, CableSet, node_positions, pose_family, vertebra_nodes

LOAD_MODELS = ("exact", "paper")
#: The smallest rest length the inverse statics allows, as a fraction of the cable's length.
MIN_REST_FRACTION = 0.05


@dataclass
class StaticsSolution:
    """An inverse statics result. Arrays are ordered like `cable_names`.

    Attributes:
        R, p: vertebra rotations (n, 3, 3) and centroid positions (n, 3) [m].
        lengths: cable path lengths [m].
        force_densities: cable force densities q [N/m].
        tensions: cable tensions q * length [N].
        rest_lengths: length - tension / K [m].
        bar_force_densities: force densities of the vertebra edges [N/m] (negative: compression);
            None from the rigid form (see `InverseStatics.node_equilibrium`).
        residual: |A q - p|, the equilibrium residual: of the node equations [N] (paper model), or of
            the vertebrae's force and moment equations [N, N m] (exact model, rigid form).
    """

    mode: str
    cable_model: str
    cable_names: tuple[str, ...]
    R: np.ndarray
    p: np.ndarray
    lengths: np.ndarray
    force_densities: np.ndarray
    tensions: np.ndarray
    rest_lengths: np.ndarray
    bar_force_densities: np.ndarray | None
    residual: float
    pose: tuple[float, float, float] | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """A JSON-ready summary."""
        return {
            "mode": self.mode,
            "cable_model": self.cable_model,
            "pose": None if self.pose is None else dict(zip(("theta_x", "theta_y", "psi"), self.pose)),
            "residual_N": self.residual,
            "cables": {
                name: {
                    "length_m": float(L),
                    "force_density_N_per_m": float(q),
                    "tension_N": float(t),
                    "rest_length_m": float(r),
                }
                for name, L, q, t, r in zip(
                    self.cable_names, self.lengths, self.force_densities, self.tensions, self.rest_lengths
                )
            },
        }


@dataclass
class StaticsQP:
    """The QP of Eq. 9 in the null-space variables w (q = q0 + V w), as DAQP takes it:
    minimise 1/2 w^T H w + f^T w subject to lower <= C w <= upper.

    Attributes:
        q0: a particular solution of A q = p (min-norm, or least squares in the paper model).
        V: a basis of A's null space (columns).
        q_lo, q_hi: the cables' force density bounds [N/m].
        A, loads, lengths: the equilibrium matrix, the loads [N] and the cable lengths [m] at the pose.
    """

    H: np.ndarray
    f: np.ndarray
    C: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    sense: np.ndarray
    q0: np.ndarray
    V: np.ndarray
    q_lo: np.ndarray
    q_hi: np.ndarray
    A: np.ndarray
    loads: np.ndarray
    lengths: np.ndarray
    R: np.ndarray
    p: np.ndarray

    def daqp_args(self) -> tuple:
        """The arguments of `daqp.solve`."""
        return self.H, self.f, self.C, self.upper, self.lower, self.sense


class EquilibriumMatrix:
    """Builds the equilibrium matrix A and load vector p of the paper's Eqs. 1-7 for one spine.

    Members are the cables (paths) followed by six bars per included vertebra. Rows are the x, y and
    z equations of the included nodes, stacked (Eq. 5). A column's entries at a node are minus the
    force that member applies to the node per unit force density.
    """

    def __init__(self, cfg: SpineConfig, cable_model: str | CableSet, mode: str):
        if mode not in LOAD_MODELS:
            raise ValueError(f"mode must be one of {LOAD_MODELS}, got {mode!r}")
        self.cfg = cfg
        self.mode = mode
        self.geometry = CableGeometry(cfg.n_vertebrae, cable_model)
        n = cfg.n_vertebrae
        first = 1 if mode == "exact" else 0  # the exact model drops the anchored base's nodes and bars
        self.first_vertebra = first
        self.n_eq_nodes = 4 * (n - first)
        g = self.geometry
        bar_member, bar_a, bar_b = [], [], []
        for v in range(first, n):
            for e, (i, j) in enumerate(EDGES):
                bar_member.append(g.n_cables + 6 * (v - first) + e)
                bar_a.append(4 * v + i)
                bar_b.append(4 * v + j)
        self.n_bars = len(bar_member)
        self.n_members = g.n_cables + self.n_bars
        self.member = np.concatenate([g.seg_cable, bar_member]).astype(int)
        self.a = np.concatenate([g.seg_a, bar_a]).astype(int)
        self.b = np.concatenate([g.seg_b, bar_b]).astype(int)
        # Row of each global node in the equation block (-1: dropped).
        row = np.full(4 * n, -1)
        row[4 * first :] = np.arange(self.n_eq_nodes)
        self.row_a, self.row_b = row[self.a], row[self.b]
        # Flat indices into A (3 * n_eq rows, n_members columns) for each segment end and component.
        m, ne = self.n_members, self.n_eq_nodes
        comp = np.arange(3)[:, None]
        self._ka = self.row_a >= 0
        self._kb = self.row_b >= 0
        self._flat_a = ((comp * ne + self.row_a[self._ka]) * m + self.member[self._ka]).ravel()
        self._flat_b = ((comp * ne + self.row_b[self._kb]) * m + self.member[self._kb]).ravel()
        self._p = self._loads()

    def _loads(self) -> np.ndarray:
        cfg = self.cfg
        w = np.repeat(cfg.vertebra_masses() * cfg.gravity / 4.0, 4)  # [N] per node of the moving vertebrae
        if self.mode == "paper":  # the base's nodes carry the spine's weight upward
            pz = np.concatenate([np.full(4, w.sum() / 4.0), -w])
        else:
            pz = -w
        return np.concatenate([np.zeros(2 * self.n_eq_nodes), pz])

    @property
    def loads(self) -> np.ndarray:
        """The load vector p [N] (Eq. 6): gravity M/4 per node along -z."""
        return self._p.copy()

    def build(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A (3 n_eq, n_members) and the member path lengths [m] at flat node positions X (4n, 3)."""
        d = X[self.b] - X[self.a]
        seg_len = np.sqrt(np.einsum("ij,ij->i", d, d))
        total = np.bincount(self.member, weights=seg_len, minlength=self.n_members)
        scaled = d * (total[self.member] / seg_len)[:, None]  # L_total * unit vector, per segment
        size = 3 * self.n_eq_nodes * self.n_members
        # Node a is pulled toward b by +scaled: its entry is -scaled; node b's is +scaled.
        flat = np.bincount(self._flat_a, weights=-scaled[self._ka].T.ravel(), minlength=size)
        flat += np.bincount(self._flat_b, weights=scaled[self._kb].T.ravel(), minlength=size)
        return flat.reshape(3 * self.n_eq_nodes, self.n_members), total


class RigidEquilibrium:
    """The node equations of the exact model with each vertebra's six bars eliminated.

    A tetrahedron of six bars is rigid and statically determinate, so its 12 node equations hold for
    some bar forces exactly when the net force and the net moment (about the centroid) of the loads
    on its nodes vanish: 6 equations per moving vertebra in the cable force densities alone. The bar
    force densities are recovered afterwards from a constant 12x6 system in the vertebra's frame.
    """

    def __init__(self, cfg: SpineConfig, geometry: CableGeometry):
        self.cfg = cfg
        self.geometry = geometry
        n = cfg.n_vertebrae
        g = geometry
        self.n_rows = 6 * (n - 1)
        vert_a, vert_b = g.seg_a // 4, g.seg_b // 4
        keep_a, keep_b = vert_a > 0, vert_b > 0  # ends on the anchored base exert nothing here
        s = g.n_cables
        # Flat indices into A of the (force, moment) rows of each kept segment end: (n_ends, 6).
        ends_vert = np.concatenate([vert_a[keep_a], vert_b[keep_b]])
        ends_cable = np.concatenate([g.seg_cable[keep_a], g.seg_cable[keep_b]])
        self._flat = ((6 * (ends_vert - 1))[:, None] + np.arange(6)) * s + ends_cable[:, None]
        self._flat = self._flat.ravel()
        self._keep_a, self._keep_b = keep_a, keep_b
        self._vert_a, self._vert_b = vert_a, vert_b
        loads = np.zeros((n - 1, 6))
        loads[:, 2] = -cfg.vertebra_masses() * cfg.gravity  # gravity at the centroid: a force, no moment
        self.loads = loads.ravel()
        # Bars in the vertebra frame: node forces per unit bar force density, (12, 6), and its pinv.
        local = vertebra_nodes(cfg.edge_length)
        Bl = np.zeros((4, 3, 6))
        for e, (i, j) in enumerate(EDGES):
            Bl[i, :, e] += local[j] - local[i]
            Bl[j, :, e] += local[i] - local[j]
        self._bars_local = Bl.reshape(12, 6)
        self._bars_pinv = np.linalg.pinv(self._bars_local)
        # Matrices for `build`: segment vectors = seg_nodes @ X; cable lengths = C @ segment lengths;
        # node forces of the moving vertebrae = S_moving @ segment forces; and for each moving node k
        # the 6x3 block [I; [a_k]x] taking its force to its vertebra's (force, moment about the centroid).
        n_seg = len(g.seg_cable)
        S = np.zeros((4 * n, n_seg))
        S[g.seg_a, np.arange(n_seg)] += 1.0
        S[g.seg_b, np.arange(n_seg)] -= 1.0
        self._seg_nodes = -S.T.copy()
        self._S_moving = S[4:].copy()
        C = np.zeros((s, n_seg))
        C[g.seg_cable, np.arange(n_seg)] = 1.0
        self._C, self._CT = C, C.T.copy()
        m = 4 * (n - 1)
        k = np.arange(m)
        row = 6 * (k // 4)
        ET0 = np.zeros((6 * (n - 1), 3 * m))
        for i in range(3):
            ET0[row + i, 3 * k + i] = 1.0
        self._ET0 = ET0
        rows, cols = np.repeat(np.arange(3), 3), np.tile(np.arange(3), 3)
        self._ET_rot_flat = ((row[:, None] + 3 + rows) * 3 * m + 3 * k[:, None] + cols).ravel()
        skew = np.zeros((3, 3, 3))  # a @ skew = [a]x, row-major
        skew[2, 0, 1], skew[1, 0, 2], skew[2, 1, 0] = -1.0, 1.0, 1.0
        skew[0, 1, 2], skew[1, 2, 0], skew[0, 2, 1] = -1.0, -1.0, 1.0
        self._skew = skew.reshape(3, 9)

    def build(
        self, X: np.ndarray, R: np.ndarray, p: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A (6 (n-1), n_cables), the loads (6 (n-1),) [N, N m], cable lengths [m] and segment lengths
        [m] at nodes X (4n, 3)."""
        return self.build_at(X, (X[4:].reshape(-1, 4, 3) - p[1:, None, :]).reshape(-1, 3))

    def build_at(self, X: np.ndarray, arm: np.ndarray):
        """`build` with the moving nodes' positions relative to their centroids, arm (4 (n-1), 3)."""
        s = self.geometry.n_cables
        d = self._seg_nodes @ X
        seg_len = np.sqrt(np.einsum("ij,ij->i", d, d))
        total = self._C @ seg_len
        f = d * (total[self.geometry.seg_cable] / seg_len)[:, None]  # force on end a per unit q; end b gets -f
        # Node forces per unit q of each cable, (3 m, n_cables), then each vertebra's force and moment.
        node_f = (self._S_moving @ (f[:, :, None] * self._CT[:, None, :]).reshape(len(f), 3 * s)).reshape(-1, s)
        ET = self._ET0.copy()
        ET.flat[self._ET_rot_flat] = (arm @ self._skew).ravel()
        # Entries are minus the force (and moment) per unit q, as in Eq. 7.
        return -(ET @ node_f), self.loads, total, seg_len

    def bars_and_residual(self, X: np.ndarray, R: np.ndarray, tensions: np.ndarray) -> tuple[np.ndarray, float]:
        """Bar force densities (6 (n-1),) [N/m] and the node-equation residual |A q - p| [N]."""
        cfg, g = self.cfg, self.geometry
        n = cfg.n_vertebrae
        f_nodes = g.node_forces(X, tensions).reshape(n, 4, 3)
        f_nodes[1:, :, 2] -= cfg.vertebra_masses()[:, None] * cfg.gravity / 4.0
        f_local = np.einsum("nki,nij->nkj", f_nodes[1:], R[1:]).reshape(n - 1, 12)  # R^T f per node
        bars = -f_local @ self._bars_pinv.T
        resid = f_local + bars @ self._bars_local.T
        return bars.ravel(), float(np.linalg.norm(resid))


class InverseStatics:
    """The force density method for one spine, cable model and load model.

    Example:
        >>> ik = InverseStatics(load_spine_config("paper"), mode="exact")
        >>> sol = ik.solve(0.1, 0.0, 0.0)
        >>> sol.rest_lengths  # [m]
    """

    def __init__(
        self,
        cfg: SpineConfig,
        cable_model: str | CableSet | None = None,
        mode: str = "exact",
        method: str | None = None,
    ):
        self.cfg = cfg
        self.cable_set = CableSet.of(cable_model or cfg.cable_model)
        self.cable_model = self.cable_set.model
        self.mode = mode
        self.matrix = EquilibriumMatrix(cfg, self.cable_set, mode)
        #: "rigid" (bars eliminated; the fast default of the exact model) or "nodes" (the paper's A).
        self.method = method or ("rigid" if mode == "exact" else "nodes")
        if self.method not in ("rigid", "nodes") or (self.method == "rigid" and mode != "exact"):
            raise ValueError(f"method must be 'nodes', or 'rigid' with mode='exact'; got {self.method!r}")
        self.rigid = RigidEquilibrium(cfg, self.matrix.geometry) if self.method == "rigid" else None
        s = self.matrix.geometry.n_cables
        #: Spring constant K [N/m]: a number, or one per cable where the config sets kinds or cables apart.
        self.stiffness = cable_stiffness(cfg, self.matrix.geometry)
        # Rest lengths stay positive: q <= K (1 - MIN_REST_FRACTION), i.e. L0 >= MIN_REST_FRACTION * L.
        self._q_hi = np.full(s, 1.0) * (self.stiffness * (1.0 - MIN_REST_FRACTION))
        self._sense = np.zeros(s, dtype=np.intc)
        self.geometry = self.matrix.geometry
        self.local_nodes = vertebra_nodes(cfg.edge_length)
        first_segments = [cable.path[:2] for cable in self.geometry.cables]
        contains = [{pair for pair in zip(cable.path[:-1], cable.path[1:])} for cable in self.geometry.cables]
        self._share = np.array([sum(seg in c for c in contains) for seg in first_segments], dtype=float)
        q_min = cfg.q_min_of(self.geometry.cables) if cfg.q_mins else cfg.q_min
        self._q_min_share = q_min / self._share
        loads = self.rigid.loads if self.rigid is not None else self.matrix.loads
        self._equilibrium_tol = 1e-6 * max(1.0, float(np.linalg.norm(loads)))
        # Segments of each cable, padded with the index of an appended zero length.
        g = self.geometry
        per_cable = [np.flatnonzero(g.seg_cable == c) for c in range(s)]
        self._cable_segments = np.full((s, max(map(len, per_cable))), len(g.seg_cable))
        for c, segs in enumerate(per_cable):
            self._cable_segments[c, : len(segs)] = segs

    @property
    def cable_names(self) -> tuple[str, ...]:
        """Cable names in solution order."""
        return self.geometry.names

    def pose(self, theta_x: float, theta_y: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
        """Vertebra poses (R, p) of the paper's pose family [rad per gap]."""
        c = self.cfg
        return pose_family(c.n_vertebrae, c.spacing, c.edge_length, theta_x, theta_y, psi)

    def solve(self, theta_x: float = 0.0, theta_y: float = 0.0, psi: float = 0.0) -> StaticsSolution:
        """Inverse statics at a pose of the paper's pose family [rad per gap].

        Raises:
            InfeasibleStatics: no tension set with q >= q_min (or positive rest lengths) holds the pose.
        """
        R, p = self.pose(theta_x, theta_y, psi)
        sol = self.solve_pose(R, p)
        sol.pose = (float(theta_x), float(theta_y), float(psi))
        return sol

    def solve_pose(self, R: np.ndarray, p: np.ndarray) -> StaticsSolution:
        """Inverse statics at arbitrary vertebra poses R (n, 3, 3), p (n, 3) [m]: `build_qp`, then `solve_qp`.

        Raises:
            InfeasibleStatics: no tension set with q >= q_min (or positive rest lengths) holds the pose.
        """
        return self.solve_qp(self.build_qp(R, p))

    def build_qp(self, R: np.ndarray, p: np.ndarray) -> StaticsQP:
        """The QP of Eq. 9 at poses R (n, 3, 3), p (n, 3) [m], over the null space of the equilibrium.

        The ``exact`` model uses the rigid-body form of the node equations (`RigidEquilibrium`), the
        ``paper`` model the node equations with bars (`EquilibriumMatrix`, Eqs. 1-7) in the
        least-squares sense.

        Raises:
            InfeasibleStatics: (exact model) no force densities balance the loads at all.
        """
        arm = np.matmul(self.local_nodes, R.transpose(0, 2, 1))  # (n, 4, 3): nodes minus centroids
        X = (arm + p[:, None, :]).reshape(-1, 3)
        s = self.geometry.n_cables
        if self.method == "rigid":
            A, loads, lengths, seg_len = self.rigid.build_at(X, arm[1:].reshape(-1, 3))
            m = A.shape[0]
            # Min-norm solution of A q = p through A^T = Q R; the null space is Q's last columns.
            qr, tau, _, _ = _dgeqrf(A.T)
            Qf, _, _ = _dorgqr(qr if s == m else np.hstack([qr, np.zeros((s, s - m))]), tau)
            y, _ = _dtrtrs(qr[:m], loads, lower=0, trans=1)
            q0 = Qf[:, :m] @ y
            V = Qf[:, m:]
            e = A @ q0 - loads
            residual = math.sqrt(e @ e)
        else:
            A, total = self.matrix.build(X)
            loads = self.matrix.loads
            lengths = total[:s]
            U, S, Vt = np.linalg.svd(A, full_matrices=True)
            rank = int(np.sum(S > S[0] * 1e-12))
            q0 = Vt[:rank].T @ ((U[:, :rank].T @ loads) / S[:rank])  # A+ p (least squares)
            V = Vt[rank:].T
            residual = float(np.linalg.norm(A @ q0 - loads))
            seg_len = self.geometry.segments(X)[1]
        if self.mode == "exact" and residual > self._equilibrium_tol:
            raise InfeasibleStatics(
                f"no force densities balance the loads at this pose (|A q - p| = {residual:.3g} N)",
                constraint="equilibrium",
                value=residual,
            )
        q0s, Vs = q0[:s], V[:s]
        q_lo = self._min_force_densities(seg_len, lengths)
        return StaticsQP(
            H=Vs.T @ Vs,
            f=Vs.T @ q0s,
            C=Vs,
            upper=self._q_hi - q0s,
            lower=q_lo - q0s,
            sense=self._sense,
            q0=q0,
            V=V,
            q_lo=q_lo,
            q_hi=self._q_hi,
            A=A,
            loads=loads,
            lengths=lengths,
            R=R,
            p=p,
        )

    def solve_qp(self, qp: StaticsQP) -> StaticsSolution:
        """Solve a `build_qp` problem with DAQP and report the solution.

        Raises:
            InfeasibleStatics: no tension set with q >= q_min (or positive rest lengths) holds the pose;
                the message names the constraint and the cable.
        """
        s = self.geometry.n_cables
        w, _, exitflag, _ = daqp.solve(*qp.daqp_args())
        if exitflag != 1:
            self._raise_infeasible(qp.q0[:s], qp.V[:s], qp.q_lo, qp.q_hi)
        q = qp.q0 + qp.V @ w
        qs = q[:s]
        # The rigid form leaves the bars out; `node_equilibrium` recovers them on demand.
        bars = None if self.method == "rigid" else q[s:]
        e = qp.A @ q - qp.loads
        residual = math.sqrt(e @ e)
        tensions = qs * qp.lengths
        return StaticsSolution(
            mode=self.mode,
            cable_model=self.cable_model,
            cable_names=self.cable_names,
            R=qp.R,
            p=qp.p,
            lengths=qp.lengths,
            force_densities=qs,
            tensions=tensions,
            rest_lengths=qp.lengths - tensions / self.stiffness,
            bar_force_densities=bars,
            residual=residual,
        )

    def least_peak_tension(
        self,
        theta_x: float = 0.0,
        theta_y: float = 0.0,
        psi: float = 0.0,
        pretension: bool = True,
        ratings: np.ndarray | None = None,
    ) -> tuple[float, np.ndarray]:
        """The smallest largest cable tension that holds a pose of the pose family [rad per gap]: the spring
        rating [N] every cable needs at least, and the tensions [N] that reach it.

        A linear program over the force densities that balance the loads (q = q0 + V w): minimise t subject to
        q_c L_c <= t for every cable and the QP's bounds (rest lengths positive; with `pretension` the model's
        q >= q_min, else only q >= 0: cables just taut). The QP of `solve` minimises |q| instead, so its
        largest tension can be higher. With `ratings` (each cable's rated load [N], e.g. saddles and verticals
        apart) it minimises the largest tension over rating, q_c L_c / r_c <= t, and returns that load factor
        (at most 1: some tension set within every rating holds the pose) instead of a tension.

        Raises:
            InfeasibleStatics: no tension set within the bounds holds the pose.
        """
        from scipy.optimize import linprog

        qp = self.build_qp(*self.pose(theta_x, theta_y, psi))
        s = self.geometry.n_cables
        q0, V, L = qp.q0[:s], qp.V[:s], qp.lengths
        q_lo = qp.q_lo if pretension else np.zeros(s)
        k = V.shape[1]
        c = np.zeros(k + 1)
        c[-1] = 1.0
        if ratings is not None:  # (q0 + V w) L / r - t <= 0
            L = L / np.broadcast_to(np.asarray(ratings, dtype=float), L.shape)
        A_ub = np.vstack(
            [
                np.hstack([V * L[:, None], -np.ones((s, 1))]),  # (q0 + V w) L - t <= 0
                np.hstack([-V, np.zeros((s, 1))]),  # q >= q_lo
                np.hstack([V, np.zeros((s, 1))]),  # q <= q_hi
            ]
        )
        b_ub = np.concatenate([-q0 * L, q0 - q_lo, qp.q_hi - q0])
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * (k + 1), method="highs")
        if res.status != 0:
            raise InfeasibleStatics(
                f"no tension set within the bounds holds the pose ({res.message})", constraint="peak_tension"
            )
        tensions = (q0 + V @ res.x[:k]) * qp.lengths
        return (float(tensions.max()) if ratings is None else float(res.x[-1])), tensions

    def node_equilibrium(self, sol: StaticsSolution) -> tuple[np.ndarray, float]:
        """Bar force densities [N/m] and the residual |A q - p| [N] of the paper's node equations.

        For the rigid form this recovers the bars that make every node of every moving vertebra
        balance; for the node form it evaluates A q - p with the solution's bars.
        """
        X = node_positions(sol.R, sol.p, self.local_nodes).reshape(-1, 3)
        if self.method == "rigid":
            return self.rigid.bars_and_residual(X, sol.R, sol.tensions)
        A, _ = self.matrix.build(X)
        q = np.concatenate([sol.force_densities, sol.bar_force_densities])
        return sol.bar_force_densities, float(np.linalg.norm(A @ q - self.matrix.loads))

    def min_force_densities(self, X: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Lower bound of every cable's force density [N/m] at flat node positions X.

        A segmented cable: q_min (the paper's Eq. 9). A routed cable carries one tension along several
        segments, and the n-1 routed cables of a column share its bottom gap, where the segmented
        model has one cable: each routed cable gets tension >= q_min * longest segment / (cables
        sharing its first segment), so a column's pretension in a gap matches the segmented model's.
        """
        _, seg_len = self.geometry.segments(X)
        return self._min_force_densities(seg_len, lengths)

    def _min_force_densities(self, seg_len: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        longest = np.append(seg_len, 0.0)[self._cable_segments].max(axis=1)
        return self._q_min_share * longest / lengths

    def _raise_infeasible(self, q0s: np.ndarray, Vs: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray) -> None:
        """Name the constraint and cable that make the QP infeasible, and raise.

        Two LPs: the largest common fraction t <= 1 of the lower bounds that any tension set reaches;
        if t = 1 the lower bounds are fine alone and the rest lengths (the upper bounds) are the problem.
        """
        from scipy.optimize import linprog

        s, k = Vs.shape
        scale = np.maximum(q_lo, 1e-12)
        c = np.zeros(k + 1)
        c[-1] = -1.0
        # (q0s + Vs w) / q_lo >= t
        A_ub = np.hstack([-Vs / scale[:, None], np.ones((s, 1))])
        res = linprog(c, A_ub=A_ub, b_ub=q0s / scale, bounds=[(None, None)] * k + [(None, 1.0)], method="highs")
        if res.status == 0 and res.x[-1] < 1.0 - 1e-9:
            qs = q0s + Vs @ res.x[:k]
            i = int(np.argmin(qs / scale))
            raise InfeasibleStatics(
                f"no tension set holds this pose with every force density at its minimum: "
                f"cable {self.cable_names[i]} reaches at most {qs[i]:.4g} N/m "
                f"(needs {q_lo[i]:.4g} N/m, from q_min = "
                f"{float(self.cfg.q_min_of([self.geometry.cables[i]])[0]):g} N/m)",
                constraint="min_force_density",
                cable=self.cable_names[i],
                value=float(qs[i]),
            )
        # Lower bounds alone are reachable: find the cable whose rest length must go furthest below.
        c = np.zeros(k + 1)
        c[-1] = 1.0  # minimise the largest overshoot u of q / q_hi above 1
        hi = np.maximum(q_hi, 1e-12)
        A_ub = np.vstack([np.hstack([-Vs, np.zeros((s, 1))]), np.hstack([Vs / hi[:, None], -np.ones((s, 1))])])
        b_ub = np.concatenate([q0s - q_lo, 1.0 - q0s / hi])
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * k + [(0.0, None)], method="highs")
        qs = q0s + Vs @ res.x[:k] if res.status == 0 else q0s
        i = int(np.argmax(qs / hi))
        K = float(np.broadcast_to(self.stiffness, qs.shape)[i])
        L_over_L0 = qs[i] / K
        raise InfeasibleStatics(
            f"no tension set holds this pose with positive rest lengths: cable {self.cable_names[i]} needs a "
            f"force density of at least {qs[i]:.4g} N/m, which with K = {K:g} N/m leaves a "
            f"rest length of {(1 - L_over_L0) * 100:.3g} % of its length (at least {MIN_REST_FRACTION * 100:g} %)",
            constraint="rest_length",
            cable=self.cable_names[i],
            value=float(qs[i]),
        )


def cable_stiffness(cfg: SpineConfig, geometry: CableGeometry) -> float | np.ndarray:
    """The spring constant K [N/m] of the statics: the config's `stiffness` (a number) when every cable has it,
    else each cable's (`SpineConfig.stiffness_of`: by name, by kind, else `stiffness`), in cable order."""
    return cfg.stiffness_of(geometry.cables) if cfg.spring_stiffnesses else cfg.stiffness
