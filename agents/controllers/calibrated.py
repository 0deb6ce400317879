"""A calibrated design: the model-based controllers' internal model with a robot's identified hardware (a hardware
file, `ultra_spine_env.hardware_file`) in place of the nominal one.

`CalibratedDesign(nominal, spec)` is a `SpineDesign` whose statics and actuation are the robot's:

- `actuation`: the coupling matrix G of the file and the neutral rest lengths plus its rest-length offsets, so
  that `rest_lengths(phi)` = L0_neutral + offset - X G phi and `fit_angles` fits through the identified G;
- `forward`: forward statics with the file's spring constants and masses by default (`equilibrium`,
  `tip_jacobian`, the sensitivity the feedback law and the adaptive controller use);
- `inverse_rest_lengths`: exact inverse statics under the file's masses, rest lengths = length - tension / K
  with each cable's identified K;
- `reachable_pose(target)`: the spindle angles at which the *identified* robot's top vertebra rests at the
  env's target pose (the nominal spine's reachable pose of `target`, what the env measures against): the
  calibrated inverse statics and least-squares fit first, then Levenberg-Marquardt on the identified forward
  statics toward that pose, each error over its success threshold, as the oracle does on the true hardware
  (`refine`; without it, the fit alone, which aims at the pose family's pose rather than at the env's target:
  on 80 episodes of 8 robots with their true hardware as the model, 26 % success against 34 % refined and the
  oracle's 36 %);
- `sway_modes`: the modes of the identified springs, masses and damping.

The controllers take it through `model=` (`registry.make_baseline(name, env, model="robot.json")`).
"""

from __future__ import annotations

import numpy as np

from ultra_spine_env.actuation import Actuation
from ultra_spine_env.design import Pose, SpineDesign
from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.hardware_file import HardwareSpec, load
from ultra_spine_env.rotations import log_map
from ultra_spine_env.statics import ForwardStatics, InverseStatics

#: The success thresholds `reachable_pose` aims within by default (the envs': 20 mrad, 5 mm).
THRESHOLDS = (0.02, 0.005)
#: Levenberg-Marquardt of `reachable_pose`: iterations, largest step per spindle [rad].
REFINE_ITERATIONS, REFINE_STEP = 25, 0.1


class CalibratedForward(ForwardStatics):
    """Forward statics whose default spring constants [N/m] and masses [kg] are a robot's (`ForwardStatics` with
    `stiffness` and `mass` filled in where a caller gives none)."""

    def __init__(self, cfg, cable_set, stiffness: np.ndarray, masses: np.ndarray):
        super().__init__(cfg, cable_set)
        self.stiffness = np.asarray(stiffness, dtype=float)
        self._masses = np.asarray(masses, dtype=float)

    def _k(self, stiffness):
        return self.stiffness if stiffness is None else stiffness

    def _m(self, mass):
        return self._masses if mass is None else mass

    def residual_batch(self, R, p, rest_lengths, stiffness=None, mass=None):
        return super().residual_batch(R, p, rest_lengths, self._k(stiffness), self._m(mass))

    def residual(self, R, p, rest_lengths, stiffness=None, mass=None):
        return super().residual(R, p, rest_lengths, self._k(stiffness), self._m(mass))

    def residual_jacobian(self, R, p, rest_lengths, stiffness=None, mass=None, jacobian=True):
        return super().residual_jacobian(R, p, rest_lengths, self._k(stiffness), self._m(mass), jacobian)

    def sensitivity(self, R, p, rest_lengths, stiffness=None, mass=None):
        return super().sensitivity(R, p, rest_lengths, self._k(stiffness), self._m(mass))

    def jacobian_fd(self, R, p, rest_lengths, stiffness=None, mass=None, h=1e-7):
        return super().jacobian_fd(R, p, rest_lengths, self._k(stiffness), self._m(mass), h)

    def solve(self, rest_lengths, init=None, tol=1e-9, max_iter=60, stiffness=None, mass=None, continuation=True):
        return super().solve(
            rest_lengths, init, tol, max_iter, self._k(stiffness), self._m(mass), continuation=continuation
        )


