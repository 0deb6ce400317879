"""Spindles and gear ratios (docs/design.md): the coupling matrix G, built from a layout file.

Rotating spindle s by phi_s [rad] changes the rest lengths as
    L0 = L0_neutral - X G phi,
with X the smallest drum radius [m] and G (n_cables, n_spindles) the signed gear ratios. A winding
``{column: A, vertebra: k, ratio: r}`` names the routed vertical cable of column A between the
spindle's vertebra (its `vertebra`, the base by default) and vertebra k, above or below it; in the
segmented model it becomes the segments of that column, gap (j-1, j) changing by r_j - r_{j-1} (the
paper's Eq. 11, counted away from the spindle). A spindle mounted above the base winds cables that
start at its vertebra, and its `mass` (motor, gearhead, drums) rides on that vertebra. A winding
``{saddle: DA, gaps: all | [0, 2], ratio: r}`` names saddle cables, the same in both cable models.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import from_mapping, load_yaml, resolve_config, spec
from .errors import ConfigError
from .geometry import NODE_NAMES, SADDLES, CableSet, check_verticals, default_verticals, saddle_name, vertical_name
from .motor import Motor


@dataclass(frozen=True)
class Winding:
    """One drum of a spindle: the cable(s) it winds and the signed gear ratio."""

    ratio: float = spec("signed gear ratio (positive winds, i.e. shortens, for positive rotation)", lo=-100.0, hi=100.0)
    column: str | None = spec("vertical column (A-D) of a routed vertical cable", choices=NODE_NAMES, default=None)
    vertebra: int | None = spec(
        "the other end of that routed vertical cable (its first end is the spindle's vertebra; above or below it)",
        lo=0,
        hi=1000,
        default=None,
    )
    saddle: str | None = spec(
        "saddle pair (lower node + upper node)", choices=tuple(a + b for a, b in SADDLES), default=None
    )
    gaps: str | tuple[int, ...] | None = spec("gaps of the saddle: 'all' or a list of gap indices", default=None)

    def validate(self) -> None:
        if self.ratio == 0:
            raise ConfigError("a winding of ratio 0 winds nothing: give its signed gear ratio, or leave it out")
        if (self.column is None) == (self.saddle is None):
            raise ConfigError("a winding names either a column (with a vertebra) or a saddle (with gaps)")
        if self.column is not None and self.vertebra is None:
            raise ConfigError(f"winding of column {self.column} needs 'vertebra'")
        if self.saddle is not None and self.gaps is None:
            raise ConfigError(f"winding of saddle {self.saddle} needs 'gaps' ('all' or a list)")


@dataclass(frozen=True)
class Spindle:
    """A motor shaft with several drums."""

    name: str = spec("spindle name")
    travel: tuple[float, float] = spec("spindle angle range [rad]", lo=-100.0, hi=100.0)
    windings: tuple[Winding, ...] = spec("the drums of this spindle")
    vertebra: int = spec(
        "the vertebra the spindle is mounted on (0: the base); its column windings' cables start here",
        lo=0,
        hi=1000,
        default=0,
    )
    mass: float = spec(
        "mass of the spindle's motor, gearhead and drums [kg], added to its vertebra (nothing on the base)",
        lo=0.0,
        hi=100.0,
        default=0.0,
    )

    def validate(self) -> None:
        for w in self.windings:
            if w.column is not None and w.vertebra == self.vertebra:
                raise ConfigError(
                    f"spindle {self.name}: a winding of column {w.column} ends at vertebra {w.vertebra}, where the "
                    "spindle sits (a cable joins two vertebrae)"
                )
        if not self.travel[0] < self.travel[1]:
            raise ConfigError(f"spindle {self.name}: travel {list(self.travel)} needs low < high")
        if not self.travel[0] <= 0.0 <= self.travel[1]:
            raise ConfigError(f"spindle {self.name}: travel {list(self.travel)} must contain 0 (the neutral pose)")
        if not self.windings:
            raise ConfigError(f"spindle {self.name} winds no cable")


@dataclass(frozen=True)
class ActuationLayout:
    """A layout file: spindles, their drums and the motor."""

    name: str = spec("layout name")
    drum_radius: float = spec("smallest drum radius X [m]", lo=0.0, lo_open=True, hi=1.0)
    motor: Motor = spec("the spindles' drive (ultra_spine_env.motor)")
    spindles: tuple[Spindle, ...] = spec("the spindles, in action order")

    def validate(self) -> None:
        names = [s.name for s in self.spindles]
        if len(set(names)) != len(names):
            raise ConfigError(f"spindle names repeat: {names}")

    @property
    def spindle_names(self) -> tuple[str, ...]:
        """Spindle names, in action order."""
        return tuple(s.name for s in self.spindles)

    @property
    def travel(self) -> np.ndarray:
        """Spindle angle limits (n_spindles, 2) [rad]."""
        return np.array([s.travel for s in self.spindles], dtype=float)

    def _check_mounts(self, n_vertebrae: int) -> None:
        for sp in self.spindles:
            ends = [w.vertebra for w in sp.windings if w.column is not None]
            for v in (sp.vertebra, *ends):
                if not 0 <= v < n_vertebrae:
                    raise ConfigError(
                        f"spindle {sp.name}: vertebra {v} outside [0, {n_vertebrae - 1}]", key="spindles.vertebra"
                    )

    def verticals(self, n_vertebrae: int) -> tuple[tuple[str, int, int], ...]:
        """The routed vertical cables (column, lower, upper vertebra) of a spine driven by this layout: the cables
        its column windings name (from each spindle's vertebra), and for a column no winding names, the paper's
        cables from the base to every vertebra (passive)."""
        return tuple(self._verticals(n_vertebrae))

    def _verticals(self, n_vertebrae: int) -> dict[tuple[str, int, int], int]:
        """{(column, lower, upper vertebra): the vertebra of its spindle end} (`verticals`)."""
        self._check_mounts(n_vertebrae)
        wound: dict[tuple[str, int, int], int] = {}
        for sp in self.spindles:
            for w in sp.windings:
                if w.column is not None:
                    lo, hi = sorted((sp.vertebra, w.vertebra))
                    wound[w.column, lo, hi] = sp.vertebra
        for col in NODE_NAMES:
            if not any(c == col for c, _, _ in wound):
                wound.update({(col, 0, top): 0 for top in range(1, n_vertebrae)})
        return wound

    def cable_set(self, n_vertebrae: int, cable_model: str) -> CableSet:
        """The cables of a spine of `cable_model` driven by this layout (`verticals`; segmented: one per gap)."""
        if cable_model == "segmented":
            return CableSet("segmented")
        wound = self._verticals(n_vertebrae)
        verticals = tuple(wound)
        if set(verticals) == set(default_verticals(n_vertebrae)) and not any(wound.values()):
            return CableSet("routed")  # the paper's routing, wound from the base
        try:
            check_verticals(verticals, n_vertebrae)
        except ValueError as err:
            raise ConfigError(f"layout {self.name}: {err}", key="spindles.windings") from None
        return CableSet("routed", verticals, tuple(wound.values()))

    def mounted_mass(self, n_vertebrae: int) -> tuple[float, ...]:
        """The spindles' mass on each moving vertebra (n-1,) [kg], vertebra 1 first."""
        self._check_mounts(n_vertebrae)
        out = [0.0] * (n_vertebrae - 1)
        for sp in self.spindles:
            if sp.vertebra > 0:
                out[sp.vertebra - 1] += sp.mass
        return tuple(out)

    def coupling_matrix(self, cable_names: tuple[str, ...], n_vertebrae: int, cable_model: str) -> np.ndarray:
        """The signed gear ratios G (n_cables, n_spindles) for one spine and cable model."""
        self._check_mounts(n_vertebrae)
        index = {name: i for i, name in enumerate(cable_names)}
        G = np.zeros((len(cable_names), len(self.spindles)))
        for s, spindle in enumerate(self.spindles):
            m = spindle.vertebra
            columns: dict[str, dict[int, float]] = {}
            for w in spindle.windings:
                if w.saddle is not None:
                    gaps = range(n_vertebrae - 1) if w.gaps == "all" else w.gaps
                    if isinstance(gaps, str):
                        raise ConfigError(f"spindle {spindle.name}: gaps must be 'all' or a list, got {gaps!r}")
                    for gap in gaps:
                        if not 0 <= gap < n_vertebrae - 1:
                            raise ConfigError(
                                f"spindle {spindle.name}: saddle gap {gap} outside [0, {n_vertebrae - 2}]"
                            )
                        G[index[saddle_name(w.saddle, gap)], s] += w.ratio
                else:
                    columns.setdefault(w.column, {})[w.vertebra] = w.ratio
            for column, ratios in columns.items():
                if cable_model == "routed":
                    for k, r in ratios.items():
                        G[index[vertical_name(column, min(m, k), max(m, k))], s] += r
                    continue
                # Segmented: the gap next to the spindle changes by the nearest cable's ratio, each further gap
                # by the difference of consecutive ratios (Eq. 11), above the spindle and below it.
                for side in (1, -1):
                    ends = sorted((k for k in ratios if (k - m) * side > 0), key=lambda k: abs(k - m))
                    if not ends:
                        continue
                    expected = [m + side * d for d in range(1, len(ends) + 1)]
                    if ends != expected:
                        raise ConfigError(
                            f"spindle {spindle.name}: the segmented model needs column {column}'s windings for "
                            f"vertebrae {expected[0]}..{ends[-1]} without gaps (Eq. 11), got {sorted(ratios)}"
                        )
                    previous = 0.0
                    for k in ends:
                        lo, hi = min(k, k - side), max(k, k - side)
                        G[index[vertical_name(column, lo, hi)], s] += ratios[k] - previous
                        previous = ratios[k]
        return G


def load_layout(path_or_name: str | Path) -> ActuationLayout:
    """Load `configs/actuation/<name>.yaml` (or a path) into an `ActuationLayout`."""
    path = resolve_config(path_or_name, "actuation")
    return from_mapping(ActuationLayout, load_yaml(path), source=path)


class Actuation:
    """A layout bound to one spine: the coupling matrix, neutral rest lengths and the drive law.

    Attributes:
        G: nominal coupling matrix (n_cables, n_spindles), what a controller assumes.
        neutral_rest_lengths: rest lengths at phi = 0 [m] (the exact IK of the upright pose).
    """

    def __init__(
        self,
        layout: ActuationLayout,
        cable_names: tuple[str, ...],
        n_vertebrae: int,
        cable_model: str,
        neutral_rest_lengths: np.ndarray,
        min_rest_length: float = 0.005,
    ):
        self.layout = layout
        self.cable_names = cable_names
        self.G = layout.coupling_matrix(cable_names, n_vertebrae, cable_model)
        self.X = layout.drum_radius
        self.neutral_rest_lengths = np.asarray(neutral_rest_lengths, dtype=float).copy()
        self.travel = layout.travel
        self.n_spindles = len(layout.spindles)
        self._check_travel(min_rest_length)

    def _check_travel(self, min_rest_length: float) -> None:
        """Every corner of the travel box keeps every rest length >= `min_rest_length` [m]."""
        corners = np.array(np.meshgrid(*self.travel)).reshape(self.n_spindles, -1)
        rest = self.neutral_rest_lengths[:, None] - self.X * self.G @ corners
        worst = np.unravel_index(np.argmin(rest), rest.shape)
        if rest[worst] < min_rest_length:
            raise ConfigError(
                f"layout {self.layout.name}: spindle travel {self.travel.tolist()} [rad] drives cable "
                f"{self.cable_names[worst[0]]} to a rest length of {rest[worst]:.4g} m "
                f"(at least {min_rest_length} m expected); shorten the travel",
                key="spindles.travel",
            )

    def rest_lengths(self, phi: np.ndarray, G: np.ndarray | None = None) -> np.ndarray:
        """Rest lengths [m] at spindle angles `phi` [rad], through G (default: nominal)."""
        G = self.G if G is None else G
        return self.neutral_rest_lengths - self.X * (G @ phi)

    def step_rest_lengths(self, phi: np.ndarray, G: np.ndarray) -> np.ndarray:
        """`rest_lengths` for one spine (G (n_c, s), phi (s,)) or a batch (G (N, n_c, s), phi (N, s)), summed
        spindle by spindle so that a spine gets the same bits alone and in a batch (the envs' per-step path)."""
        acc = G[..., 0] * phi[..., None, 0]
        for s in range(1, G.shape[-1]):
            acc = acc + G[..., s] * phi[..., None, s]
        return self.neutral_rest_lengths - self.X * acc

    def fit_angles(self, rest_lengths: np.ndarray, clip: bool = True) -> np.ndarray:
        """Least-squares spindle angles [rad] whose nominal rest lengths best match `rest_lengths`,
        clipped to the travel (`clip=False`: as the fit gives them, to see how far past the travel a pose is)."""
        target = (self.neutral_rest_lengths - rest_lengths) / self.X
        phi, *_ = np.linalg.lstsq(self.G, target, rcond=None)
        return np.clip(phi, self.travel[:, 0], self.travel[:, 1]) if clip else phi
