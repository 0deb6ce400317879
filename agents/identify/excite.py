"""The excitation: a spindle trajectory that makes the hardware identifiable in half a minute, and its run on an
env (a seeded hidden robot or a given hardware file) or its command file for a lab (docs/lab.md).

What the trajectory is, and why:

- **Quasi-static holds at spread spindle-angle sets.** At rest, the spine's pose is the equilibrium of its
  cables and its weight (forward statics), which depends on every drum ratio (through the rest lengths
  L0 = L0_neutral + offset - X G phi), every spring constant and rest-length offset, and the vertebrae's
  masses, and on nothing dynamic (damping, inertia, delay). Each hold gives 24 numbers (four vertebrae's
  position and orientation) averaged over the hold, for about 84 unknowns (16 drum ratios, 32 springs, 32
  offsets, 4 masses on the `columns` layout), so about 14 holds, at angle sets that differ in every spindle,
  determine them. A drum's ratio shows in how the pose moves with its spindle's angle (the farther the holds
  spread, the better); a spring against its offset in how the pose moves with the cable's tension (the holds
  also wind antagonistic spindles together, which changes the tensions and not the bend); the holds spread
  over the workspace the targets need (the reachable angles of targets across it), where the model must be
  right.
- **Smooth moves between them.** The spine's lowest sway modes (1.7-2 Hz) are damped at about 4 %: a move at
  full speed leaves a millimetre of sway that takes seconds to die. Each move follows a cycloid (speed
  1 - cos, zero acceleration at both ends) lasting at least `min_move` [s], and the holds are visited in a
  short tour, so the sway left is a fraction of a millimetre; the hold's average over `hold` [s] (about two
  sway periods) cancels most of what is left.
- **Nothing dynamic is identified from it.** The holds do not determine damping; the common scale of the
  springs and the masses is determined by no kinematic data at all (statics and dynamics alike see only K/m);
  the actuation delay shows in the spindle angles' lag behind the commands, where the commands are recorded.

`excitation(design, seconds=30)` plans it; `run_excitation(env, plan)` runs it on an env and returns the log
(`mocap.MocapLog`, with a motion-capture noise); `write_commands` writes it for a robot (time, spindle angles
[rad], speeds [rad/s]).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ultra_spine_env.errors import ForwardStaticsError

from .mocap import LAB_MOCAP, MocapLog, MocapNoise

#: Defaults of the plan [s]: the whole trajectory, each hold, the shortest move.
SECONDS, HOLD, MIN_MOVE = 30.0, 1.0, 0.8
#: The path's reach, in units of the Bend workspace's 0.15 rad per gap, and the tension moves' sizes [rad].
RADIUS, TENSION, COMMON, WIND = 0.6, 0.15, 0.3, 0.5
#: Share of the spindles' top speed a move may use at its peak.
SPEED_SHARE = 0.9


def cycloid(tau: np.ndarray) -> np.ndarray:
    """The cycloidal move from 0 to 1 over tau in [0, 1]: speed 1 - cos(2 pi tau), zero acceleration at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau - np.sin(2.0 * math.pi * tau) / (2.0 * math.pi)


def zvd_shaper(frequency: float, zeta: float) -> np.ndarray:
    """The zero-vibration-derivative input shaper of a mode (frequency [Hz], damping ratio): three impulses
    (delay [s], amplitude) over one damped period, amplitudes summing to 1; it leaves about 1 % of a mode 5 %
    off its frequency (a zero-vibration shaper 8 %)."""
    zeta = min(max(zeta, 0.0), 0.5)
    k = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    half = 0.5 / (frequency * math.sqrt(1.0 - zeta**2))
    a = np.array([1.0, 2.0 * k, k * k])
    return np.column_stack([np.array([0.0, half, 2.0 * half]), a / a.sum()])