class CalibratedDesign(SpineDesign):
    """`nominal` with the hardware `spec` (module docstring). `refine`: `reachable_pose` aims the identified robot
    at the env's target pose (default), else only the calibrated inverse statics and angle fit."""

    def __init__(
        self,
        nominal: SpineDesign,
        spec: HardwareSpec,
        refine: bool = True,
        thresholds: tuple[float, float] = THRESHOLDS,
    ):
        spec.check(nominal)
        self.nominal = nominal
        self.hardware = spec
        self.refine = refine
        self.thresholds = (float(thresholds[0]), float(thresholds[1]))
        self.spine_name, self.cable_model, self.layout = nominal.spine_name, nominal.cable_model, nominal.layout
        self.cable_set = nominal.cable_set
        masses = spec.masses(nominal)
        low = float(np.min(masses))
        cfg = nominal.spine_cfg.replace(mass=low, extra_mass=tuple(float(m - low) for m in masses))
        self.spine_cfg = cfg  # the identified masses (vertebra_masses); K and damping per cable below
        self.inverse = InverseStatics(cfg, self.cable_set, "exact")
        self.forward = CalibratedForward(cfg, self.cable_set, spec.stiffness, masses)
        act = Actuation(
            nominal.layout,
            nominal.cable_names,
            cfg.n_vertebrae,
            nominal.cable_model,
            nominal.actuation.neutral_rest_lengths + spec.rest_offset,
        )
        act.G = spec.G.copy()
        self.actuation = act
        R, p, _ = self.forward.solve(act.rest_lengths(np.zeros(act.n_spindles)), init=nominal.neutral_pose)
        self.neutral_pose = (R, p)
        self._reachable_cache = {}

    @classmethod
    def from_file(
        cls, nominal: SpineDesign, path: str, refine: bool = True, thresholds: tuple[float, float] = THRESHOLDS
    ) -> CalibratedDesign:
        """The calibrated design of a hardware file (`hardware_file.load`; ConfigError for another robot's)."""
        return cls(nominal, load(path, nominal), refine, thresholds)

    @property
    def cable_names(self) -> tuple[str, ...]:
        return self.nominal.cable_names

    def inverse_rest_lengths(self, R: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Rest lengths [m] that hold poses (R, p) on the identified robot: exact inverse statics under its masses,
        length - tension / K with each cable's identified K."""
        sol = self.inverse.solve_pose(R, p)
        return sol.lengths - sol.tensions / self.hardware.stiffness

    def fitted_angles(self, target: np.ndarray) -> tuple[np.ndarray, Pose]:
        """The calibrated inverse statics of the family pose at `target` [rad per gap] and the least-squares spindle
        angles [rad] through the identified G and offsets, with the identified robot's equilibrium there."""
        family = self.family_pose(target)
        phi = self.actuation.fit_angles(self.inverse_rest_lengths(*family))
        R, p, _ = self.forward.solve(self.actuation.rest_lengths(phi), init=family)
        return phi, (R, p)

    def reachable_pose(self, target: np.ndarray, family: Pose | None = None) -> tuple[np.ndarray, Pose]:
        """Spindle angles [rad] and the identified robot's equilibrium (R, p) there, for `target` (theta_x,
        theta_y, psi) [rad per gap] (module docstring)."""
        key = tuple(np.round(np.asarray(target, dtype=float), 12))
        cached = self._reachable_cache.get(key)
        if cached is None:
            target = np.asarray(target, dtype=float)
            phi, pose = self.fitted_angles(target)
            if self.refine:
                _, goal = self.nominal.reachable_pose(target)
                phi, pose = self.aim(phi, pose, goal[0][-1], goal[1][-1])
            cached = (phi, pose)
            if len(self._reachable_cache) > 4096:
                self._reachable_cache.clear()
            self._reachable_cache[key] = cached
        return cached[0].copy(), cached[1]

    def aim(self, phi: np.ndarray, pose: Pose, R_t: np.ndarray, p_t: np.ndarray) -> tuple[np.ndarray, Pose]:
        """Spindle angles [rad] from `phi` (at equilibrium `pose`) that bring the identified robot's top vertebra to
        (R_t, p_t [m]), and its equilibrium there: Levenberg-Marquardt on the identified forward statics with each
        error over its success threshold (`thresholds`); where the result misses one threshold, again with that
        error weighed 2 and 4 times more (as the oracle does, `controllers.oracle`), keeping a result that meets
        both if one does."""
        rot, pos = self.thresholds
        best = self._lm(phi, pose, R_t, p_t, 1.0 / rot, 1.0 / pos)
        if self._meets(best[2]):
            return best[0], best[1]
        for a, b in ((1.0, 2.0), (1.0, 4.0), (2.0, 1.0), (4.0, 1.0)):
            trial = self._lm(best[0], best[1], R_t, p_t, a / rot, b / pos)
            if self._meets(trial[2]):
                return trial[0], trial[1]
        return best[0], best[1]

    def _meets(self, errors: tuple[float, float]) -> bool:
        return errors[0] < self.thresholds[0] and errors[1] < self.thresholds[1]

    def _lm(self, phi, pose, R_t, p_t, w_rot: float, w_pos: float) -> tuple[np.ndarray, Pose, tuple[float, float]]:
        """Levenberg-Marquardt toward (R_t, p_t) with the rotation error [rad] weighed `w_rot` and the position
        error [m] `w_pos`: (angles, equilibrium, (rotation error [rad], position error [m]))."""
        w = w_pos / w_rot
        travel = self.actuation.travel

        def residual(pose_):
            R, p = pose_
            return np.concatenate([log_map(R_t @ R[-1].T), w * (p_t - p[-1])])

        r = residual(pose)
        lam = 1e-6
        for _ in range(REFINE_ITERATIONS):
            J = self.tip_jacobian(phi, pose, w)
            accepted = False
            for _ in range(8):
                step = np.linalg.solve(J.T @ J + lam * np.eye(len(phi)), J.T @ r)
                step *= min(1.0, REFINE_STEP / max(float(np.max(np.abs(step))), 1e-12))
                trial = np.clip(phi + step, travel[:, 0], travel[:, 1])
                try:
                    R, p, _ = self.forward.solve(self.actuation.rest_lengths(trial), init=pose, continuation=False)
                except ForwardStaticsError:
                    lam = max(lam * 10.0, 1e-4)
                    continue
                rt = residual((R, p))
                if rt @ rt < r @ r:
                    phi, pose, r, accepted = trial, (R, p), rt, True
                    lam = max(lam / 3.0, 1e-9)
                    break
                lam = max(lam * 10.0, 1e-4)
            if not accepted or np.max(np.abs(step)) < 1e-7:
                break
        return phi, pose, (float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:]) / w))

    def sway_modes(self, phi: np.ndarray, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`SpineDesign.sway_modes` with the identified springs, masses (inertia scaled with them) and damping."""
        from ultra_spine_env.model import vertebra_inertia

        spec, fs = self.hardware, self.forward
        rest = self.actuation.rest_lengths(phi)
        _, parts = fs._residual(*pose, rest, spec.stiffness, fs._masses)
        J, Gc = fs._jacobian(parts, spec.stiffness, cable_gradients=True)
        taut = parts[4] > 0.0
        nominal_inertia = vertebra_inertia(self.nominal.spine_cfg)
        m = np.concatenate(
            [np.concatenate([np.full(3, mv), nominal_inertia * s]) for mv, s in zip(fs._masses, spec.mass_scale)]
        )
        scale = 1.0 / np.sqrt(m)
        Kn = -(scale[:, None] * J * scale[None, :])
        w2, V = np.linalg.eigh(0.5 * (Kn + Kn.T))
        shapes = scale[:, None] * V
        C = (Gc[taut].T * spec.damping[taut]) @ Gc[taut]
        omega = np.sqrt(np.maximum(w2, 0.0))
        zeta = np.einsum("ij,ik,kj->j", shapes, C, shapes) / np.maximum(2.0 * omega, 1e-12)
        return omega / (2.0 * np.pi), zeta, shapes
