"""One robot's hardware across episodes: `pin` writes a `HardwareSpec` into an env right after its reset, and
`PinnedHardware` does so at every reset.

A stand-in, tool-side, for the env option `hardware=` (the lead's, in the step): it writes the plant's
`Hardware` arrays and the MuJoCo model's springs, damping and masses, sets the rest lengths with the offsets,
places the spine at rest in the equilibrium of that hardware at the reset's spindle angles (forward statics),
and recomputes the reset's observation and info. The actuation delay needs an env made with that delay
(`make_pinned_env` sets `actuation_delay`); eyelet friction needs an env that models it. Once the env takes
`hardware=`, `make_pinned_env(env_id, spec, ...)` becomes `gym.make(env_id, hardware=path, ...)`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ultra_spine_env.hardware_file import HardwareSpec


def pin(env: gym.Env, spec: HardwareSpec) -> tuple[np.ndarray, dict[str, Any]]:
    """Give the episode `env` has just been reset to (its spine 0) the hardware `spec`; returns the reset's
    observation and info again, for that hardware.

    Raises:
        ValueError: `spec` belongs to another robot (ConfigError, naming both), or asks for a delay or friction
            the env was not made with.
    """
    u = env.unwrapped
    design, plant, core = u.design, u.plant, u.core
    spec.check(design)
    i = 0
    hw = plant.hardware
    h = plant._h  # the MuJoCo timestep [s]
    steps = int(round(spec.delay / h))
    if steps != int(plant.delay[i]):
        if not plant._delayed:
            raise ValueError(
                f"hardware has an actuation delay of {spec.delay} s, the env none: make it with "
                f"actuation_delay={spec.delay} (make_pinned_env does)"
            )
        plant.delay[i] = steps
    ph = plant.physics(i)
    if np.size(spec.friction):
        if hw.friction.shape[1] != np.size(spec.friction):
            raise ValueError(
                f"hardware has {np.size(spec.friction)} eyelet friction coefficients, the env models "
                f"{hw.friction.shape[1]} eyelets: make it with eyelet_friction > 0"
            )
        hw.friction[i] = spec.friction
        ph.batch.mu[ph.index] = spec.friction
    hw.G[i] = spec.G
    if getattr(hw, "rest_offset", None) is None:  # (N, n_cables) [m], read by the oracle (until Hardware has it)
        hw.rest_offset = np.zeros(hw.stiffness.shape)
    hw.rest_offset[i] = spec.rest_offset
    hw.stiffness[i] = spec.stiffness
    hw.damping[i] = spec.damping
    hw.mass_scale[i] = spec.mass_scale
    ph.set_cable_stiffness(spec.stiffness)
    ph.set_cable_damping(spec.damping)
    ph.set_vertebra_masses(spec.mass_scale)
    rest = spec.rest_lengths(design, plant.phi[i])
    ph.set_rest_lengths(rest)
    init = ph.vertebra_poses()
    R, p, _ = design.forward.solve(rest, init=init, stiffness=spec.stiffness, mass=spec.masses(design))
    ph.set_vertebra_poses(R, p)
    plant.motor_torque[i] = design.actuation.X * (ph.batch.T_drum[ph.index] @ spec.G)
    # The reset's observation and info again, for this hardware (SpineStep.reset's last lines).
    n_s = design.n_spindles
    zeros = np.zeros((1, n_s))
    flags = np.zeros((1, n_s), bool)
    q = core.quantities(None, zeros, flags, flags)
    for sl, value in core._per_episode:
        core._obs[:, sl] = value(q)
    obs, _, info = core.outcome(None, zeros, q=q)
    return obs[0], info


class PinnedHardware(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Every episode of `env` on the hardware `hardware` (`pin` after each reset): the targets and starts still come
    from the reset seed, the hardware no longer. `hardware`: a `HardwareSpec`, a hardware file's document (a
    dict) or its path; recorded in the env spec as the document, so a Minari dataset's `recover_environment()`
    pins it again."""

    def __init__(self, env: gym.Env, hardware: HardwareSpec | dict | str):
        from ultra_spine_env.hardware_file import from_dict, load

        design = env.unwrapped.design
        if isinstance(hardware, HardwareSpec):
            spec = hardware
        elif isinstance(hardware, dict):
            spec = from_dict(hardware, design, "<hardware document>")
        else:
            spec = load(hardware, design)
        spec.check(design)
        gym.utils.RecordConstructorArgs.__init__(self, hardware=spec.to_dict(design))
        gym.Wrapper.__init__(self, env)
        self.hardware_spec = spec

    def reset(self, **kwargs: Any):
        self.env.reset(**kwargs)
        return pin(self.env, self.hardware_spec)


def make_pinned_env(env_id: str, spec: HardwareSpec, **env_kwargs: Any) -> gym.Env:
    """`gym.make(env_id, **env_kwargs)` whose every episode runs on `spec` (`PinnedHardware`), made with the
    spec's actuation delay (and, if it has eyelet friction, with eyelet friction modelled at its mean)."""
    kwargs = dict(env_kwargs)
    if spec.delay and not kwargs.get("actuation_delay"):
        kwargs["actuation_delay"] = spec.delay
    if np.size(spec.friction) and np.any(spec.friction > 0) and not kwargs.get("eyelet_friction"):
        kwargs["eyelet_friction"] = float(np.mean(spec.friction))
    return PinnedHardware(gym.make(env_id, **kwargs), spec)
