"""Model-based baselines with the `predict(obs)` interface of an SB3 model.

They read only what a controller on the hardware has: the observation (target, spindle angles, the
measured tip pose error). They assume the *nominal* gear ratios, springs and masses: they work on
the env's `SpineDesign` (its statics and actuation), never on its MuJoCo model; or, given a robot's
hardware file as their internal model (`model=`, `ultra-spine evaluate --model robot.json`), on a
`calibrated.CalibratedDesign` of it: inverse statics with its springs and masses, the angle fit through its
drum ratios and rest-length offsets, its forward statics for the Jacobians and the target's angles.

- `IKOpenLoop` (``ik_open_loop``): target -> exact inverse statics -> least-squares spindle angles
  -> drive the spindles there at full speed and hold. No feedback: the paper's design.
- `IKFeedback` (``ik_feedback``): the same, plus an integral correction of the measured tip pose
  error through the tip-pose Jacobian with respect to the spindle angles (forward statics).
- `IKAdaptive` (``ik_adaptive``): a fast move shaped not to excite the sway, then Newton corrections of
  the measured tip error through a Jacobian identified online (Broyden updates).
- `ZeroController` (``zero``): holds the spindles still.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ultra_spine_env.design import CORRECTION_CUTOFF, CORRECTION_POSITION_WEIGHT, SpineDesign, truncated_pinv
from ultra_spine_env.env_config import EnvConfig
from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.hardware_file import HardwareSpec
from ultra_spine_env.observation import ObservationStructure
from ultra_spine_env.rotations import quat_to_mat

#: Metres of tip position error weighed like one radian of orientation error in the feedback law
#: (the success thresholds' ratio: 0.02 rad ~ 5 mm).
POSITION_WEIGHT = CORRECTION_POSITION_WEIGHT
#: `ik_feedback`'s sway damping [s] on the paper's spine (its lowest sway mode at 1.9 Hz; docs/training.md).
SWAY_DAMPING = 0.03
_PAPER_DESIGNS: dict[tuple, SpineDesign] = {}


def lowest_sway_frequency(design: SpineDesign) -> float:
    """The nominal spine's lowest sway mode [Hz], upright with the spindles at zero (`SpineDesign.sway_modes`)."""
    frequencies, _, _ = design.sway_modes(np.zeros(design.actuation.n_spindles), design.neutral_pose)
    return float(frequencies[0])


def sway_damping_for(design: SpineDesign) -> float:
    """`ik_feedback`'s default sway damping [s] on `design`: `SWAY_DAMPING`, tuned on the paper's spine, times the
    paper spine's lowest sway frequency over this spine's (both on this design's layout and cable model): the
    velocity feedback adds about the same damping ratio to a sway of another frequency when its gain scales with
    the sway's period. Exactly `SWAY_DAMPING` on the paper's spine; a calibrated design takes its nominal one's.
    On the rated spine (2.7 Hz) 0.021 s: with 0.03 s `ik_feedback` met 92 % of 60 tuning episodes there, with
    0.021, 0.01 or none 98 % (docs/design-study.md)."""
    nominal = getattr(design, "nominal", design)
    key = (nominal.cable_model, repr(nominal.layout))
    paper = _PAPER_DESIGNS.get(key)
    if paper is None:
        paper = _PAPER_DESIGNS[key] = SpineDesign("paper", nominal.cable_model, nominal.layout)
    if nominal.spine_cfg == paper.spine_cfg:
        return SWAY_DAMPING
    return SWAY_DAMPING * lowest_sway_frequency(paper) / lowest_sway_frequency(nominal)


#: What a baseline may take as its internal model: nothing (the nominal design), a hardware file's path, a
#: `HardwareSpec`, or a design (a `CalibratedDesign`).
ModelSource = Any


