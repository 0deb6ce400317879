"""The spine in MuJoCo: named accessors, so no caller indexes MuJoCo arrays, and the cables' force law.

`SpineBatch` holds N spines in one MuJoCo model (N = 1 for one env) and steps them together: the
cable law runs once per timestep over all of them, in numpy. `SpinePhysics` is one spine of a batch
with the named accessors the rest of the code uses. Ids and addresses are resolved by name once.

## The cables
Every cable is NTRT's spring-cable: with stretch s = L - L0 (path length minus rest length),
    tension = K s + clip(b dL/dt, -K s, K s)   when s > 0,   0 when s <= 0:
a slack cable exerts no force at all, damping included, and the damping never more than doubles
the spring force nor makes the tension negative. MuJoCo has no such element, so the law is
evaluated here at every timestep, between MuJoCo's position/velocity stage (`mj_step1`) and its
acceleration/integration stage (`mj_step2`), and applied through the cable's actuator. For the
implicit integrators the actuator's velocity bias carries the damping's derivative b where the
damping term is active, and ctrl compensates it, so the force is the law's exactly and the damping
is integrated implicitly.

## Divergence
MuJoCo resets its whole data on a non-finite state, and zeroes every control when one is non-finite,
which would reach every spine of a batch; the model disables the reset, the cable law never writes a
non-finite control (a diverged spine's cables get none), and `diverged` checks each spine (a
non-finite or huge position or velocity).
The spines share no body, joint, tendon or contact, so a diverged spine leaves the others as they
would be alone; reset it before stepping on.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from .config import SpineConfig
from .kernels import cable_law
from .model import SpineModel, build_model, site_name
from .rotations import mat_to_quat, quat_to_mat

#: MuJoCo's bound on a valid position or velocity (mjMAXVAL): larger is diverged, on every backend.
MAX_VALUE = 1e10
#: [N] the cable law's largest spring force (no sane state comes near): twice it stays below MAX_VALUE.
KS_MAX = MAX_VALUE / 4.0
#: numpy's max as a bare ufunc call.
_largest = np.maximum.reduce
#: MuJoCo's warnings of a bad position and velocity (`SpineBatch.diverged`).
_BADQPOS, _BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL)
#: [m/s] the sliding speed over which an eyelet's friction builds up (the capstan law's tanh): a cable at rest
#: takes the frictionless tensions; at 1 mm/s through an eyelet (a spindle winding at 0.1 rad/s) 99.99 % of the
#: capstan factor.
SLIDE_SPEED = 2e-4


class SpineBatch:
    """N spines in one MuJoCo model and data, stepped together; per-spine arrays have a leading axis N.

    Args:
        spine: the compiled model (`build_model(cfg, cable_model, n_spines)`).
    """

    def __init__(self, spine: SpineModel):
        self.spine = spine
        self.model = m = spine.model
        self.data = d = mujoco.MjData(m)
        self.cfg = spine.cfg
        self.n = N = spine.n_spines
        n_vert = self.cfg.n_vertebrae
        n_c = len(spine.cables)
        obj = mujoco.mjtObj

        def ids(kind, names) -> np.ndarray:
            out = np.array([[mujoco.mj_name2id(m, kind, spine.prefix(k) + x) for x in names] for k in range(N)])
            if (out < 0).any():
                raise RuntimeError(f"model is missing a named {kind.name}")
            return out

        names = spine.tendon_names
        self.tendon_ids = ids(obj.mjOBJ_TENDON, names)  # (N, n_tendons): the cables, or their pieces
        self.actuator_ids = ids(obj.mjOBJ_ACTUATOR, [f"spring_{c}" for c in names])
        self.body_ids = ids(obj.mjOBJ_BODY, [f"vertebra_{i}" for i in range(n_vert)])  # (N, n)
        joints = ids(obj.mjOBJ_JOINT, [f"vertebra_{i}_free" for i in range(1, n_vert)])
        self.qpos_adr = m.jnt_qposadr[joints]  # (N, n-1)
        self.qvel_adr = m.jnt_dofadr[joints]
        self.site_ids = ids(obj.mjOBJ_SITE, [site_name(i, j) for i in range(n_vert) for j in range(4)]).reshape(
            N, n_vert, 4
        )
        # The model lays the spines out one after another and each spine's elements in order, so every
        # per-spine array is a view of MuJoCo's (checked).
        self._check_layout()
        t0, a0, q0, v0 = self.tendon_ids[0, 0], self.actuator_ids[0, 0], self.qpos_adr[0, 0], self.qvel_adr[0, 0]
        n_t = len(names)
        #: the routed cables are modelled piece by piece between eyelets (for the eyelets' friction)
        self.has_pieces = spine.pieces is not None
        self.n_eyelets = 0
        tendon_L = d.ten_length[t0 : t0 + N * n_t].reshape(N, n_t)  # [m]
        tendon_V = d.ten_velocity[t0 : t0 + N * n_t].reshape(N, n_t)  # [m/s]
        self.ctrl = d.ctrl[a0 : a0 + N * n_t].reshape(N, n_t)
        self._bias_b = m.actuator_biasprm[a0 : a0 + N * n_t, 2].reshape(N, n_t)
        if self.has_pieces:
            self._init_pieces(spine, tendon_L, tendon_V)
        else:
            self.L, self.V = tendon_L, tendon_V  # cable lengths [m] and their rates [m/s]
        self.qpos = d.qpos[q0 : q0 + N * (n_vert - 1) * 7].reshape(N, n_vert - 1, 7)
        self.qvel = d.qvel[v0 : v0 + N * (n_vert - 1) * 6].reshape(N, n_vert - 1, 6)
        self._qpos_flat, self._qvel_flat = self.qpos.reshape(N, -1), self.qvel.reshape(N, -1)  # views
        self._bad_counts = (d.warning[_BADQPOS], d.warning[_BADQVEL])  # MuJoCo's own counters (live views)
        self._bad_seen = 0  # their sum at the last look (`diverged`)
        self._diverged = np.zeros(N, bool)
        b0 = self.body_ids[0, 0]
        self.xmat = d.xmat[b0 : b0 + N * n_vert].reshape(N, n_vert, 3, 3)
        self.xpos = d.xpos[b0 : b0 + N * n_vert].reshape(N, n_vert, 3)
        # The cable law's parameters and results, per spine and cable.
        self.K = np.tile(self.cfg.stiffness_of(spine.cables), (N, 1))  # [N/m] the spine config's, per cable
        self.b = np.full((N, n_c), float(self.cfg.damping))  # [N s/m]
        self.rest = np.zeros((N, n_c))  # [m]
        self._implicit = m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER
        # [N] tensions at the last evaluation of the law: with Euler, MuJoCo's ctrl itself (the actuators' gain
        # is -1: ctrl T pulls with T); the implicit integrators' ctrl also carries the damping's bias.
        self.T = np.zeros((N, n_c)) if self._implicit or self.has_pieces else self.ctrl
        #: [N] the tension at each cable's spindle end (the spring end's, T, raised or lowered by the eyelets'
        #: friction): what the spindle's motor holds.
        self.T_drum = self._T_drum if self.has_pieces else self.T
        if self.has_pieces and self._implicit:
            raise ValueError("eyelet friction needs the euler integrator (the pieces' damping is not implicit)")
        self.default_mass = m.body_mass[self.body_ids[0]].copy()
        self.default_inertia = m.body_inertia[self.body_ids[0]].copy()
        self.spine_of_body = np.full(m.nbody, -1)
        for k in range(N):
            self.spine_of_body[self.body_ids[k]] = k
        self._qpos0 = m.qpos0[q0 : q0 + N * (n_vert - 1) * 7].reshape(N, n_vert - 1, 7).copy()
        # (qpos, qvel) whose position and velocity stages are in `data` (see `advance`), or None.
        self._staged: tuple[bytes, bytes] | None = None

    def _init_pieces(self, spine: SpineModel, tendon_L: np.ndarray, tendon_V: np.ndarray) -> None:
        """The arrays of the capstan law (`apply_cable_law`) for a model whose routed cables have a tendon per
        piece between eyelets."""
        N, n_c, pieces = self.n, len(spine.cables), spine.pieces
        n_p = len(pieces)
        self.Lp, self.Vp = tendon_L, tendon_V  # per piece [m], [m/s]
        self.L, self.V = np.zeros((N, n_c)), np.zeros((N, n_c))  # per cable: the sums of its pieces'
        self._Sp = np.zeros((n_p, n_c))
        self._Sp[np.arange(n_p), [q.cable for q in pieces]] = 1.0
        self._piece_cable = np.array([q.cable for q in pieces])
        ends = np.array([[q.a, q.b] for q in pieces])  # (n_p, 2, 2): (vertebra, node) of both ends
        self._piece_sites = self.site_ids[:, ends[..., 0], ends[..., 1]]  # (N, n_p, 2), spring side first
        eyelets = [(i - 1, i) for i, q in enumerate(pieces) if q.place > 0]  # (spring-side piece, drum-side piece)
        self.n_eyelets = E = len(eyelets)
        self._eyelet_a = np.array([a for a, _ in eyelets], dtype=int)
        self._eyelet_b = np.array([b for _, b in eyelets], dtype=int)
        self._eyelet_cable = np.array([pieces[b].cable for _, b in eyelets], dtype=int)
        # Dm[p, e] = 1 where piece p lies on the spindle's side of eyelet e (the same cable, further along).
        self._Dm = np.zeros((n_p, E))
        for e, (_, b) in enumerate(eyelets):
            same = [i for i, q in enumerate(pieces) if q.cable == pieces[b].cable and q.place >= pieces[b].place]
            self._Dm[same, e] = 1.0
        self._DmT = self._Dm.T.copy()
        drum = {}
        for i, q in enumerate(pieces):
            drum[q.cable] = i  # the last piece of each cable: at its spindle end
        self._drum_piece = np.array([drum[c] for c in range(n_c)])
        self._T_drum = np.zeros((N, n_c))
        self.mu = np.full((N, E), float(self.cfg.eyelet_friction))  # each eyelet's friction coefficient
        self.wind = np.zeros((N, n_c))  # [m/s] each cable's winding rate at its spindle, -d(rest length)/dt

    def _check_layout(self) -> None:
        N, n_c = self.tendon_ids.shape
        for name, a, width in (
            ("tendon", self.tendon_ids, 1),
            ("actuator", self.actuator_ids, 1),
            ("qpos", self.qpos_adr, 7),
            ("qvel", self.qvel_adr, 6),
            ("body", self.body_ids, 1),
        ):
            flat = a.ravel()
            if not np.array_equal(flat, flat[0] + width * np.arange(flat.size)):
                raise RuntimeError(f"the model's {name}s are not laid out spine by spine, in order")

    @classmethod
    def from_config(cls, cfg: SpineConfig, cable_model=None, n_spines: int = 1) -> SpineBatch:
        """Build the model of `n_spines` spines for `cfg` and wrap it."""
        return cls(build_model(cfg, cable_model, n_spines))

    def __len__(self) -> int:
        return self.n

    def spine_physics(self, index: int) -> SpinePhysics:
        """Spine `index` with the named accessors of `SpinePhysics`."""
        return SpinePhysics(self, index)

    # --- the cable law ---
    def apply_cable_law(self) -> None:
        """Evaluate the cable law (module docstring) at the current position/velocity stage and rest lengths,
        for every spine: the tensions into `T`, and the actuators' ctrl that applies them (`kernels.cable_law`,
        one compiled loop over the batch; the eyelets' capstan law after it). `advance` and `forward` call it; an
        integrator of one's own calls it at each stage."""
        if self.has_pieces:
            np.matmul(self.Lp, self._Sp, out=self.L)
            np.matmul(self.Vp, self._Sp, out=self.V)
        cable_law(self.L, self.V, self.rest, self.K, self.b, self.T, self._bias_b, self.ctrl, KS_MAX, self._implicit)
        if self.has_pieces:
            ctrl = self.ctrl
            self._capstan(ctrl)
            if not _largest(ctrl, axis=None) < MAX_VALUE:  # the pieces' tensions, >= 0: a diverged spine's
                ctrl[~(np.abs(ctrl) < MAX_VALUE)] = 0.0  # MuJoCo would zero every spine's ctrl

    def _capstan(self, ctrl: np.ndarray) -> None:
        """The pieces' tensions from the spring ends' (`T`), into `ctrl`: over each eyelet, with wrap angle theta
        (the angle between the two pieces) and friction coefficient mu, the tension grows by exp(mu theta) toward
        the side the cable slides to (the capstan equation), smoothly: by exp(mu theta tanh(v / SLIDE_SPEED)) for
        a sliding speed v toward the spindle (its winding plus the lengthening of the path on its side)."""
        x = self.data.site_xpos[self._piece_sites]  # (N, n_p, 2, 3)
        u = x[:, :, 1] - x[:, :, 0]
        u /= np.sqrt(np.sum(u * u, axis=-1))[..., None]
        cos = np.sum(u[:, self._eyelet_a] * u[:, self._eyelet_b], axis=-1)  # (N, E)
        theta = np.arccos(np.clip(cos, -1.0, 1.0))
        v = self.wind[:, self._eyelet_cable] + self.Vp @ self._Dm
        exponent = self.mu * theta * np.tanh(v / SLIDE_SPEED)
        Tp = self.T[:, self._piece_cable] * np.exp(exponent @ self._DmT)
        ctrl[:] = Tp
        self._T_drum[:] = Tp[:, self._drum_piece]

    # --- stepping ---
    def forward(self) -> None:
        """Recompute every derived quantity (lengths, tensions, site positions, accelerations) for the
        current state and rest lengths."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        self.apply_cable_law()
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_VEL, 1)
        self._stage_done()

    def advance(self, n: int = 1, between: Callable[[int], None] | None = None) -> None:
        """Advance every spine by `n` timesteps: at each, MuJoCo's position and velocity stage (`mj_step1`),
        the cable law, then its acceleration stage and integration (`mj_step2`). Ends with the new state's
        position and velocity stage and tensions, so lengths, tensions and site positions are current.

        `between(k)`, if given, runs at timestep k after the cable law (the tensions `T` are this timestep's)
        and before the integration: what it writes to `rest` is the next timestep's rest lengths (the plant's
        drive, which turns the spindles at every timestep).

        That last stage is the first half of the next call's first timestep: it is used again while qpos
        and qvel are what it saw (checked) and the model's masses are unchanged (`set_vertebra_masses`
        starts over); rest lengths may change between calls.
        """
        if n < 1:
            raise ValueError(f"advance needs at least one timestep, got {n}")
        m, d = self.model, self.data
        staged = self._staged
        if staged is None or staged[0] != d.qpos.tobytes() or staged[1] != d.qvel.tobytes():
            mujoco.mj_step1(m, d)
        law, step1, step2 = self.apply_cable_law, mujoco.mj_step1, mujoco.mj_step2
        if between is None:
            for _ in range(n):
                law()
                step2(m, d)
                step1(m, d)
        else:
            for k in range(n):
                law()
                between(k)
                step2(m, d)
                step1(m, d)
        law()
        self._stage_done()

    def _stage_done(self) -> None:
        d = self.data
        self._staged = (d.qpos.tobytes(), d.qvel.tobytes())

    def reset_spine(self, k: int) -> None:
        """Put spine k back to the model's upright pose, at rest (rest lengths kept; no forward pass)."""
        self.qpos[k] = self._qpos0[k]
        self.qvel[k] = 0.0
        self._diverged[k] = False
        v0 = self.qvel_adr[k, 0]
        self.data.qacc_warmstart[v0 : v0 + self.qvel[k].size] = 0.0
        self.invalidate()

    def invalidate(self) -> None:
        """Forget the staged position stage (after a change of the model or the state from outside)."""
        self._staged = None

    def diverged(self) -> np.ndarray:
        """(N,) bool: spines whose position or velocity is non-finite or huge (above `MAX_VALUE`).

        MuJoCo checks every position and velocity against the same bound at each timestep's first stage and
        counts what it finds (its BADQPOS and BADQVEL warnings): while its counts stand still, no spine has
        diverged since the last look, and the spines' own check is skipped (a diverged spine stays so until
        `SpinePhysics.reset`)."""
        bad_qpos, bad_qvel = self._bad_counts
        seen = bad_qpos.number + bad_qvel.number
        if seen != self._bad_seen:
            self._bad_seen = seen
            q = _largest(np.abs(self._qpos_flat), axis=1)
            v = _largest(np.abs(self._qvel_flat), axis=1)
            self._diverged = ~((q < MAX_VALUE) & (v < MAX_VALUE))  # NaN compares False: diverged
        return self._diverged.copy()

    def tip_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (N, 3, 3) and centroids (N, 3) [m] of every spine's top vertebra (views, world frame)."""
        return self.xmat[:, -1], self.xpos[:, -1]

    def rods_touch(self) -> np.ndarray:
        """(N,) bool: spines with a contact between rods of neighbouring vertebrae (the only geoms that collide)."""
        d = self.data
        out = np.zeros(self.n, bool)
        if d.ncon:
            out[self.spine_of_body[self.model.geom_bodyid[d.contact.geom1[: d.ncon]]]] = True
        return out


