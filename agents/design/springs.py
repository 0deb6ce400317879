"""Helical extension springs of music wire, by the standard formulas (Shigley's *Mechanical Engineering
Design*, ch. 10, and the Spring Manufacturers Institute's handbook; docs/design-study.md names the numbers).

A spring is its wire diameter d, its spring index C = D / d (D the mean coil diameter), its active coils N_a
and its initial tension (a share of the most that coiling gives it, the preferred range's top). From them:

- stiffness k = G d^4 / (8 D^3 N_a) [N/m] (G: music wire's shear modulus at that size);
- rated load F_max = tau_allow pi d^3 / (8 K_W D) [N], with the Wahl factor
  K_W = (4C - 1) / (4C - 4) + 0.615 / C and tau_allow = 45 % of the wire's tensile strength
  S_ut = A / d^m (ASTM A228: A = 2211 MPa mm^m, m = 0.145), the body's static allowance for extension springs;
- initial tension F_i = pi d^3 tau_i / (8 D) [N], tau_i up to the top of the preferred range
  33500 / exp(0.105 C) +- 1000 (4 - (C - 3) / 6.5) psi (below its low end a spring maker stress-relieves the
  coils hotter or coils them open: possible, less repeatable; `ExtensionSpring.initial_in_preferred_range`);
- free length L_0 = 2 (D - d) + (N_b + 1) d [m] (machine hooks, one inner diameter each; body coils
  N_b = N_a - G / E), and the length at the rated load L_0 + (F_max - F_i) / k [m].

A spring fits a `Tube` when its outer diameter D + d clears the tube's bore and its length at the rated load fits
the tube's share of each spring (Table 3's tube holds two). In the spine's cable law the spring is K = k with the
initial tension folded into the rest length (a spring with F_i pulls F_i + k x at extension x: k (x + F_i / k)),
which holds while the tension is at least F_i; below it the coils close and the cable is stiff: the study counts
a cable as working only between F_i and its rating.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

INCH = 0.0254  #: [m]
LBF = 4.4482216152605  #: [N]
PSI = LBF / INCH**2  #: [Pa]

#: ASTM A228 music wire's tensile strength S_ut = A / d^m (Shigley Table 10-4): A [MPa mm^m], m; valid range [mm].
MUSIC_WIRE_A_MPA = 2211.0
MUSIC_WIRE_M = 0.145
MUSIC_WIRE_RANGE_MM = (0.10, 6.5)
#: Shear and Young's moduli of music wire by wire size (Shigley Table 10-5): (largest d [in], G [Mpsi], E [Mpsi]).
MUSIC_WIRE_MODULI = ((0.032, 12.0, 29.5), (0.063, 11.85, 29.0), (0.125, 11.75, 28.5), (math.inf, 11.6, 28.0))
#: The body's allowable torsional stress of an extension spring, static, as a share of S_ut (Shigley Table 10-7:
#: 45-50 % for patented cold-drawn wire such as music wire; its low end, which reproduces Table 3's rating).
BODY_STRESS_SHARE = 0.45
#: The spring indexes Shigley recommends (4 <= C <= 12): below 4 the wire is hard to coil, above 12 it tangles.
INDEX_RANGE = (4.0, 12.0)


def _check(name: str, value: float, lo: float, hi: float, lo_open: bool = False) -> float:
    """`value` as a float, or a ValueError naming `name`, the value and the range."""
    v = float(value)
    if not math.isfinite(v) or (v <= lo if lo_open else v < lo) or v > hi:
        left = "(" if lo_open else "["
        raise ValueError(f"{name} = {value!r} is out of range, expected {left}{lo:g}, {hi:g}]")
    return v


def music_wire_moduli(d: float) -> tuple[float, float]:
    """(G, E) [Pa] of music wire of diameter `d` [m] (Shigley Table 10-5)."""
    d_in = d / INCH
    for largest, G, E in MUSIC_WIRE_MODULI:
        if d_in <= largest + 1e-9:
            return G * 1e6 * PSI, E * 1e6 * PSI
    raise AssertionError("unreachable")


def music_wire_strength(d: float) -> float:
    """Minimum tensile strength S_ut [Pa] of music wire of diameter `d` [m]: A / d^m (Shigley Table 10-4)."""
    d_mm = _check("wire diameter [mm]", d * 1e3, *MUSIC_WIRE_RANGE_MM)
    return MUSIC_WIRE_A_MPA / d_mm**MUSIC_WIRE_M * 1e6


def wahl_factor(C: float) -> float:
    """The Wahl factor of spring index `C`: (4C - 1) / (4C - 4) + 0.615 / C (the coil's curvature and direct
    shear on top of the torsion)."""
    return (4.0 * C - 1.0) / (4.0 * C - 4.0) + 0.615 / C


def initial_stress_range(C: float) -> tuple[float, float]:
    """The preferred range of the uncorrected initial torsional stress [Pa] of an extension spring of index `C`
    (Shigley Eq. 10-40): 33500 / exp(0.105 C) -+ 1000 (4 - (C - 3) / 6.5) psi."""
    mid = 33500.0 / math.exp(0.105 * C)
    half = 1000.0 * (4.0 - (C - 3.0) / 6.5)
    return (mid - half) * PSI, (mid + half) * PSI


@dataclass(frozen=True)
class Tube:
    """Where the springs live: a vertebra's passive tube (Table 3: bore 0.375 in, 5.5 in long, two springs).

    Attributes:
        inner_diameter: the bore [m].
        length: the tube's length [m].
        springs: springs along one tube (each gets length / springs).
        clearance: diametral clearance of a spring's outer diameter in the bore [m].
    """

    inner_diameter: float = 0.375 * INCH
    length: float = 5.5 * INCH
    springs: int = 2
    clearance: float = 0.02 * INCH

    def __post_init__(self) -> None:
        _check("tube inner diameter [m]", self.inner_diameter, 0.0, 1.0, lo_open=True)
        _check("tube length [m]", self.length, 0.0, 10.0, lo_open=True)
        _check("springs per tube", self.springs, 1, 100)
        _check("clearance [m]", self.clearance, 0.0, self.inner_diameter)

    @property
    def max_outer_diameter(self) -> float:
        """The largest spring outer diameter the bore takes [m]."""
        return self.inner_diameter - self.clearance

    @property
    def length_per_spring(self) -> float:
        """The length each spring may take at its rated load [m]."""
        return self.length / self.springs

    def to_dict(self) -> dict:
        """JSON-ready, in metres and inches."""
        return {
            "inner_diameter_m": self.inner_diameter,
            "inner_diameter_in": self.inner_diameter / INCH,
            "length_m": self.length,
            "length_in": self.length / INCH,
            "springs": self.springs,
            "clearance_m": self.clearance,
        }


#: Table 3's tube.
TABLE3_TUBE = Tube()


@dataclass(frozen=True)
class ExtensionSpring:
    """A helical extension spring of music wire with machine hooks (module docstring for the formulas).

    Attributes:
        wire_diameter: d [m].
        index: spring index C = D / d.
        active_coils: N_a.
        initial: the initial tension as a share of the preferred range's top (0: none, open coils).
    """

    wire_diameter: float
    index: float
    active_coils: float
    initial: float = 0.0

    def __post_init__(self) -> None:
        music_wire_strength(self.wire_diameter)  # the wire's range
        _check("spring index", self.index, 2.0, 30.0)
        _check("active coils", self.active_coils, 1.0, 1000.0)
        _check("initial tension's share of its range's top", self.initial, 0.0, 1.0)

    @property
    def mean_diameter(self) -> float:
        """D = C d [m]."""
        return self.index * self.wire_diameter

    @property
    def outer_diameter(self) -> float:
        """D + d [m]."""
        return self.mean_diameter + self.wire_diameter

    @property
    def stiffness(self) -> float:
        """k = G d^4 / (8 D^3 N_a) [N/m]."""
        d, D = self.wire_diameter, self.mean_diameter
        return music_wire_moduli(d)[0] * d**4 / (8.0 * D**3 * self.active_coils)

    @property
    def allowable_stress(self) -> float:
        """The body's allowable shear stress [Pa]: BODY_STRESS_SHARE of S_ut."""
        return BODY_STRESS_SHARE * music_wire_strength(self.wire_diameter)

    @property
    def rated_load(self) -> float:
        """F_max = tau_allow pi d^3 / (8 K_W D) [N]: the load at which the body's Wahl-corrected shear stress
        reaches its allowance."""
        d, D = self.wire_diameter, self.mean_diameter
        return self.allowable_stress * math.pi * d**3 / (8.0 * wahl_factor(self.index) * D)

    @property
    def initial_tension(self) -> float:
        """F_i = pi d^3 tau_i / (8 D) [N], tau_i = `initial` times the top of the preferred range
        (`initial_stress_range`)."""
        d, D = self.wire_diameter, self.mean_diameter
        return math.pi * d**3 * self.initial * max(initial_stress_range(self.index)[1], 0.0) / (8.0 * D)

    @property
    def initial_in_preferred_range(self) -> bool:
        """Whether the initial stress lies in the preferred range (else it takes open coiling or a hotter
        stress relief)."""
        lo, hi = initial_stress_range(self.index)
        return self.initial * hi >= lo - 1e-9

    @property
    def body_coils(self) -> float:
        """N_b = N_a - G / E (Shigley Eq. 10-39: the hooks add active length)."""
        G, E = music_wire_moduli(self.wire_diameter)
        return self.active_coils - G / E

    @property
    def free_length(self) -> float:
        """L_0 = 2 (D - d) + (N_b + 1) d [m]: the body and two machine hooks (Shigley Eq. 10-38)."""
        d = self.wire_diameter
        return 2.0 * (self.mean_diameter - d) + (self.body_coils + 1.0) * d

    @property
    def rated_length(self) -> float:
        """The length at the rated load [m]: L_0 + (F_max - F_i) / k."""
        return self.free_length + max(self.rated_load - self.initial_tension, 0.0) / self.stiffness

    @property
    def mass(self) -> float:
        """The wire's mass [kg] (7850 kg/m^3), body coils and hooks: pi^2 d^2 D (N_b + 2) / 4 * rho."""
        return 7850.0 * math.pi**2 * self.wire_diameter**2 * self.mean_diameter * (self.body_coils + 2.0) / 4.0

    def misfits(self, tube: Tube) -> dict[str, float]:
        """How far the spring is from fitting `tube` and the recommended index range, by constraint (0 or less:
        met): outer diameter over the bore [m], length at the rated load over the tube's share [m], index
        outside INDEX_RANGE, initial tension over the rated load [N]."""
        return {
            "outer_diameter_m": self.outer_diameter - tube.max_outer_diameter,
            "rated_length_m": self.rated_length - tube.length_per_spring,
            "index": max(INDEX_RANGE[0] - self.index, self.index - INDEX_RANGE[1]),
            "initial_tension_N": self.initial_tension - self.rated_load,
        }

    def fits(self, tube: Tube) -> bool:
        """Whether every constraint of `misfits` is met."""
        return all(v <= 0.0 for v in self.misfits(tube).values())

    def to_dict(self) -> dict:
        """The spring's dimensions and properties, SI and inches/lbf."""
        return {
            "kind": "music_wire_extension",
            "wire_diameter_m": self.wire_diameter,
            "wire_diameter_in": self.wire_diameter / INCH,
            "index": self.index,
            "outer_diameter_in": self.outer_diameter / INCH,
            "active_coils": self.active_coils,
            "initial": self.initial,
            "stiffness_N_per_m": self.stiffness,
            "stiffness_lbf_per_in": self.stiffness * INCH / LBF,
            "rated_load_N": self.rated_load,
            "rated_load_lbf": self.rated_load / LBF,
            "initial_tension_N": self.initial_tension,
            "initial_in_preferred_range": self.initial_in_preferred_range,
            "free_length_in": self.free_length / INCH,
            "rated_length_in": self.rated_length / INCH,
            "mass_kg": self.mass,
        }

    def describe(self) -> str:
        """One line: wire, outer diameter, coils, k, rating, initial tension."""
        return (
            f"music wire {self.wire_diameter / INCH:.3f} in, OD {self.outer_diameter / INCH:.3f} in, "
            f"{self.active_coils:g} coils: k = {self.stiffness:.0f} N/m, rated {self.rated_load:.1f} N, "
            f"initial tension {self.initial_tension:.1f} N, {self.rated_length / INCH:.2f} in at its rating"
        )