def internal_model(
    nominal: SpineDesign, model: ModelSource = None, thresholds: tuple[float, float] = (0.02, 0.005)
) -> SpineDesign:
    """The design a model-based controller works on: `nominal` itself for `model` None, else the calibrated
    design of `model` (a hardware file's path, a `HardwareSpec`, or a design returned as it is), aiming within
    the success `thresholds` (rad, m).

    Raises:
        ConfigError: a hardware file that is missing, unreadable or of another robot (naming both).
    """
    if model is None:
        return nominal
    if isinstance(model, SpineDesign):
        return model
    from .calibrated import CalibratedDesign

    if isinstance(model, HardwareSpec):
        return CalibratedDesign(nominal, model, thresholds=thresholds)
    return CalibratedDesign.from_file(nominal, str(model), thresholds=thresholds)


class ObsLayout:
    """The slices of the observation a controller reads, by name from the env's `ObservationStructure`."""

    def __init__(self, structure: ObservationStructure):
        self.structure = structure
        self.spindles = structure["spindle_angles"]
        self.target = structure["target"]
        self.target_spindles = structure["target_spindle_angles"]
        self.rotvec = structure["tip_rotation_error"]
        self.dpos = structure["tip_position_error"]
        top = max(int(e.name.split("_")[1]) for e in structure.entries if e.name.startswith("vertebra_"))
        self.tip = structure[f"vertebra_{top}"]  # the top vertebra's 13 entries


