"""Accuracy benchmark: each integrator and timestep against an RK4 reference, its cost and stability.

For each cable model (routed: the envs'; segmented: the paper's):
- scenarios: 5 s episodes at rest in an equilibrium, the spindles commanded every 20 ms (the env's control
  period) at most at their speed limit and turned at every timestep, as the env's drive turns them
  (`spindle_trajectory`): with the `columns` spindles, from the upright equilibrium: `random` commands, a
  `smooth` path through three targets of Bend's workspace, and `bang_hold` (full speed to a target and
  hold, what `ik_open_loop` does); from a bent equilibrium (the spine at the edge of Bend's workspace):
  `bent_smooth` and `bent_bang`; with the `bend_twist` spindles, from a bent and twisted one:
  `twist_bang` (full speed to the opposite twist and bend, and back) and `twist_random`. Every setting
  gets the same spindle angles at every timestep (the same model and controls);
- reference: classical RK4 at 0.125 ms of the same model, NTRT's cable law evaluated at every
  stage with the rest lengths of that instant (written here: MuJoCo's RK4 cannot call the law between
  its stages);
- per setting (integrator x timestep): the largest deviation of the top vertebra from the
  reference over the episode, position [mm] and orientation [mrad] (sampled every control period,
  worst scenario), the physics time of one 20 ms control period on one core [us] (interleaved
  with the other settings), and the stability limit: the largest timestep whose one-step
  transition map (linearised at the upright and at a bent equilibrium, finite differences) has a
  spectral radius <= 1, and the margin limit / timestep.

`choose` picks the fastest setting within the tolerances (0.5 mm, 2.5 mrad) in every scenario, with a
margin >= 2.5.

Run: `ultra-spine bench --only accuracy [--seconds S] [--json FILE]`
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from ultra_spine_env.config import SpineConfig, load_spine_config
from ultra_spine_env.design import SpineDesign
from ultra_spine_env.errors import ForwardStaticsError
from ultra_spine_env.physics import SpinePhysics

from ._common import interleave, limit_threads, one_core, script_main

CONTROL_DT = 0.02  # [s]
EPISODE_S = 5.0
REFERENCE_DT = 0.000125  # [s]
TIMESTEPS = (0.0005, 0.001, 0.002, 0.0025, 0.02 / 6, 0.004, 0.005, 0.01)  # [s], each divides the control period
INTEGRATORS = ("euler", "implicitfast")
SCENARIOS = ("random", "smooth", "bang_hold", "bent_smooth", "bent_bang", "twist_bang", "twist_random")
#: Where the scenarios start (theta_x, theta_y, psi) [rad per gap]: the equilibrium of its spindle angles.
STARTS = {"bent_smooth": (0.13, -0.12, 0.0), "bent_bang": (-0.14, 0.1, 0.0), "twist_bang": (0.08, -0.06, 0.045)}
STARTS["twist_random"] = STARTS["twist_bang"]
#: The layout each scenario drives with.
LAYOUTS = {"twist_bang": "bend_twist", "twist_random": "bend_twist"}
TOLERANCE = {"position_mm": 0.5, "orientation_mrad": 2.5}
MARGIN = 2.5


def spindle_trajectory(scenario: str, setup: _Setup, steps: int, seed: int = 0) -> np.ndarray:
    """Spindle angles (steps, n_spindles) [rad] at the end of each control period: the commands of `scenario`
    at the spindles' speed limit, within their travel, from the scenario's start (`STARTS`; upright at 0).

    - ``random``, ``twist_random``: a uniform command in [-1, 1] every period;
    - ``smooth``, ``bent_smooth``: through the nominal spindle angles of three targets of Bend's workspace
      (|theta_x|, |theta_y| <= 0.15 rad per gap), a cosine blend of 1.6 s to each;
    - ``bang_hold``, ``bent_bang``: full speed to one such target's angles, then held (what `ik_open_loop`
      does);
    - ``twist_bang``: full speed to the mirrored pose's angles (bend and twist reversed), and back at 2.5 s.
    """
    rng = np.random.default_rng(seed)
    layout = setup.design.layout
    n = len(layout.spindles)
    step_max = layout.motor.max_speed * CONTROL_DT
    travel = layout.travel
    targets = []
    while len(targets) < 3:  # targets the design holds: with segmented cables some buckle (docs/design.md)
        try:
            targets.append(setup.design.reachable_pose(np.array([*rng.uniform(-0.15, 0.15, 2), 0.0]))[0])
        except ForwardStaticsError:
            continue
    phi = setup.start_angles(scenario)
    start = phi.copy()
    if scenario == "twist_bang":
        mirrored = setup.design.reachable_pose(-np.array(STARTS[scenario]))[0]
    out = np.empty((steps, n))
    for k in range(steps):
        t = (k + 1) * CONTROL_DT
        if scenario in ("random", "twist_random"):
            move = rng.uniform(-1.0, 1.0, n) * step_max
        elif scenario in ("smooth", "bent_smooth"):
            leg = min(int(t // 1.6), 2)
            a = start if leg == 0 else targets[leg - 1]
            u = min(1.0, (t - 1.6 * leg) / 1.6)
            move = a + (0.5 - 0.5 * np.cos(np.pi * u)) * (targets[leg] - a) - phi
        elif scenario in ("bang_hold", "bent_bang"):
            move = targets[0] - phi
        elif scenario == "twist_bang":
            move = (mirrored if t < 2.5 else start) - phi
        else:
            raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")
        phi = np.clip(phi + np.clip(move, -step_max, step_max), travel[:, 0], travel[:, 1])
        out[k] = phi
    return out


class _Setup:
    """One cable model and layout: the spine, its start equilibria and the rest lengths of spindle angles."""

    def __init__(self, cfg: SpineConfig, cable_model: str, layout: str = "columns"):
        self.cfg = cfg
        self.cable_model = cable_model
        self.design = SpineDesign(cfg, cable_model, layout)
        self.ik = self.design.inverse
        self.neutral = self.ik.solve(0.0, 0.0, 0.0)
        self.actuation = self.design.actuation
        self.layout = self.design.layout

    def start_angles(self, scenario: str) -> np.ndarray:
        """The spindle angles [rad] a scenario starts from (0: upright)."""
        if scenario not in STARTS:
            return np.zeros(len(self.layout.spindles))
        return self.design.reachable_pose(np.array(STARTS[scenario]))[0]

    def physics(self, integrator: str, timestep: float, phi0: np.ndarray | None = None) -> SpinePhysics:
        """The spine at rest in the equilibrium of spindle angles `phi0` (upright by default)."""
        ph = SpinePhysics.from_config(self.cfg.replace(integrator=integrator, timestep=timestep), self.cable_model)
        if phi0 is None or not np.any(phi0):
            ph.set_rest_lengths(self.neutral.rest_lengths)
            ph.set_vertebra_poses(self.neutral.R, self.neutral.p)
            return ph
        R, p = self.design.equilibrium(phi0)
        ph.set_rest_lengths(self.rest_lengths(phi0))
        ph.set_vertebra_poses(R, p)
        return ph

    def rest_lengths(self, phi: np.ndarray) -> np.ndarray:
        return self.actuation.rest_lengths(phi)


def _tip(ph: SpinePhysics) -> tuple[np.ndarray, np.ndarray]:
    R, p = ph.vertebra_poses()
    return R[-1], p[-1]


def run_setting(
    setup: _Setup, integrator: str, timestep: float, phi: np.ndarray, phi0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Top vertebra rotations (steps, 3, 3) and centroids (steps, 3) [m] after each control period, the spindles
    turned at every timestep from `phi0` through `phi` (a period's move spread evenly over its timesteps, the rest
    lengths at each timestep those of its start: the env's drive)."""
    ph = setup.physics(integrator, timestep, phi0)
    n_sub = int(round(CONTROL_DT / timestep))
    Rs, ps = [], []
    previous = phi0
    for row in phi:
        step = (row - previous) / n_sub

        def drive(k: int, previous=previous, step=step) -> None:
            ph.set_rest_lengths(setup.rest_lengths(previous + (k + 1) * step))

        ph.set_rest_lengths(setup.rest_lengths(previous))
        ph.batch.advance(n_sub, drive)
        previous = row
        R, p = _tip(ph)
        Rs.append(R)
        ps.append(p)
    return np.array(Rs), np.array(ps)


