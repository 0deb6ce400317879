"""The observation's layout as data: named entries, in order, with their sizes and units.

The env publishes one `ObservationStructure` (`env.observation_structure`); baselines, wrappers and
the docs read the slices from it by name, never from a copy of the layout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Carry:
    """State an observation entry carries over from one step to the next (a history, an integral), both pure:
    `start(q)` its value after a reset, `advance(q, before)` its value after a step from its value before it
    (arrays over the step's spines). The step keeps the values in its memory (`core.EpisodeState.memory`),
    hands the one before a step to `advance`, and stores the new one after the step (`core.SpineStep`)."""

    start: Callable[[Any], Any]
    advance: Callable[[Any, Any], Any]


@dataclass(frozen=True)
class Entry:
    """One named part of the observation vector, and how a step writes it.

    Attributes:
        name, size, unit, doc: the layout.
        value: its value at a step, (n, size), from the step's `StepQuantities` (`ultra_spine_env.quantities`);
            with `span` k > 1, the values of this entry and the k - 1 after it, end to end (written at once), and
            those have no value of their own. Reading a value never changes state.
        per_episode: constant along an episode: written at the reset only.
        carry: the state this entry carries from step to step (`Carry`), whose value after the step its `value`
            reads as `q.carried[name]`.
    """

    name: str
    size: int
    unit: str
    doc: str
    value: Callable[[Any], Any] | None = field(default=None, compare=False, repr=False)
    per_episode: bool = field(default=False, compare=False)
    span: int = field(default=1, compare=False)
    carry: Carry | None = field(default=None, compare=False, repr=False)


class ObservationStructure:
    """Named entries laid end to end in a flat vector.

    Example:
        >>> s = env.unwrapped.observation_structure
        >>> obs[s["spindle_angles"]]  # the spindle angles [rad]
    """

    def __init__(self, entries: list[Entry]):
        names = [e.name for e in entries]
        if len(set(names)) != len(names):
            raise ValueError(f"observation entry names repeat: {names}")
        self.entries = tuple(entries)
        self.slices: dict[str, slice] = {}
        k = 0
        for e in entries:
            self.slices[e.name] = slice(k, k + e.size)
            k += e.size
        self.size = k

    def __getitem__(self, name: str) -> slice:
        try:
            return self.slices[name]
        except KeyError:
            raise KeyError(f"no observation entry {name!r}; entries are {list(self.slices)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.slices

    def __len__(self) -> int:
        """The observation's length (floats)."""
        return self.size

    def __repr__(self) -> str:
        """One line per entry: its slice, name, unit and content (the start of `Entry.doc`)."""
        width = max((len(e.name) for e in self.entries), default=0)
        units = max((len(e.unit) for e in self.entries), default=0) + 2
        lines = [f"ObservationStructure({self.size} floats, {len(self.entries)} entries):"]
        for e in self.entries:
            s = self.slices[e.name]
            doc = e.doc if len(e.doc) <= 60 else e.doc[:57] + "..."
            where = f"[{s.start}:{s.stop}]"
            lines.append(f"  {where:<9} {e.name:<{width}}  {f'[{e.unit}]':<{units}}  {doc}")
        return "\n".join(lines)

    def sizes(self) -> dict[str, int]:
        """{name: size}, in order (Gymnasium's `observation_structure` convention)."""
        return {e.name: e.size for e in self.entries}

    def markdown(self) -> str:
        """The layout as a Markdown table (slice, name, unit, content)."""
        lines = ["| slice | entry | unit | content |", "|---|---|---|---|"]
        for e in self.entries:
            s = self.slices[e.name]
            lines.append(f"| [{s.start}:{s.stop}] | `{e.name}` | {e.unit} | {e.doc} |")
        return "\n".join(lines)