class _Baseline:
    """Shared machinery: the nominal design for the statics, and batched `predict`.

    Args:
        design: the nominal spine (statics and actuation).
        structure: the observation layout of the env it controls.
        control_dt: the env's control period [s].
        action_curve: the env's `action_curve` (`linear` or `cubic`), which `_drive` inverts.
    """

    name = "baseline"

    def __init__(
        self, design: SpineDesign, structure: ObservationStructure, control_dt: float, action_curve: str = "linear"
    ):
        if action_curve not in ("linear", "cubic"):
            raise ValueError(f"action_curve must be 'linear' or 'cubic', got {action_curve!r}")
        self.design = design
        self.action_curve = action_curve
        self.layout = ObsLayout(structure)
        self.dt = control_dt
        self.max_step = design.max_speed * control_dt  # [rad] per step
        self._phi_cache: dict[tuple, np.ndarray] = {}
        self._state: dict[int, Any] = {}

    @classmethod
    def from_env(cls, env, model: ModelSource = None, **kwargs: Any) -> _Baseline:
        """A baseline for `env` (a gym env, possibly wrapped), on its nominal design, or on the hardware `model`
        (a hardware file's path, a `HardwareSpec` or a `CalibratedDesign`, `internal_model`)."""
        u = env.unwrapped
        c = u.config
        kwargs.setdefault("action_curve", c.action_curve)
        design = internal_model(u.design, model, (c.success_orientation, c.success_position))
        return cls(design, u.observation_structure, u.dt, **kwargs)

    @classmethod
    def from_config(cls, config: EnvConfig, model: ModelSource = None, **kwargs: Any) -> _Baseline:
        """A baseline for an env of `config`, with a design of its own (no MuJoCo model is built), nominal or of
        the hardware `model` (`from_env`)."""
        from ultra_spine_env.core import design_of, observation_structure_of
        from ultra_spine_env.plant import substeps

        design = design_of(config)
        dt = substeps(config.control_dt, design.timestep)[1]
        kwargs.setdefault("action_curve", config.action_curve)
        thresholds = (config.success_orientation, config.success_position)
        return cls(internal_model(design, model, thresholds), observation_structure_of(design, config), dt, **kwargs)

    def target_angles(self, target: np.ndarray) -> np.ndarray:
        """Nominal spindle angles [rad] for a target (theta_x, theta_y, psi) [rad per gap]."""
        key = tuple(np.round(np.asarray(target, dtype=float), 9))
        phi = self._phi_cache.get(key)
        if phi is None:
            phi, _ = self.design.reachable_pose(np.asarray(key))
            self._phi_cache[key] = phi
        return phi

    def reset(self) -> None:
        """Forget every episode's internal state."""
        self._state.clear()

    def forget(self, index: int) -> None:
        """Forget episode `index`'s internal state (its episode starts anew)."""
        self._state.pop(index, None)

    def _drive(self, phi_cmd: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Full-speed drive toward `phi_cmd` [rad]: the speed command that gets there this step or saturates
        (through the env's `action_curve`: the cube root of the speed's share for a cubic one)."""
        share = np.clip((phi_cmd - phi) / self.max_step, -1.0, 1.0)
        return (np.cbrt(share) if self.action_curve == "cubic" else share).astype(np.float32)

    def act(self, obs: np.ndarray, index: int) -> np.ndarray:
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3-style predict for one observation (d,) or a batch (n, d)."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if episode_start is not None:
            for i, start in enumerate(np.atleast_1d(episode_start)):
                if start:
                    self.forget(i)
        actions = np.stack([self.act(o, i) for i, o in enumerate(batch)])
        return (actions[0] if single else actions), None


class ZeroController(_Baseline):
    """Holds the spindles where they are."""

    name = "zero"

    def act(self, obs: np.ndarray, index: int) -> np.ndarray:
        return np.zeros(self.design.n_spindles, np.float32)


class IKOpenLoop(_Baseline):
    """Exact IK -> least-squares spindle angles -> full speed there and hold (no feedback)."""

    name = "ik_open_loop"

    def act(self, obs: np.ndarray, index: int) -> np.ndarray:
        L = self.layout
        return self._drive(self.target_angles(obs[L.target]), obs[L.spindles])


class IKFeedback(_Baseline):
    """`IKOpenLoop` plus an integral correction of the tip pose error through the tip Jacobian.

    The correction c [rad] integrates J+ W e: e = (rotation vector [rad], `position_weight` *
    position [m]) of the measured tip error, J the Jacobian of W (tip pose) with respect to the
    spindle angles (central differences of forward statics, nominal hardware), and the spindles are
    driven to phi_target + c - `sway_damping` [s] * J+ W v, v the tip's measured angular and linear
    velocity (base frame): a velocity feedback that moves the cables' rest lengths against the
    motion of the tip, aimed at the spine's lightly damped sway (1.9 Hz on the paper's spine; by default
    `sway_damping_for` the design: 0.03 s there, scaled with the sway's period elsewhere). J is taken at the
    measured spindle
    angles and
    taken again whenever they have moved more than `relinearize` [rad] from where it was last
    taken (0: at the target's angles only); its pseudo-inverse drops directions whose singular
    value is below `cutoff` times the largest. `gain` [1/s] sets how fast the error is
    integrated; the error is low-pass filtered over `filter_s` [s] first and only integrated once
    the spindles have reached their command (anti-windup); |c| <= `limit` [rad] per spindle.
    Relinearising and truncating matter: with one Jacobian at the target's angles the correction drifts
    along directions that barely move the tip (docs/training.md tells how the defaults were chosen).
    """

    name = "ik_feedback"

    def __init__(
        self,
        design: SpineDesign,
        structure: ObservationStructure,
        control_dt: float,
        gain: float = 1.5,
        filter_s: float = 0.3,
        limit: float = 0.5,
        cutoff: float = CORRECTION_CUTOFF,
        relinearize: float = 0.02,
        position_weight: float = POSITION_WEIGHT,
        sway_damping: float | None = None,
        action_curve: str = "linear",
    ):
        super().__init__(design, structure, control_dt, action_curve)
        self.sway_damping = sway_damping_for(design) if sway_damping is None else float(sway_damping)
        self.position_weight = position_weight
        self.gain = gain
        self.cutoff = cutoff
        self.relinearize = relinearize
        self.alpha = min(1.0, control_dt / filter_s)
        self.limit = limit  # [rad] largest correction
        self._jac_cache: dict[tuple, np.ndarray] = {}

    def pinv_jacobian(self, target: np.ndarray) -> np.ndarray:
        """Pseudo-inverse (4, 6) of the weighted tip-pose Jacobian at the target's spindle angles."""
        key = tuple(np.round(np.asarray(target, dtype=float), 9))
        cached = self._jac_cache.get(key)
        if cached is None:
            cached = self._jac_cache[key] = self.pinv_jacobian_at(self.target_angles(target), target)
        return cached

    def pinv_jacobian_at(self, phi0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Pseudo-inverse (4, 6) of the weighted tip-pose Jacobian at spindle angles `phi0` [rad]
        (nominal hardware, `SpineDesign.tip_jacobian` at the equilibrium found from the target's
        reachable pose)."""
        design = self.design
        _, init = design.reachable_pose(np.asarray(target, dtype=float))
        pose = design.equilibrium(phi0, init=init)
        J = design.tip_jacobian(phi0, pose, self.position_weight)
        # Truncated: the gear-ratio error leaves a residual the spindles cannot remove, and the nominal
        # Jacobian's weak directions would drift far on it (0.3 rad), to where the hardware's tip errors are large.
        return truncated_pinv(J, self.cutoff)

    def command(self, obs: np.ndarray, index: int, extra: np.ndarray | None = None) -> np.ndarray:
        """Spindle angles [rad] to drive to: phi_target + correction (+ `extra`, an offset added by a
        learned residual), within the travel. Updates episode `index`'s integrator."""
        L = self.layout
        target = obs[L.target]
        phi_target = self.target_angles(target)
        e = np.concatenate([obs[L.rotvec], self.position_weight * obs[L.dpos]])
        phi = obs[L.spindles]
        extra = np.zeros(len(phi)) if extra is None else extra
        # Episode state: filtered error, correction, and (relinearize > 0) where J was last taken and its J+.
        filtered, correction, lin = self._state.get(index, (e, np.zeros(len(phi)), None))
        filtered = filtered + self.alpha * (e - filtered)
        # Anti-windup: integrate only once the spindles have arrived where they were sent; while
        # they travel, the error says nothing about the gear ratios.
        if np.max(np.abs(phi_target + correction + extra - phi)) < self.max_step:
            if self.relinearize > 0 and (lin is None or np.max(np.abs(phi - lin[0])) > self.relinearize):
                try:
                    lin = (phi.copy(), self.pinv_jacobian_at(phi, target))
                except ForwardStaticsError:
                    pass  # no equilibrium near these angles: keep the last linearisation (or the target's)
            P = lin[1] if lin is not None else self.pinv_jacobian(target)
            correction = correction + self.gain * self.dt * (P @ filtered)
            correction = np.clip(correction, -self.limit, self.limit)
        self._state[index] = (filtered, correction, lin)
        command = phi_target + correction + extra
        if self.sway_damping:
            tip = obs[L.tip]
            omega = quat_to_mat(tip[3:7]) @ tip[10:13]  # [rad/s], base frame
            v = np.concatenate([omega, self.position_weight * tip[7:10]])
            P = lin[1] if lin is not None else self.pinv_jacobian(target)
            command = command - self.sway_damping * (P @ v)
        travel = self.design.actuation.travel
        return np.clip(command, travel[:, 0], travel[:, 1])

    def act(self, obs: np.ndarray, index: int, extra: np.ndarray | None = None) -> np.ndarray:
        """Speed shares toward `command` (with `extra` [rad], a learned residual's offset, added)."""
        return self._drive(self.command(obs, index, extra), obs[self.layout.spindles])


def zv_shaper(modes: list[tuple[float, float]], dt: float) -> list[tuple[float, float]]:
    """The zero-vibration input shaper of `modes` [(frequency [Hz], damping ratio)], as (delay [steps of
    `dt`], amplitude) impulses: per mode two impulses, 1/(1+k) now and k/(1+k) half a damped period later,
    k = exp(-zeta pi / sqrt(1 - zeta^2)); several modes convolved. The amplitudes sum to 1."""
    impulses = [(0.0, 1.0)]
    for f, zeta in modes:
        zeta = min(max(zeta, 0.0), 0.9)
        k = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
        half = 0.5 / (f * math.sqrt(1.0 - zeta**2)) / dt  # [steps]
        impulses = [(t + dt_, a * b) for t, a in impulses for dt_, b in ((0.0, 1 / (1 + k)), (half, k / (1 + k)))]
    return impulses


class IKAdaptive(_Baseline):
    """The model-based baseline at its best: a fast move shaped not to excite the sway, and Newton
    corrections of the measured tip error through a Jacobian identified online.

    - Move: the spindles follow a reference that runs at full speed to the command, passed through a
      zero-vibration shaper (`zv_shaper`) of the sway modes the move excites most: of the nominal spine's
      modes at the target (`SpineDesign.sway_modes`), the one with the largest share of the static tip
      motion, and the next if its share is at least `participation` of that and its frequency more than
      10 % away. The move ends a shaper delay (half a sway period per mode) after the reference arrives.
    - Identify and correct: once the shaped command has rested `settle_s` [s], the measured tip error
      e (rotation vector [rad], position_weight x position [m]) and the command give a quasi-static
      sample of the hardware's map from spindle angles to tip pose; the Jacobian, the nominal one at
      the target at first (`SpineDesign.tip_jacobian`), takes Broyden's update from successive
      samples, and the command moves by its truncated pseudo-inverse times e (a Newton step). Until
      both errors are under `tolerance` times the success thresholds, or `max_corrections` steps.
    """

    name = "ik_adaptive"

    def __init__(
        self,
        design: SpineDesign,
        structure: ObservationStructure,
        control_dt: float,
        settle_s: float = 0.06,
        tolerance: float = 0.5,
        max_corrections: int = 8,
        cutoff: float = CORRECTION_CUTOFF,
        participation: float = 0.6,
        position_weight: float = POSITION_WEIGHT,
        success_orientation: float = 0.02,
        success_position: float = 0.005,
        action_curve: str = "linear",
    ):
        super().__init__(design, structure, control_dt, action_curve)
        self.settle_steps = int(round(settle_s / control_dt))
        self.tolerance = tolerance
        self.max_corrections = max_corrections
        self.cutoff = cutoff
        self.participation = participation
        self.position_weight = position_weight
        self.thresholds = (success_orientation, success_position)
        self._plans: dict[tuple, tuple] = {}

    @classmethod
    def from_env(cls, env, model: ModelSource = None, **kwargs: Any) -> IKAdaptive:
        c = env.unwrapped.config
        kwargs.setdefault("success_orientation", c.success_orientation)
        kwargs.setdefault("success_position", c.success_position)
        return super().from_env(env, model, **kwargs)

    def plan(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float]]]:
        """(target angles [rad], nominal weighted tip Jacobian (6, n_spindles), shaper impulses) of a target."""
        key = tuple(np.round(np.asarray(target, dtype=float), 9))
        cached = self._plans.get(key)
        if cached is None:
            d = self.design
            phi, pose = d.reachable_pose(np.asarray(key))
            J = d.tip_jacobian(phi, pose, self.position_weight)
            freqs, zetas, shapes = d.sway_modes(phi, pose)
            # Each mode's share of the static move's tip motion: the move is the equilibrium's shift from
            # upright to the target, projected on the mass-normalised modes.
            n = d.spine_cfg.n_vertebrae - 1
            move = d.forward.sensitivity(*pose, d.actuation.rest_lengths(phi)) @ (-d.actuation.X * d.actuation.G @ phi)
            from ultra_spine_env.model import vertebra_inertia

            cfg = d.spine_cfg
            inertia = vertebra_inertia(cfg)
            m = np.concatenate([np.concatenate([np.full(3, mv), inertia]) for mv in cfg.vertebra_masses()])
            q = shapes.T @ (m * move)
            tip = np.abs(shapes[6 * (n - 1) : 6 * n]) * np.abs(q)[None, :]
            share = tip.sum(axis=0)
            low = [i for i in range(len(freqs)) if 0.2 < freqs[i] < 8.0][:4]
            order = sorted(low, key=lambda i: -share[i])
            # The dominant mode, and the next if it moves the tip nearly as much and is not within the
            # first shaper's reach (a ZV shaper tolerates about 10 % of frequency error).
            chosen = [order[0]] + [
                i
                for i in order[1:2]
                if share[i] >= self.participation * share[order[0]] and abs(freqs[i] / freqs[order[0]] - 1) > 0.1
            ]
            chosen = [(float(freqs[i]), float(zetas[i])) for i in chosen]
            cached = self._plans[key] = (phi, J, zv_shaper(chosen, self.dt))
        return cached

    def _pinv(self, J: np.ndarray) -> np.ndarray:
        U, S, Vt = np.linalg.svd(J, full_matrices=False)
        inv = np.where(S >= self.cutoff * S[0], 1.0 / np.maximum(S, 1e-12), 0.0)
        return (Vt.T * inv) @ U.T

    def act(self, obs: np.ndarray, index: int) -> np.ndarray:
        L = self.layout
        phi = obs[L.spindles]
        e = np.concatenate([obs[L.rotvec], self.position_weight * obs[L.dpos]])
        target = obs[L.target]
        st = self._state.get(index)
        if st is None:
            phi_t, J, shaper = self.plan(target)
            depth = int(math.ceil(max(t for t, _ in shaper))) + 2
            st = self._state[index] = {
                "cmd": phi_t.copy(),
                "J": J.copy(),
                "shaper": shaper,
                "hist": [phi.copy() for _ in range(depth + 1)],  # the reference, newest last
                "quiet": 0,
                "last": None,
                "corrections": 0,
                "done": False,
            }
        hist, shaper = st["hist"], st["shaper"]
        settled = st["quiet"] >= len(hist) + self.settle_steps
        if settled and not st["done"]:
            rot, pos = np.linalg.norm(e[:3]), np.linalg.norm(e[3:]) / self.position_weight
            if rot < self.tolerance * self.thresholds[0] and pos < self.tolerance * self.thresholds[1]:
                st["done"] = True
            elif st["corrections"] >= self.max_corrections:
                st["done"] = True
            else:
                if st["last"] is not None:  # Broyden: the tip moved by -(e - e_last) for the command's change
                    d_phi = st["cmd"] - st["last"][0]
                    d_tip = -(e - st["last"][1])
                    if d_phi @ d_phi > 1e-12:
                        st["J"] = st["J"] + np.outer(d_tip - st["J"] @ d_phi, d_phi) / (d_phi @ d_phi)
                st["last"] = (st["cmd"].copy(), e.copy())
                travel = self.design.actuation.travel
                st["cmd"] = np.clip(st["cmd"] + self._pinv(st["J"]) @ e, travel[:, 0], travel[:, 1])
                st["corrections"] += 1
                st["quiet"] = 0
        # The reference runs to the command at full speed; the spindles follow it through the shaper.
        u = hist[-1] + np.clip(st["cmd"] - hist[-1], -self.max_step, self.max_step)
        hist.append(u)
        del hist[0]
        st["quiet"] = st["quiet"] + 1 if np.array_equal(u, st["cmd"]) else 0
        c = np.zeros_like(u)
        for delay, amplitude in shaper:  # a delay between steps: interpolated
            k, f = int(delay), delay - int(delay)
            older = hist[-1 - k]
            oldest = hist[-2 - k] if k + 2 <= len(hist) else older
            c += amplitude * ((1.0 - f) * older + f * oldest)
        return self._drive(c, phi)