class SpinePhysics:
    """One spine of a `SpineBatch`, with named, documented accessors.

    `SpinePhysics(spine_model)` makes a batch of one on its own data; `SpinePhysics(batch, index)` is spine
    `index` of an existing batch. Stepping (`forward`, `advance`) steps the whole batch.
    """

    def __init__(self, spine: SpineModel | SpineBatch, index: int = 0):
        batch = spine if isinstance(spine, SpineBatch) else SpineBatch(spine)
        if not 0 <= index < batch.n:
            raise IndexError(f"spine {index} of a batch of {batch.n}")
        self.batch, self.index = batch, index
        self.spine = batch.spine
        self.model, self.data, self.cfg = batch.model, batch.data, batch.cfg
        k = index
        self.tendon_ids, self.actuator_ids = batch.tendon_ids[k], batch.actuator_ids[k]
        self.body_ids, self.site_ids = batch.body_ids[k], batch.site_ids[k]
        self.qpos_adr, self.qvel_adr = batch.qpos_adr[k], batch.qvel_adr[k]
        self._qpos, self._qvel = batch.qpos[k], batch.qvel[k]  # views (n-1, 7), (n-1, 6)
        self._T, self._rest, self._K, self._b = batch.T[k], batch.rest[k], batch.K[k], batch.b[k]
        self._tip_R, self._tip_p = batch.xmat[k, -1], batch.xpos[k, -1]
        self._tip_R.flags.writeable = self._tip_p.flags.writeable = False
        m = self.model
        self.base_pos = m.body_pos[self.body_ids[0]].copy()
        self.base_R = quat_to_mat(m.body_quat[self.body_ids[0]])
        self.default_mass = batch.default_mass
        self.default_inertia = batch.default_inertia

    @classmethod
    def from_config(cls, cfg: SpineConfig, cable_model=None) -> SpinePhysics:
        """Build the model of one spine for `cfg` and wrap it."""
        return cls(build_model(cfg, cable_model))

    @property
    def cable_names(self) -> tuple[str, ...]:
        """Cable names, in the order of every per-cable array."""
        return self.spine.cable_names

    @property
    def n_cables(self) -> int:
        """Number of cables."""
        return len(self.tendon_ids)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    # --- cables ---
    def cable_lengths(self) -> np.ndarray:
        """Path length of every cable [m] (as of the last forward pass)."""
        return self.batch.L[self.index].copy()

    def cable_velocities(self) -> np.ndarray:
        """Rate of change of every cable's length [m/s]."""
        return self.batch.V[self.index].copy()

    def cable_tensions(self) -> np.ndarray:
        """Tension of every cable [N] at the current state (NTRT's law, module docstring): exactly 0 when
        slack, damping included. A view, rewritten by the next step or forward pass."""
        return self._T

    def rest_lengths(self) -> np.ndarray:
        """Rest length L0 of every cable [m]."""
        return self._rest.copy()

    def set_rest_lengths(self, rest_lengths: np.ndarray) -> None:
        """Set every cable's rest length L0 [m] (used from the next timestep or forward pass on)."""
        self._rest[:] = rest_lengths

    def set_cable_stiffness(self, stiffness: np.ndarray | float) -> None:
        """Set every cable's spring constant K [N/m] (scalar or per cable)."""
        self._K[:] = stiffness

    def set_cable_damping(self, damping: np.ndarray | float) -> None:
        """Set every cable's damping b [N s/m] (scalar or per cable)."""
        self._b[:] = damping

    def cable_stiffness(self) -> np.ndarray:
        """Every cable's spring constant K [N/m]."""
        return self._K.copy()

    def cable_damping(self) -> np.ndarray:
        """Every cable's damping b [N s/m]."""
        return self._b.copy()

    def apply_cable_law(self) -> None:
        """Evaluate the cable law at the current position/velocity stage (`SpineBatch.apply_cable_law`; for
        every spine of the batch)."""
        self.batch.apply_cable_law()

    def set_vertebra_masses(self, scale: np.ndarray) -> None:
        """Scale each moving vertebra's mass and inertia by `scale` ((n-1,) or scalar) from the config."""
        s = np.broadcast_to(np.asarray(scale, dtype=float), (len(self.body_ids) - 1,))
        ids = self.body_ids[1:]
        self.model.body_mass[ids] = self.default_mass[1:] * s
        self.model.body_inertia[ids] = self.default_inertia[1:] * s[:, None]
        self.batch.invalidate()  # the mass matrix of the position stage changes

    def set_viscous_drag(self, drag: float) -> None:
        """A viscous drag on every moving vertebra: `drag` [N s/m] on its centroid's velocity and drag * I / M
        [N m s] on its angular velocity (as if spread over its nodes). Changes no equilibrium; the paper
        reproduction uses it to make a slow ramp quasi-static. 0 removes it."""
        m = self.model
        for v, adr in enumerate(self.qvel_adr, start=1):
            m.dof_damping[adr : adr + 3] = drag
            m.dof_damping[adr + 3 : adr + 6] = drag * self.default_inertia[v] / self.default_mass[v]

    # --- vertebrae ---
    def vertebra_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (n, 3, 3) and centroid positions (n, 3) [m] of all vertebrae, world frame."""
        q = self._qpos
        n = len(self.body_ids)
        R = np.empty((n, 3, 3))
        p = np.empty((n, 3))
        R[0], p[0] = self.base_R, self.base_pos
        R[1:] = quat_to_mat(q[:, 3:])
        p[1:] = q[:, :3]
        return R, p

    def tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (3, 3) and centroid (3,) [m] of the top vertebra, world frame (as of the last
        forward pass)."""
        R, p = self.tip_pose_view()
        return R.copy(), p.copy()

    def tip_pose_view(self) -> tuple[np.ndarray, np.ndarray]:
        """`tip_pose` as read-only views into the MuJoCo data (valid until the next step or forward)."""
        return self._tip_R, self._tip_p

    def free_joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Free-joint positions (n-1, 7) [m, quaternion] and velocities (n-1, 6) [m/s world, rad/s body]
        (views)."""
        return self._qpos, self._qvel

    def vertebra_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear velocities (n-1, 3) [m/s, world frame] and angular velocities (n-1, 3) [rad/s, body
        frame] of the moving vertebrae (MuJoCo's free-joint convention)."""
        v = self._qvel
        return v[:, :3].copy(), v[:, 3:].copy()

    def node_positions(self) -> np.ndarray:
        """World positions of every node (n, 4, 3) [m] (as of the last forward pass)."""
        return self.data.site_xpos[self.site_ids].copy()

    def set_vertebra_poses(self, R: np.ndarray, p: np.ndarray) -> None:
        """Place the moving vertebrae at poses R (n, 3, 3), p (n, 3) (index 0, the base, is ignored),
        at rest, and run a forward pass."""
        q = self._qpos
        q[:, :3] = p[1:]
        q[:, 3:] = [mat_to_quat(Ri) for Ri in R[1:]]
        self._qvel[:] = 0.0
        v0 = self.qvel_adr[0]
        self.data.qacc_warmstart[v0 : v0 + self._qvel.size] = 0.0
        self.forward()

    def rods_touch(self) -> bool:
        """True when rods of neighbouring vertebrae of this spine touch (MuJoCo has a contact between them)."""
        return bool(self.batch.rods_touch()[self.index])

    # --- stepping ---
    def forward(self) -> None:
        """Recompute every derived quantity for the current state and rest lengths (the whole batch)."""
        self.batch.forward()

    def step(self, n: int = 1) -> None:
        """Advance the simulation by `n` timesteps (the whole batch; the cable law at every one)."""
        self.batch.advance(n)

    def advance(self, n: int = 1) -> None:
        """`SpineBatch.advance`: the whole batch by `n` timesteps, derived quantities current at the end."""
        self.batch.advance(n)

    def reset(self, forward: bool = True) -> None:
        """Put this spine back to the model's upright pose, at rest (rest lengths kept); then a forward
        pass, unless `forward=False` (for a caller that sets the state and runs one itself)."""
        self.batch.reset_spine(self.index)
        if forward:
            self.forward()

    def diverged(self) -> bool:
        """True when this spine's position or velocity is non-finite or huge (module docstring)."""
        return bool(self.batch.diverged()[self.index])