def run_reference(
    setup: _Setup, phi: np.ndarray, phi0: np.ndarray, timestep: float = REFERENCE_DT
) -> tuple[np.ndarray, np.ndarray]:
    """`run_setting` with classical RK4 on MuJoCo's state (positions integrated on the manifold), the rest lengths
    ramped with time within each period (the limit of the env's drive at small timesteps)."""
    ph = setup.physics("euler", timestep, phi0)
    m, d = ph.model, ph.data
    n_sub = int(round(CONTROL_DT / timestep))
    h = timestep

    def accel(qpos: np.ndarray, qvel: np.ndarray, angles: np.ndarray) -> np.ndarray:
        ph.set_rest_lengths(setup.rest_lengths(angles))
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        ph.apply_cable_law()
        mujoco.mj_fwdActuation(m, d)
        mujoco.mj_fwdAcceleration(m, d)
        mujoco.mj_fwdConstraint(m, d)
        return d.qacc.copy()

    def moved(qpos: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
        q = qpos.copy()
        mujoco.mj_integratePos(m, q, vel, dt)
        return q

    q, v = d.qpos.copy(), d.qvel.copy()
    Rs, ps = [], []
    previous = phi0
    for row in phi:
        rate = (row - previous) / CONTROL_DT  # [rad/s] within the period
        for j in range(n_sub):
            a0 = previous + rate * (j * h)
            a1 = accel(q, v, a0)
            v2 = v + 0.5 * h * a1
            a2 = accel(moved(q, v, 0.5 * h), v2, a0 + rate * 0.5 * h)
            v3 = v + 0.5 * h * a2
            a3 = accel(moved(q, v2, 0.5 * h), v3, a0 + rate * 0.5 * h)
            v4 = v + h * a3
            a4 = accel(moved(q, v3, h), v4, a0 + rate * h)
            q = moved(q, (v + 2 * v2 + 2 * v3 + v4) / 6.0, h)
            v = v + h * (a1 + 2 * a2 + 2 * a3 + a4) / 6.0
        previous = row
        d.qpos[:] = q
        d.qvel[:] = v
        mujoco.mj_fwdPosition(m, d)
        R, p = _tip(ph)
        Rs.append(R)
        ps.append(p)
    return np.array(Rs), np.array(ps)


def deviation(a: tuple[np.ndarray, np.ndarray], ref: tuple[np.ndarray, np.ndarray]) -> dict:
    """Largest top-vertebra deviation over the episode: position [mm], orientation [mrad]."""
    (Ra, pa), (Rr, pr) = a, ref
    pos = np.linalg.norm(pa - pr, axis=1)
    cos = (np.einsum("kij,kij->k", Ra, Rr) - 1.0) / 2.0  # trace(Ra^T Rr) = sum of elementwise products
    ang = np.arccos(np.clip(cos, -1.0, 1.0))
    return {"position_mm": float(pos.max() * 1e3), "orientation_mrad": float(ang.max() * 1e3)}


def spectral_radius(setup: _Setup, integrator: str, timestep: float, pose: tuple[float, float, float]) -> float:
    """Spectral radius of one timestep's transition map, linearised at the equilibrium of `pose`'s exact IK
    rest lengths (central differences in the tangent space of (qpos, qvel))."""
    sol = setup.ik.solve(*pose)
    ph = setup.physics(integrator, timestep)
    ph.set_rest_lengths(sol.rest_lengths)
    ph.set_vertebra_poses(sol.R, sol.p)
    m, d = ph.model, ph.data
    q0, v0 = d.qpos.copy(), d.qvel.copy()
    nv = m.nv
    eps = 1e-7

    def step(dq: np.ndarray, dv: np.ndarray) -> np.ndarray:
        q = q0.copy()
        mujoco.mj_integratePos(m, q, dq, 1.0)
        d.qpos[:] = q
        d.qvel[:] = v0 + dv
        d.qacc_warmstart[:] = 0.0
        ph.advance(1)
        out = np.empty(2 * nv)
        mujoco.mj_differentiatePos(m, out[:nv], 1.0, q0, d.qpos)
        out[nv:] = d.qvel - v0
        return out

    J = np.empty((2 * nv, 2 * nv))
    for i in range(2 * nv):
        e = np.zeros(2 * nv)
        e[i] = eps
        J[:, i] = (step(e[:nv], e[nv:]) - step(-e[:nv], -e[nv:])) / (2 * eps)
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def stability_limit(setup: _Setup, integrator: str, poses=((0.0, 0.0, 0.0), (0.15, 0.15, 0.0))) -> float:
    """The largest timestep [s] (to 2 %) whose transition map is stable at every pose of `poses`."""

    def stable(dt: float) -> bool:
        return all(spectral_radius(setup, integrator, dt, pose) <= 1.0 + 1e-9 for pose in poses)

    lo, hi = 0.001, 0.002
    while stable(hi):
        lo, hi = hi, 2 * hi
        if hi > 0.2:
            return hi
    while hi / lo > 1.02:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)