@dataclass(frozen=True)
class Excitation:
    """A trajectory of holds: from spindle angles 0, a move into `holds[i]` [rad], held `hold` [s], for every i.
    Move i is a cycloid of `cycloids[i]` [s] passed through the input shaper `shapers[i]` (impulses (delay [s],
    amplitude)): the sum of copies of the cycloid, each delayed and scaled by an impulse.

    Attributes:
        holds: (n_holds, n_spindles) [rad].
        cycloids: (n_holds,) [s] each move's cycloid.
        shapers: each move's shaper, (k, 2) arrays.
        hold: [s] each hold's duration.
        spindles: the spindles' names.
    """

    holds: np.ndarray
    cycloids: np.ndarray
    shapers: tuple[np.ndarray, ...]
    hold: float
    spindles: tuple[str, ...]

    @property
    def moves(self) -> np.ndarray:
        """Each move's duration [s]: its cycloid and its shaper's last delay."""
        return np.array([c + sh[-1, 0] for c, sh in zip(self.cycloids, self.shapers)])

    @property
    def duration(self) -> float:
        """The whole trajectory [s]."""
        return float(np.sum(self.moves) + len(self.holds) * self.hold)

    def segments(self) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
        """(start [s], move duration [s], angles before, angles after) of every move."""
        out, t, prev = [], 0.0, np.zeros(self.holds.shape[1])
        for target, move in zip(self.holds, self.moves):
            out.append((t, float(move), prev, target))
            t += float(move) + self.hold
            prev = target
        return out

    def hold_windows(self) -> list[tuple[float, float]]:
        """(start, end) [s] of every hold."""
        return [(start + move, start + move + self.hold) for start, move, _, _ in self.segments()]

    def angles(self, t: np.ndarray) -> np.ndarray:
        """Planned spindle angles (len(t), n_spindles) [rad] at times `t` [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((len(t), self.holds.shape[1]))
        for (start, _, a, b), T, shaper in zip(self.segments(), self.cycloids, self.shapers):
            active = t >= start
            s = sum(amp * cycloid((t[active] - start - delay) / T) for delay, amp in shaper)
            out[active] = a + (b - a) * s[:, None]
        return out

    def speeds(self, t: np.ndarray) -> np.ndarray:
        """Planned spindle speeds (len(t), n_spindles) [rad/s] at times `t` [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((len(t), self.holds.shape[1]))
        for (start, _, a, b), T, shaper in zip(self.segments(), self.cycloids, self.shapers):
            v = np.zeros(len(t))
            for delay, amp in shaper:
                tau = (t - start - delay) / T
                inside = (tau >= 0.0) & (tau <= 1.0)
                v[inside] += amp * (1.0 - np.cos(2.0 * math.pi * tau[inside])) / T
            out += (b - a)[None, :] * v[:, None]
        return out


def bend_directions(design: Any, theta: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """The spindle angles [rad] that bend the nominal spine by `theta` [rad per gap] about x and about y (half the
    difference of the reachable angles of (+theta, 0) and (-theta, 0), and of (0, +theta) and (0, -theta))."""
    out = []
    for axis in (0, 1):
        t = np.zeros(3)
        t[axis] = theta
        plus, _ = design.reachable_pose(t)
        minus, _ = design.reachable_pose(-t)
        out.append(0.5 * (plus - minus))
    return out[0], out[1]


def tension_directions(design: Any) -> np.ndarray:
    """Unit spindle-angle directions (k, n_spindles) that change the tensions more than the tip's pose: the nominal
    tip Jacobian's weak right singular vectors at the upright pose (antagonists wound together), largest
    entry 1."""
    J = design.tip_jacobian(np.zeros(design.n_spindles), design.neutral_pose, 4.0)
    _, S, Vt = np.linalg.svd(J)
    weak = Vt[S < 0.15 * S[0]] if np.any(S < 0.15 * S[0]) else Vt[-1:]
    if len(S) < Vt.shape[0]:
        weak = np.vstack([weak, Vt[len(S) :]])
    return weak / np.max(np.abs(weak), axis=1, keepdims=True)


def feasible(design: Any, phi: np.ndarray, torque_share: float = 0.7, tension_share: float = 0.5) -> bool:
    """Whether the nominal spine holds still at `phi` [rad] with margin for a robot off by 15 %: within the travel,
    an equilibrium, no tension above `tension_share` of the limit, no spindle's load torque above `torque_share`
    of the motor's limit (so no spindle stalls on its way there). Slack cables are allowed (large bends slacken
    a few: those holds say nothing of their springs, the others do)."""
    travel = design.actuation.travel
    if np.any(phi < travel[:, 0]) or np.any(phi > travel[:, 1]):
        return False
    try:
        R, p = design.equilibrium(phi)
    except ForwardStaticsError:
        return False
    fs, act, cfg = design.forward, design.actuation, design.spine_cfg
    rest = act.rest_lengths(phi)
    _, parts = fs._residual(R, p, rest, cfg.stiffness, None)
    stretch = parts[4]
    T = cfg.stiffness * np.maximum(stretch, 0.0)
    if T.max() > tension_share * cfg.tension_limit:
        return False
    torque = act.X * (T @ act.G)
    return bool(np.all(np.abs(torque) < torque_share * design.layout.motor.max_torque))


def excitation(
    design: Any,
    seconds: float = SECONDS,
    hold: float = HOLD,
    min_move: float = MIN_MOVE,
    radius: float = RADIUS,
    tension: float = TENSION,
    common: float = COMMON,
    wind: float = WIND,
    shaped: bool = False,
) -> Excitation:
    """The excitation of `design` in at most `seconds` [s] (module docstring): as many holds of `hold` [s] as fit,
    evenly around a closed path in the bend plane (a rounded square reaching `radius` times the Bend workspace's
    0.15 rad per gap on each axis, `bend_directions`); hold k is also moved by +-`tension` [rad] along the
    directions that wind antagonists together (`tension_directions`, the sign alternating hold by hold) and by
    +-`common` [rad] on every spindle (the sign alternating every second hold), so that the tensions change
    between holds as much as the bend; a hold the nominal spine would not keep with margin (`feasible`) is drawn
    in toward the centre. Each move is a cycloid of at least `min_move` [s] at up to `SPEED_SHARE` of the top
    speed, `shaped` (optionally) by a ZVD shaper of the nominal spine's two lowest sway modes at its destination.

    Raises:
        ValueError: `seconds` too short for three holds, or a non-positive `hold` or `min_move`.
    """
    if hold <= 0 or min_move <= 0:
        raise ValueError(f"hold and min_move must be > 0 s, got {hold} and {min_move}")
    if seconds < 3 * (hold + min_move):
        raise ValueError(
            f"an excitation of {seconds} s has no room for three holds of {hold} s and moves of {min_move} s: "
            f"at least {3 * (hold + min_move):.1f} s"
        )
    ex, ey = bend_directions(design)
    weak = tension_directions(design)
    v = SPEED_SHARE * design.max_speed
    n_s = design.n_spindles
    ones = np.ones(n_s)
    unshaped = np.array([[0.0, 1.0]])

    def point(k: int, n: int, shrink: float = 1.0) -> np.ndarray:
        a = 2.0 * math.pi * (k + 0.5) / n
        c, s = math.cos(a), math.sin(a)
        u, w = math.copysign(abs(c) ** 0.5, c), math.copysign(abs(s) ** 0.5, s)
        extra = (1.0 if k % 2 == 0 else -1.0) * tension * weak[(k // 2) % len(weak)]
        extra = extra + (wind + (1.0 if (k // 2) % 2 == 0 else -1.0) * common) * ones
        return shrink * (radius * (u * ex + w * ey) + extra)

    def shaper(phi: np.ndarray) -> np.ndarray:
        if not shaped:
            return unshaped
        try:
            f, z, _ = design.sway_modes(phi, design.equilibrium(phi))
        except ForwardStaticsError:
            return unshaped
        low = f > 0.3
        if not np.any(low):
            return unshaped
        return zvd_shaper(float(np.mean(f[low][:2])), float(np.mean(z[low][:2])))

    def timing(holds: np.ndarray) -> np.ndarray:
        starts = np.vstack([np.zeros(n_s), holds[:-1]])
        return np.array([max(min_move, 2.0 * float(np.max(np.abs(b - a))) / v) for a, b in zip(starts, holds)])

    # The most holds whose moves (with a shaper's half second, if shaped) fit; then each made feasible.
    pad = 0.55 if shaped else 0.0

    def rough(count: int) -> float:
        return float(timing(np.array([point(k, count) for k in range(count)])).sum() + count * (hold + pad))

    # The most holds whose moves fit (the time is not monotonic in n: the signs' pattern changes with it).
    fits = [k for k in range(3, int(seconds / (hold + min_move)) + 1) if rough(k) <= seconds]
    n = max(fits) if fits else 2
    while n >= 3:
        holds = []
        for k in range(n):
            for shrink in (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0):
                phi = point(k, n, shrink)
                if feasible(design, phi):
                    break
            holds.append(phi)
        holds = np.array(holds)
        cyc = timing(holds)
        shapers = tuple(shaper(h) for h in holds)
        plan = Excitation(holds, cyc, shapers, float(hold), tuple(design.layout.spindle_names))
        if plan.duration <= seconds:
            return plan
        n = max((k for k in fits if k < n), default=2)
    raise ValueError(
        f"an excitation of {seconds} s has no room for three holds of {hold} s and the moves between them: "
        f"at least {rough(3):.1f} s here"
    )


def write_commands(plan: Excitation, path: str | Path, rate: float = 100.0) -> Path:
    """The plan as a command file for a robot: a table of time [s], each spindle's angle [rad] and speed
    [rad/s] at `rate` [Hz] (columns `time`, `spindle_<name>`, `speed_<name>`), whole or not at all."""
    t = np.arange(0.0, plan.duration + 0.5 / rate, 1.0 / rate)
    phi, w = plan.angles(t), plan.speeds(t)
    buf = io.StringIO()
    buf.write(
        f"# ultra-spine excitation: {len(plan.holds)} holds of {plan.hold} s, {plan.duration:.2f} s; angles [rad], "
        "speeds [rad/s]; drive the spindles to these angles (position control) and record time, the spindle "
        "angles and the vertebrae's poses (docs/lab.md)\n"
    )
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["time", *(f"spindle_{s}" for s in plan.spindles), *(f"speed_{s}" for s in plan.spindles)])
    for k in range(len(t)):
        wr.writerow([f"{t[k]:.4f}", *(f"{x:.6f}" for x in phi[k]), *(f"{x:.6f}" for x in w[k])])
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(buf.getvalue())
    tmp.replace(path)
    return path


class PlanFollower:
    """Speed commands that make the spindles follow a plan: the plan's speed over the coming control period plus a
    fifth of the angle error per period (an encoder loop), through the env's action curve; `predict` as SB3's."""

    name = "excitation"

    def __init__(self, plan: Excitation, dt: float, max_speed: float, action_curve: str = "linear", spindles=None):
        self.plan, self.dt, self.max_speed, self.cubic = plan, dt, max_speed, action_curve == "cubic"
        self.spindles = spindles  # the observation's slice of the spindle angles
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def command(self, phi: np.ndarray) -> np.ndarray:
        """The action [-1, 1] (n_spindles,) at control step k with spindle angles `phi` [rad]; advances k."""
        t0, t1 = self.k * self.dt, (self.k + 1) * self.dt
        a, b = self.plan.angles(np.array([t0, t1]))
        speed = (b - a) / self.dt + 0.2 * (a - phi) / self.dt
        share = np.clip(speed / self.max_speed, -1.0, 1.0)
        self.k += 1
        return (np.cbrt(share) if self.cubic else share).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if episode_start is not None and np.any(episode_start):
            self.k = 0
        return self.command(np.asarray(observation, dtype=float)[self.spindles]), None


class MocapInfo(gym.Wrapper):
    """Adds the motion capture to every info: `mocap_pose` (n_moving, 7): each moving vertebra's centroid [m] and
    quaternion (w x y z), base frame, with `noise` (`mocap.MocapNoise`) drawn from its own generator (seeded with
    `seed`), and `mocap_pose_true` without it."""

    def __init__(self, env: gym.Env, noise: MocapNoise = LAB_MOCAP, seed: int = 0):
        super().__init__(env)
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    def _poses(self) -> tuple[np.ndarray, np.ndarray]:
        qpos = self.env.unwrapped.plant.reading().qpos
        true = np.array(qpos[0], dtype=float)
        return self.noise.apply(true[None], self.rng)[0], true

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        noisy, true = self._poses()
        return obs, {**info, "mocap_pose": noisy, "mocap_pose_true": true}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        noisy, true = self._poses()
        return obs, reward, terminated, truncated, {**info, "mocap_pose": noisy, "mocap_pose_true": true}


def run_excitation(
    env: gym.Env,
    plan: Excitation,
    noise: MocapNoise = LAB_MOCAP,
    seed: int = 0,
    noise_seed: int | None = None,
    source: str = "",
) -> tuple[MocapLog, np.ndarray]:
    """Run `plan` on `env` from `env.reset(seed=seed)` (the env's hardware: the seed's draw, or a pinned one) and
    record it as a motion capture would (`MocapInfo` with `noise`, its generator seeded with `noise_seed`,
    default `seed`). Returns the log (one sample per control period, the reset's first) and the exact poses
    (T, n_moving, 7) beside it.

    Raises:
        RuntimeError: the spine diverged or a cable overloaded during the run (the plan does not suit this robot).
    """
    from ultra_spine_env.hardware_file import robot_identity

    u = env.unwrapped
    design, dt = u.design, u.dt
    rec = MocapInfo(env, noise, seed if noise_seed is None else noise_seed)
    follower = PlanFollower(plan, dt, design.max_speed, u.config.action_curve)
    steps = int(math.ceil(plan.duration / dt))
    obs, info = rec.reset(seed=seed)
    times, phis, commands = [0.0], [np.array(info["spindle_angles"], dtype=float)], []
    poses, truth = [info["mocap_pose"]], [info["mocap_pose_true"]]
    for k in range(steps):
        a = follower.command(np.asarray(info["spindle_angles"], dtype=float))
        commands.append(np.asarray(a, dtype=float) ** (3 if follower.cubic else 1) * design.max_speed)
        obs, _, terminated, truncated, info = rec.step(a)
        if info["diverged"] or info["overload"]:
            what = "diverged" if info["diverged"] else "overloaded a cable"
            raise RuntimeError(f"the spine {what} at {(k + 1) * dt:.2f} s of the excitation")
        times.append((k + 1) * dt)
        phis.append(np.array(info["spindle_angles"], dtype=float))
        poses.append(info["mocap_pose"])
        truth.append(info["mocap_pose_true"])
    commands.append(np.zeros(design.n_spindles))
    n_m = design.spine_cfg.n_vertebrae - 1
    log = MocapLog(
        time=np.array(times),
        phi=np.array(phis),
        vertebrae=tuple(range(1, n_m + 1)),
        poses=np.array(poses),
        commands=np.array(commands),
        spindles=tuple(design.layout.spindle_names),
        robot={k: v for k, v in robot_identity(design).items() if k in ("spine", "cable_model", "layout")},
        source=source or f"excitation on {env.spec.id if env.spec else 'env'} seed {seed}",
    )
    return log, np.array(truth)


def record_dataset(
    env_id: str,
    plan: Excitation,
    dataset_id: str,
    env_kwargs: dict[str, Any] | None = None,
    hardware: Any = None,
    noise: MocapNoise = LAB_MOCAP,
    seed: int = 0,
    noise_seed: int | None = None,
    overwrite: bool = False,
    data_format: str = "arrow",
) -> str:
    """Run `plan` on `env_id` (reset with `seed`; on `hardware`, a `HardwareSpec` pinned across the episode, else the
    seed's draw) and write it as a Minari dataset of one episode: observations, actions, every info key, the
    episode's hardware (`evaluation.datasets.HardwareInfo`) and the motion capture (`MocapInfo`:
    `infos["mocap_pose"]` with `noise`, `infos["mocap_pose_true"]` without). Returns the dataset id.

    Raises:
        ValueError: a dataset of that id exists and not `overwrite`, or an unknown data format.
        ConfigError: Minari is not installed.
    """
    import warnings

    import ultra_spine_env
    from ultra_spine_env.hardware_file import pinned_kwargs

    from ..evaluation.datasets import DATA_FORMATS, HardwareInfo, import_minari

    minari = import_minari()
    if data_format not in DATA_FORMATS:
        raise ValueError(f"data_format must be one of {DATA_FORMATS}, got {data_format!r}")
    if dataset_id in minari.list_local_datasets():
        if not overwrite:
            raise ValueError(f"dataset {dataset_id!r} exists under {minari.storage.get_dataset_path()} (--overwrite)")
        minari.delete_dataset(dataset_id)
    kwargs = {"episode_duration": 600.0, **dict(env_kwargs or {})}  # the excitation ends it, not the episode's length
    if hardware is not None:
        from ultra_spine_env.core import design_of
        from ultra_spine_env.env_config import load_env_config

        design = design_of(load_env_config(ultra_spine_env.ENV_IDS[env_id], **kwargs))
        kwargs.update(pinned_kwargs(hardware, design))
    env = gym.make(env_id, **kwargs)
    u = env.unwrapped
    rec = MocapInfo(env, noise, seed if noise_seed is None else noise_seed)
    collector = minari.DataCollector(HardwareInfo(rec), record_infos=True, data_format=data_format)
    follower = PlanFollower(plan, u.dt, u.design.max_speed, u.config.action_curve)
    try:
        obs, info = collector.reset(seed=seed)
        for _ in range(int(math.ceil(plan.duration / u.dt))):
            a = follower.command(np.asarray(info["spindle_angles"], dtype=float))
            obs, _, terminated, truncated, info = collector.step(a)
            if terminated:
                raise RuntimeError("the spine diverged or overloaded a cable during the excitation")
        with warnings.catch_warnings():
            for key in ("author", "author_email", "code_permalink"):
                warnings.filterwarnings("ignore", message=f"`{key}` is set to None", category=UserWarning)
            collector.create_dataset(
                dataset_id=dataset_id,
                eval_env=env.spec,
                algorithm_name="ultra-spine excitation",
                description=(
                    f"the excitation ({len(plan.holds)} holds of {plan.hold} s, {plan.duration:.1f} s) on {env_id} "
                    "with "
                    f"env kwargs {kwargs}, reset seed {seed}"
                    + (" on a pinned hardware" if hardware is not None else "")
                    + f"; infos hold the motion capture (mocap_pose: {noise.position} m, {noise.rotation} rad noise) "
                    "and the episode's hardware (hardware_*)"
                ),
                requirements=[f"ultra-spine-env=={ultra_spine_env.__version__}"],
            )
    finally:
        collector.close()
    return dataset_id
