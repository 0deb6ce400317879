"""N spines as the worlds of one MuJoCo Warp model: the cable law and the drive as Warp kernels between its
position/velocity stage (`step1`) and its acceleration/integration stage (`step2`), a whole control period
captured as one graph where the device allows (CUDA graphs; Warp's CPU graphs).

`WarpSpines` is the MuJoCo Warp counterpart of `ultra_spine_env.physics.SpineBatch` with the plant's drive
(`ultra_spine_env.motor.Drive`'s law) folded in: one `period()` is, per MuJoCo timestep k,

    cable law (tensions -> ctrl) -> drive(k) (the motor law on those tensions -> spindle angles, rest lengths)
    -> step2 -> step1,

then the law once more, the spindles' load torques and the rods' contacts: what `SpineBatch.advance(n,
between=Drive)` and `MujocoPlant.advance` do on the C engine, with the same laws (module docstrings of
`physics` and `motor`). The state and the derived arrays are MuJoCo Warp's (float32); the rest lengths,
spindle angles, tensions and the drive's arithmetic are float64. Every array is reachable from torch without
a copy (`wp.to_torch`).

Needs the `warp` extra (`pip install "ultra-spine-env[warp]"`): mujoco-warp 4.0 and warp-lang.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from .model import SpineModel
from .physics import MAX_VALUE  # the cable law's bound on a valid tension [N], as the C engine's

try:
    import mujoco_warp as mjw
    import warp as wp
except ImportError as err:  # pragma: no cover - the extra is missing
    raise ImportError(
        f"backend='warp' needs the warp extra: pip install 'ultra-spine-env[warp]' (mujoco-warp, warp-lang): {err}"
    ) from None

wp.config.quiet = True  # no banner on import
if wp.config.log_level < wp.LOG_WARNING:
    wp.config.log_level = wp.LOG_WARNING  # no line per module loaded
wp.set_module_options({"enable_backward": False})  # this module's kernels: no adjoints to compile

f64 = wp.float64


@wp.kernel
def cable_law_kernel(
    ten_length: wp.array2d(dtype=float),
    ten_velocity: wp.array2d(dtype=float),
    tendon: wp.array(dtype=int),
    actuator: wp.array(dtype=int),
    rest: wp.array2d(dtype=f64),
    K: wp.array2d(dtype=f64),
    b: wp.array2d(dtype=f64),
    ctrl: wp.array2d(dtype=float),
    tension: wp.array2d(dtype=f64),
):
    """NTRT's spring-cable (`physics` module docstring), in `SpineBatch.apply_cable_law`'s order of operations:
    T = min(max(b V + K max(L - rest, 0), 0), 2 K max(L - rest, 0)); a non-finite or huge tension becomes 0."""
    w, c = wp.tid()
    t = tendon[c]
    s = wp.max(f64(ten_length[w, t]) - rest[w, c], f64(0.0))
    ks = s * K[w, c]
    T = f64(ten_velocity[w, t]) * b[w, c] + ks
    T = wp.min(wp.max(T, f64(0.0)), ks * f64(2.0))
    if not (T < f64(MAX_VALUE)):  # NaN compares False: a diverged world's cables get no force
        T = f64(0.0)
    ctrl[w, actuator[c]] = float(T)
    tension[w, c] = T


@wp.kernel
def drive_kernel(
    k: int,
    tension: wp.array2d(dtype=f64),
    G: wp.array3d(dtype=f64),
    command: wp.array2d(dtype=f64),
    later: wp.array2d(dtype=f64),
    switch_at: wp.array(dtype=int),
    lo: wp.array(dtype=f64),
    hi: wp.array(dtype=f64),
    X: f64,
    h: f64,
    max_torque: f64,
    no_load_speed: f64,
    stall_torque: f64,
    phi: wp.array2d(dtype=f64),
    rest: wp.array2d(dtype=f64),
    stalled: wp.array2d(dtype=int),
):
    """Timestep k of the drive of world w (`motor.Drive`'s motor law): each spindle's load torque
    X sum_c G[c, s] T_c [N m]; the commanded speed [rad/s] (`later` from timestep `switch` on) limited by the
    speed-torque line when against the load, 0 once the load reaches max_torque (stalled); the angle kept within
    the travel; the rest lengths follow, L0 -= X G dphi [m]."""
    w = wp.tid()
    n_c = tension.shape[1]
    zero = f64(0.0)
    for s in range(phi.shape[1]):
        tau = zero
        for c in range(n_c):
            tau += tension[w, c] * G[w, c, s]
        tau = X * tau
        wc = command[w, s]
        if k >= switch_at[w]:
            wc = later[w, s]
        w_max = no_load_speed
        stuck = False
        if wc * tau > zero:  # against the load
            a = wp.abs(tau)
            w_max = no_load_speed * (f64(1.0) - a / stall_torque)
            if a >= max_torque:
                stuck = True
        v = wc
        if v > w_max:
            v = w_max
        elif v < -w_max:
            v = -w_max
        if stuck:
            v = zero
            stalled[w, s] = 1
        p = phi[w, s]
        dphi = v * h
        moved = p + dphi
        if moved > hi[s]:
            dphi = hi[s] - p
            moved = hi[s]
        elif moved < lo[s]:
            dphi = lo[s] - p
            moved = lo[s]
        phi[w, s] = moved
        for c in range(n_c):
            rest[w, c] = rest[w, c] - X * (G[w, c, s] * dphi)


@wp.kernel
def torque_kernel(tension: wp.array2d(dtype=f64), G: wp.array3d(dtype=f64), X: f64, torque: wp.array2d(dtype=f64)):
    """The load torque [N m] each spindle's motor holds: X sum_c G[c, s] T_c."""
    w, s = wp.tid()
    acc = f64(0.0)
    for c in range(tension.shape[1]):
        acc += tension[w, c] * G[w, c, s]
    torque[w, s] = X * acc


@wp.kernel
def zero_int2d_kernel(a: wp.array2d(dtype=int)):
    i, j = wp.tid()
    a[i, j] = 0


@wp.kernel
def zero_int_kernel(a: wp.array(dtype=int)):
    a[wp.tid()] = 0


@wp.kernel
def touch_kernel(nacon: wp.array(dtype=int), worldid: wp.array(dtype=int), touch: wp.array(dtype=int)):
    """touch[w] = 1 for every world with a contact (the model's only contacts are between rods)."""
    i = wp.tid()
    if i < nacon[0]:
        touch[worldid[i]] = 1


def warp_model(spine: SpineModel) -> mujoco.MjModel:
    """The compiled MjModel of one spine as MuJoCo Warp takes it: its autoreset flag cleared (MuJoCo Warp has
    none; its worlds are separate anyway, `physics` module docstring)."""
    if spine.n_spines != 1:
        raise ValueError(f"MuJoCo Warp's worlds are spines of a one-spine model, got a model of {spine.n_spines}")
    m = spine.model
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        raise ValueError(
            f"backend='warp' steps the euler integrator (the cable models' default), got spine config integrator "
            f"{mujoco.mjtIntegrator(m.opt.integrator).name}; set integrator: euler"
        )
    if spine.pieces is not None:
        raise ValueError(
            "backend='warp' has no eyelet friction (the capstan law's cable pieces): eyelet_friction must be 0"
        )
    m = copy.deepcopy(m)  # the C engine's keeps its flag
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return m


class WarpSpines:
    """N spines as the worlds of one MuJoCo Warp model (module docstring).

    Args:
        spine: the compiled model of one spine (`build_model(cfg, cable_set, 1)`).
        n_worlds: N.
        device: Warp's device ("cpu", "cuda", "cuda:0", ...).
        motor: the drive of every spindle (`motor.Motor`); X: the drum radius [m]; travel: (n_spindles, 2) [rad];
        n_substeps: MuJoCo timesteps per control period.
        per_world_mass: give every world its own body masses and inertias (the masses' randomisation).
        nconmax, njmax: contacts and constraint rows per world (default: every rod pair touching twice, 4 rows
            each: no world can overflow them).
        graph: capture a control period as a graph (else launch its kernels one by one).

    Attributes (torch views of the Warp arrays, leading axis N): `qpos` (N, n-1, 7), `qvel` (N, n-1, 6),
    `tip_R` (N, 3, 3), `tip_p` (N, 3) (float32, MuJoCo Warp's), and float64: `rest`, `K`, `b`, `tension`
    (N, n_cables), `phi`, `command`, `later`, `torque` (N, n_spindles), `G` (N, n_cables, n_spindles); int:
    `switch` (N,), `stalled` (N, n_spindles), `touch` (N,), `overflow` (N,).
    """

    def __init__(
        self,
        spine: SpineModel,
        n_worlds: int,
        device: str,
        motor,
        X: float,
        travel: np.ndarray,
        n_substeps: int,
        per_world_mass: bool = False,
        nconmax: int | None = None,
        njmax: int | None = None,
        graph: bool = True,
    ):
        self.mjm = mjm = warp_model(spine)
        self.n = N = n_worlds
        self.n_substeps = n_substeps
        self.device = wp.get_device(device)
        npair = max(mjm.npair, 1)
        self.nconmax = nconmax or 2 * npair
        self.njmax = njmax or 4 * self.nconmax
        obj = mujoco.mjtObj
        names = spine.tendon_names
        cables = [mujoco.mj_name2id(mjm, obj.mjOBJ_TENDON, n) for n in names]
        actuators = [mujoco.mj_name2id(mjm, obj.mjOBJ_ACTUATOR, f"spring_{n}") for n in names]
        n_vert = spine.cfg.n_vertebrae
        bodies = [mujoco.mj_name2id(mjm, obj.mjOBJ_BODY, f"vertebra_{i}") for i in range(n_vert)]
        joints = [mujoco.mj_name2id(mjm, obj.mjOBJ_JOINT, f"vertebra_{i}_free") for i in range(1, n_vert)]
        if min(cables + actuators + bodies + joints) < 0:
            raise RuntimeError("the one-spine model is missing a named tendon, actuator, body or joint")
        self.body_ids = np.array(bodies)
        q0, v0 = int(mjm.jnt_qposadr[joints[0]]), int(mjm.jnt_dofadr[joints[0]])
        n_move = n_vert - 1
        n_c, n_s = len(names), travel.shape[0]
        self.n_cables, self.n_spindles = n_c, n_s
        import torch

        with wp.ScopedDevice(self.device):
            sizes = {"body_mass": N, "body_inertia": N} if per_world_mass else None
            self.m = mjw.put_model(mjm, sizes)
            self.m.opt.warn_overflow = 0  # overflows are read per world (`overflow`) and end that world's episode
            self.d = mjw.make_data(mjm, nworld=N, nconmax=self.nconmax, njmax=self.njmax)
            self._tendon = wp.array(np.array(cables, np.int32), dtype=int)
            self._actuator = wp.array(np.array(actuators, np.int32), dtype=int)
            self._lo = wp.array(travel[:, 0].astype(np.float64), dtype=f64)
            self._hi = wp.array(travel[:, 1].astype(np.float64), dtype=f64)
            z2 = lambda k: wp.zeros((N, k), dtype=f64)  # noqa: E731
            self._rest, self._K, self._b, self._tension = z2(n_c), z2(n_c), z2(n_c), z2(n_c)
            self._phi, self._command, self._later, self._torque = z2(n_s), z2(n_s), z2(n_s), z2(n_s)
            self._G = wp.zeros((N, n_c, n_s), dtype=f64)
            self._switch = wp.zeros(N, dtype=int)
            self._stalled = wp.zeros((N, n_s), dtype=int)
            self._touch = wp.zeros(N, dtype=int)
        t = wp.to_torch
        d = self.d
        self.rest, self.K, self.b, self.tension = t(self._rest), t(self._K), t(self._b), t(self._tension)
        self.phi, self.command, self.later = t(self._phi), t(self._command), t(self._later)
        self.torque = t(self._torque)
        self.G, self.switch, self.stalled, self.touch = t(self._G), t(self._switch), t(self._stalled), t(self._touch)
        self.qpos_all, self.qvel_all = t(d.qpos), t(d.qvel)
        self.qpos = self.qpos_all[:, q0 : q0 + 7 * n_move].view(N, n_move, 7)
        self.qvel = self.qvel_all[:, v0 : v0 + 6 * n_move].view(N, n_move, 6)
        self.qacc_warmstart = t(d.qacc_warmstart)
        self.overflow = t(d.overflow)
        self.time = t(d.time)
        self.xpos, self.xmat = t(d.xpos), t(d.xmat)  # (N, nbody, 3), (N, nbody, 3, 3)
        top = bodies[-1]
        self.tip_R, self.tip_p = self.xmat[:, top], self.xpos[:, top]
        self.body_mass = t(self.m.body_mass) if per_world_mass else None
        self.body_inertia = t(self.m.body_inertia) if per_world_mass else None
        self.default_mass = mjm.body_mass[bodies].copy()
        self.default_inertia = mjm.body_inertia[bodies].copy()
        self._qpos0 = torch.as_tensor(mjm.qpos0, dtype=torch.float32, device=self.qpos_all.device)
        self._motor = (f64(X), f64(mjm.opt.timestep), f64(motor.max_torque), f64(motor.no_load_speed),
                       f64(motor.stall_torque))  # fmt: skip
        self.X = X
        self._use_graph = graph
        self._period_graph = None
        self._stage_graph = None

    # --- the pieces of a period ---
    def _law(self) -> None:
        d = self.d
        wp.launch(
            cable_law_kernel,
            dim=(self.n, self.n_cables),
            inputs=[d.ten_length, d.ten_velocity, self._tendon, self._actuator, self._rest, self._K, self._b],
            outputs=[d.ctrl, self._tension],
            device=self.device,
        )

    def _drive(self, k: int) -> None:
        X, h, max_torque, no_load, stall = self._motor
        wp.launch(
            drive_kernel,
            dim=self.n,
            inputs=[k, self._tension, self._G, self._command, self._later, self._switch, self._lo, self._hi],
            outputs=[X, h, max_torque, no_load, stall, self._phi, self._rest, self._stalled],
            device=self.device,
        )

    def _readings(self) -> None:
        """After the last law of a period or a staging: the spindles' load torques and the rods' contacts."""
        d = self.d
        wp.launch(torque_kernel, dim=(self.n, self.n_spindles), inputs=[self._tension, self._G, self._motor[0]],
                  outputs=[self._torque], device=self.device)  # fmt: skip
        wp.launch(zero_int_kernel, dim=self.n, inputs=[self._touch], device=self.device)
        wp.launch(touch_kernel, dim=d.naconmax, inputs=[d.nacon, d.contact.worldid], outputs=[self._touch],
                  device=self.device)  # fmt: skip

    def _period_ops(self) -> None:
        m, d = self.m, self.d
        wp.launch(zero_int2d_kernel, dim=(self.n, self.n_spindles), inputs=[self._stalled], device=self.device)
        for k in range(self.n_substeps):
            self._law()
            self._drive(k)
            mjw.step2(m, d)
            mjw.step1(m, d)
        self._law()
        self._readings()

    def _stage_ops(self) -> None:
        mjw.step1(self.m, self.d)
        self._law()
        self._readings()

    # --- what the plant calls ---
    def stage(self) -> None:
        """The position/velocity stage, tensions, torques and contacts of the current state (after a change of
        the state, the rest lengths or the hardware from outside: a reset)."""
        self._run("_stage_graph", self._stage_ops)

    def period(self) -> None:
        """One control period of every world (module docstring), from a staged state: the commands are
        `command`, and `later` from timestep `switch` on [rad/s]."""
        self._run("_period_graph", self._period_ops)

    def _run(self, name: str, ops) -> None:
        with wp.ScopedDevice(self.device):
            torch_stream = self._after_torch()
            graph = getattr(self, name)
            if graph is not None:
                wp.capture_launch(graph)
            else:
                ops()  # the first run loads (or compiles) every kernel, before a capture
                if self._use_graph:
                    with wp.ScopedCapture(device=self.device) as capture:
                        ops()  # recorded, not run
                    setattr(self, name, capture.graph)
            if torch_stream is not None:  # torch's later work waits for this
                torch_stream.wait_stream(wp.get_stream(self.device))

    def _after_torch(self):
        """On CUDA, Warp's stream waits for torch's current one (the step's torch ops wrote the inputs); returns
        torch's stream as Warp's, or None on the CPU (whose launches are synchronous)."""
        if not self.device.is_cuda:
            return None
        import torch

        torch_stream = wp.stream_from_torch(torch.cuda.current_stream(self.device.ordinal))
        wp.get_stream(self.device).wait_stream(torch_stream)
        return torch_stream

    def synchronize(self) -> None:
        """Wait for the device's work (a no-op on the CPU, whose launches are synchronous)."""
        if self.device.is_cuda:
            wp.synchronize_device(self.device)