@dataclass(frozen=True)
class StatedSpring:
    """A spring known by its catalogue numbers rather than its wire: stiffness [N/m], rated load [N] and initial
    tension [N] (the paper's Table 3 spring, whose wire the paper does not give)."""

    stiffness: float
    rated_load: float
    initial_tension: float = 0.0
    name: str = "stated"

    def misfits(self, tube: Tube) -> dict[str, float]:
        """Only the rating against the initial tension: a stated spring's size is its catalogue's business."""
        return {"initial_tension_N": self.initial_tension - self.rated_load}

    def fits(self, tube: Tube) -> bool:
        """Whether `misfits` are met."""
        return all(v <= 0.0 for v in self.misfits(tube).values())

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {
            "kind": "stated",
            "name": self.name,
            "stiffness_N_per_m": self.stiffness,
            "rated_load_N": self.rated_load,
            "initial_tension_N": self.initial_tension,
        }

    def describe(self) -> str:
        """One line."""
        return (
            f"{self.name}: k = {self.stiffness:.0f} N/m, rated {self.rated_load:.1f} N, "
            f"initial tension {self.initial_tension:.1f} N"
        )


Spring = ExtensionSpring | StatedSpring

#: Table 3's spring as the paper states it (0.25 in OD, 2.64 in extended; 6.96 lbf/in, 7.03 lbf) with the model's
#: numbers (paper.yaml: K = 1220 N/m, the §4.1 value; 31.3 N); no initial tension (the model has none).
TABLE3_SPRING = StatedSpring(stiffness=1220.0, rated_load=31.3, initial_tension=0.0, name="table3")
#: Table 3's dimensions.
TABLE3_OUTER_DIAMETER = 0.25 * INCH
TABLE3_EXTENDED_LENGTH = 2.64 * INCH
TABLE3_STIFFNESS = 6.96 * LBF / INCH
TABLE3_RATED_LOAD = 7.03 * LBF