def cost_us(setups: dict[str, _Setup], settings: list[tuple[str, str, float]], seconds: float) -> dict:
    """Physics time of one control period [us] per (cable model, integrator, timestep), interleaved, one core."""
    blocks = {}
    for cm, integ, dt in settings:
        s = setups[cm]
        ph = s.physics(integ, dt)
        n_sub = int(round(CONTROL_DT / dt))
        rest = s.rest_lengths(np.full(len(s.layout.spindles), 0.1))
        ph.set_rest_lengths(rest)

        def block(ph=ph, n_sub=n_sub) -> int:
            for _ in range(10):
                ph.advance(n_sub)
            return 10

        blocks[f"{cm}|{integ}|{dt}"] = block
    r = interleave(blocks, seconds)
    return {k: 1e6 / v["cpu_rate"] for k, v in r.items()}


def choose(results: list[dict]) -> dict | None:
    """The fastest setting within `TOLERANCE` of the reference with a stability margin >= `MARGIN`."""
    ok = [
        r
        for r in results
        if r["position_mm"] <= TOLERANCE["position_mm"]
        and r["orientation_mrad"] <= TOLERANCE["orientation_mrad"]
        and r["margin"] >= MARGIN
    ]
    return min(ok, key=lambda r: r["cost_us"]) if ok else None


