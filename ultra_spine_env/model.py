"""Builds the MuJoCo model of the spine from its configuration and geometry.

Every body, site, tendon and actuator is named:
- bodies ``vertebra_<i>``; vertebra 0 is welded to the world (no joint), the others have free joints
  ``vertebra_<i>_free``; each body's frame sits at the centroid of its nodes, which is also its
  centre of mass (the statics puts M/4 on each node; the inertia here is that of those four masses);
- sites ``v<i>_<node>`` at the nodes A-D;
- one spatial tendon per cable, named like the cable (``vert_A_0_1``, ``saddle_DA_0_1``), through
  the sites of its path: a routed cable passes the intermediate sites as frictionless eyelets;
- one actuator per cable, ``spring_<cable>``, that is the cable's spring and damper:
  force = K ctrl - K length - b velocity, clamped to (-inf, 0]. ``ctrl`` is the rest length [m], so
  the cable's tension is K (L - L0) + b dL/dt when positive and exactly 0 when slack, damping
  included.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .config import SpineConfig
from .geometry import NODE_NAMES, Cable, cable_paths, pose_family, vertebra_nodes
from .rotations import mat_to_quat

#: Force clamp of the cable actuators [N]: only the upper (slack) side matters; the lower one is far
#: above any tension reached, overload is detected by the environment, not clamped.
_FORCE_FLOOR = -1e7
_CABLE_RGBA = {"vertical": "0.8 0.8 0.8 1", "saddle": "0.9 0.3 0.3 1"}


@dataclass(frozen=True)
class SpineModel:
    """A compiled spine: the MuJoCo model, its config and the cables in tendon/actuator order."""

    model: mujoco.MjModel
    cfg: SpineConfig
    cable_model: str
    cables: tuple[Cable, ...]

    @property
    def cable_names(self) -> tuple[str, ...]:
        """Cable names, in tendon (and actuator) order."""
        return tuple(c.name for c in self.cables)


def vertebra_inertia(cfg: SpineConfig) -> np.ndarray:
    """Principal inertia (3,) [kg m^2] of four point masses M/4 at the nodes, about the centroid."""
    nodes = vertebra_nodes(cfg.edge_length)
    m = cfg.mass / 4.0
    return np.array([m * np.sum(nodes[:, (i + 1) % 3] ** 2 + nodes[:, (i + 2) % 3] ** 2) for i in range(3)])


def _fmt(v) -> str:
    return " ".join(f"{x:.17g}" for x in np.atleast_1d(v))


def site_name(vertebra: int, node: int) -> str:
    """Name of the site at `node` (index into A-D) of `vertebra`."""
    return f"v{vertebra}_{NODE_NAMES[node]}"


def model_xml(cfg: SpineConfig, cable_model: str | None = None) -> str:
    """The MJCF text of the spine, upright."""
    cable_model = cable_model or cfg.cable_model
    nodes = vertebra_nodes(cfg.edge_length)
    R, p = pose_family(cfg.n_vertebrae, cfg.spacing, cfg.edge_length)
    inertia = vertebra_inertia(cfg)
    r = cfg.rod_radius
    colors = ("0.85 0.55 0.2 1", "0.3 0.5 0.85 1")
    bodies = []
    for i in range(cfg.n_vertebrae):
        joint = "" if i == 0 else f'<freejoint name="vertebra_{i}_free"/>'
        rods = "".join(
            f'<geom name="vertebra_{i}_rod_{NODE_NAMES[j]}" type="capsule" size="{r}" '
            f'fromto="0 0 0 {_fmt(nodes[j])}" rgba="{colors[i == 0]}"/>'
            for j in range(4)
        )
        sites = "".join(f'<site name="{site_name(i, j)}" pos="{_fmt(nodes[j])}" size="{1.6 * r}"/>' for j in range(4))
        bodies.append(
            f'<body name="vertebra_{i}" pos="{_fmt(p[i])}" quat="{_fmt(mat_to_quat(R[i]))}">{joint}'
            f'<inertial pos="0 0 0" mass="{cfg.mass:.17g}" diaginertia="{_fmt(inertia)}"/>{rods}{sites}</body>'
        )
    cables = cable_paths(cfg.n_vertebrae, cable_model)
    tendons = "".join(
        f'<spatial name="{c.name}" width="0.0015" rgba="{_CABLE_RGBA[c.kind]}">'
        + "".join(f'<site site="{site_name(v, j)}"/>' for v, j in c.path)
        + "</spatial>"
        for c in cables
    )
    K, b = cfg.stiffness, cfg.damping
    actuators = "".join(
        f'<general name="spring_{c.name}" tendon="{c.name}" gaintype="fixed" gainprm="{K:.17g}" '
        f'biastype="affine" biasprm="0 {-K:.17g} {-b:.17g}" forcelimited="true" '
        f'forcerange="{_FORCE_FLOOR:g} 0" ctrllimited="false"/>'
        for c in cables
    )
    # Integrator: implicitfast treats the cables' damping (the actuators' velocity term) implicitly,
    # which keeps stiff, damped cables stable at 1 ms, at the cost of one factorisation; it skips the
    # Coriolis derivatives of `implicit`, which matter little at these speeds. Contacts are off: the
    # vertebrae touch nothing.
    return (
        '<mujoco model="ultra_spine">'
        '<compiler angle="radian" inertiafromgeom="false"/>'
        f'<option timestep="{cfg.timestep:.17g}" gravity="0 0 {-cfg.gravity:.17g}" integrator="implicitfast">'
        '<flag contact="disable"/></option>'
        '<visual><global offwidth="640" offheight="480"/></visual>'
        "<worldbody>"
        '<light pos="0 -1 1.5" dir="0 0.6 -1" directional="true"/>'
        '<geom name="floor" type="plane" size="0.5 0.5 0.01" pos="0 0 -0.12" rgba="0.9 0.9 0.9 1"/>'
        + "".join(bodies)
        + "</worldbody>"
        f"<tendon>{tendons}</tendon><actuator>{actuators}</actuator></mujoco>"
    )


def build_model(cfg: SpineConfig, cable_model: str | None = None) -> SpineModel:
    """Compile the spine's MuJoCo model; the actuators' ctrl (rest lengths) start at 0 (set them)."""
    cable_model = cable_model or cfg.cable_model
    model = mujoco.MjModel.from_xml_string(model_xml(cfg, cable_model))
    return SpineModel(model=model, cfg=cfg, cable_model=cable_model, cables=cable_paths(cfg.n_vertebrae, cable_model))