#: Springs a design file may name instead of giving their numbers.
NAMED_SPRINGS = {"table3": TABLE3_SPRING}


def spring_for(wire_diameter: float, outer_diameter: float, stiffness: float, initial: float = 0.0) -> ExtensionSpring:
    """The spring of a wire diameter [m] and outer diameter [m] with the active coils that give `stiffness` [N/m]
    (k = G d^4 / (8 D^3 N_a) solved for N_a)."""
    d = wire_diameter
    D = outer_diameter - d
    coils = music_wire_moduli(d)[0] * d**4 / (8.0 * D**3 * stiffness)
    return ExtensionSpring(d, D / d, coils, initial)


def spring_in_tube(
    wire_diameter: float, index_share: float, coils_share: float, initial: float, tube: Tube = TABLE3_TUBE
) -> ExtensionSpring:
    """The spring of a wire diameter [m] whose index and active coils are shares of what `tube` leaves room for:
    the index from 4 up to the largest that clears the bore (at most 12), the coils from 3 up to the most whose
    length at the rated load fits the tube's share (the length is linear in N_a: L_0 + (F_max - F_i) 8 D^3 N_a /
    (G d^4)). Where the tube leaves no room (a wire too thick for the bore, or too long at 3 coils) the spring
    takes the smallest index or coils, and `misfits` says by how much it does not fit."""
    d = wire_diameter
    lo_C, hi_C = INDEX_RANGE
    top_C = min(hi_C, tube.max_outer_diameter / d - 1.0)
    C = lo_C + max(0.0, min(1.0, index_share)) * max(0.0, top_C - lo_C)
    first = ExtensionSpring(d, C, 1.0, initial)  # the per-coil terms do not depend on N_a but through k
    D = first.mean_diameter
    G, E = music_wire_moduli(d)
    fixed = 2.0 * (D - d) + (1.0 - G / E) * d  # L_0 at N_a = 0
    per_coil = d + max(first.rated_load - first.initial_tension, 0.0) * 8.0 * D**3 / (G * d**4)
    top_N = (tube.length_per_spring - fixed) / per_coil
    N = 3.0 + max(0.0, min(1.0, coils_share)) * max(0.0, top_N - 3.0)
    return ExtensionSpring(d, C, N, initial)


def tube_shares(spring: ExtensionSpring, tube: Tube = TABLE3_TUBE) -> tuple[float, float]:
    """(index share, coils share) of `spring` in `tube`: the inverse of `spring_in_tube`."""
    d = spring.wire_diameter
    lo_C, hi_C = INDEX_RANGE
    top_C = min(hi_C, tube.max_outer_diameter / d - 1.0)
    index_share = (spring.index - lo_C) / (top_C - lo_C) if top_C > lo_C else 0.0
    widest = spring_in_tube(d, index_share, 1.0, spring.initial, tube)
    coils_share = (spring.active_coils - 3.0) / (widest.active_coils - 3.0) if widest.active_coils > 3.0 else 0.0
    return index_share, coils_share