def run(
    seconds: float = 2.0,
    cable_models: tuple[str, ...] = ("routed", "segmented"),
    timesteps: tuple[float, ...] = TIMESTEPS,
    integrators: tuple[str, ...] = INTEGRATORS,
    scenarios: tuple[str, ...] = SCENARIOS,
    episode_s: float = EPISODE_S,
    reference_dt: float = REFERENCE_DT,
    cpu: int | None = None,
    log=None,
) -> dict:
    """The table for every cable model: deviation, cost, stability limit and margin per setting."""
    limit_threads()
    log = log or (lambda msg: None)
    cfg = load_spine_config("paper")
    steps = int(round(episode_s / CONTROL_DT))
    out: dict = {
        "reference": {"integrator": "rk4", "timestep_s": reference_dt},
        "episode_s": episode_s,
        "scenarios": list(scenarios),
        "tolerance": TOLERANCE,
        "margin_required": MARGIN,
        "spine": {"inertia": cfg.inertia, "rod_contacts": cfg.rod_contacts},
    }
    with one_core(cpu):
        setups = {cm: _Setup(cfg, cm) for cm in cable_models}
        twist = {cm: _Setup(cfg, cm, "bend_twist") for cm in cable_models if any(sc in LAYOUTS for sc in scenarios)}
        settings = [(cm, i, dt) for cm in cable_models for i in integrators for dt in timesteps]
        costs = cost_us(setups, settings, seconds)
        for cm in cable_models:
            s = setups[cm]
            t0 = time.perf_counter()
            setup_of = {sc: twist[cm] if sc in LAYOUTS else s for sc in scenarios}
            starts = {sc: setup_of[sc].start_angles(sc) for sc in scenarios}
            phis = {sc: spindle_trajectory(sc, setup_of[sc], steps) for sc in scenarios}
            refs = {sc: run_reference(setup_of[sc], phis[sc], starts[sc], reference_dt) for sc in scenarios}
            log(f"bench accuracy: {cm} reference in {time.perf_counter() - t0:.1f} s")
            limits = {i: stability_limit(s, i) for i in integrators}
            rows = []
            for integ in integrators:
                for dt in timesteps:
                    devs = [
                        deviation(run_setting(setup_of[sc], integ, dt, phis[sc], starts[sc]), refs[sc])
                        for sc in scenarios
                    ]
                    rows.append(
                        {
                            "integrator": integ,
                            "timestep_s": dt,
                            "position_mm": max(d["position_mm"] for d in devs),
                            "orientation_mrad": max(d["orientation_mrad"] for d in devs),
                            "per_scenario": dict(zip(scenarios, devs)),
                            "cost_us": costs[f"{cm}|{integ}|{dt}"],
                            "stability_limit_s": limits[integ],
                            "margin": limits[integ] / dt,
                        }
                    )
            best = choose(rows)
            out[cm] = {"settings": rows, "stability_limit_s": limits, "chosen": best}
    return out


def table(results: dict) -> str:
    """The study as Markdown, one table per cable model."""
    lines = []
    for cm in ("routed", "segmented"):
        if cm not in results:
            continue
        r = results[cm]
        best = r["chosen"]
        lines += [
            f"**{cm}** (stability limits: "
            + ", ".join(f"{i} {v * 1e3:.1f} ms" for i, v in r["stability_limit_s"].items())
            + f"; chosen: {best['integrator']} {best['timestep_s'] * 1e3:g} ms)"
            if best
            else f"**{cm}**: no setting within the tolerances",
            "",
            "| integrator | timestep [ms] | position [mm] | orientation [mrad] | cost per 20 ms [us] | margin |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for row in r["settings"]:
            mark = " (chosen)" if best is row or (best and row == best) else ""
            lines.append(
                f"| {row['integrator']}{mark} | {row['timestep_s'] * 1e3:g} | {row['position_mm']:.3f} | "
                f"{row['orientation_mrad']:.2f} | {row['cost_us']:.0f} | {row['margin']:.1f} |"
            )
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    script_main(run, __doc__)


if __name__ == "__main__":
    main()
