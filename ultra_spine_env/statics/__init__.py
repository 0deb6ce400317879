"""The spine's statics (the paper's §4.1, docs/design.md §5), in two jobs:

- `inverse`: the force density method: given vertebra poses, the cable tensions that hold them and the rest
  lengths that give those tensions (`InverseStatics`: a QP of Eq. 9, solved with DAQP);
- `forward`: given rest lengths, the equilibrium poses (`ForwardStatics`: Newton's method).
"""

from .forward import ForwardStatics
from .inverse import (
    LOAD_MODELS,
    MIN_REST_FRACTION,
    EquilibriumMatrix,
    InverseStatics,
    RigidEquilibrium,
    StaticsQP,
    StaticsSolution,
    cable_stiffness,
)

__all__ = [
    "LOAD_MODELS",
    "MIN_REST_FRACTION",
    "EquilibriumMatrix",
    "ForwardStatics",
    "InverseStatics",
    "RigidEquilibrium",
    "StaticsQP",
    "StaticsSolution",
    "cable_stiffness",
]
