"""The recorded log of a robot: time, spindle angles and the vertebrae's poses, as a motion-capture system and
the spindles' encoders give them (docs/lab.md).

A log is a plain table (CSV, one row per sample, a header row of column names; lines starting with ``#`` are
comments). Columns, units in the names' meaning:

| column | unit | what |
|---|---|---|
| `time` | s | sample time, strictly increasing (any start) |
| `spindle_<name>` | rad | each spindle's angle, by the layout's spindle names (`spindle_column_A`, ...) |
| `command_<name>` | rad/s | optional: each spindle's commanded speed (what determines the actuation delay) |
| `v<k>_x`, `v<k>_y`, `v<k>_z` | m | vertebra k's centroid, base vertebra's frame (origin its centroid, z up) |
| `v<k>_qw`, `v<k>_qx`, `v<k>_qy`, `v<k>_qz` | - | vertebra k's orientation as a unit quaternion (w x y z), same frame |

for the moving vertebrae k = 1..4 (all of them, or the top one alone: a log of the tip determines less, see
`fit`). A first comment line ``# robot: spine=paper cable_model=routed layout=columns`` names the robot; when
present it must match the design the log is identified for.

`read_table` checks what it reads and raises `LogError` naming the problem: a missing column, NaN samples
(the rows and columns), a time that does not increase, a pose that cannot be in metres in the base frame (more
than `MAX_DISTANCE` from the base), a quaternion that is not a unit one, spindle angles far outside the travel
(degrees?), a log too short to hold anything.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ultra_spine_env.errors import UltraSpineError
from ultra_spine_env.rotations import quat_to_mat

#: [m] no vertebra of this spine is farther than this from the base (a log in mm or in another frame is).
MAX_DISTANCE = 1.0
#: Largest |norm - 1| of a recorded quaternion.
QUAT_TOLERANCE = 0.01


class LogError(UltraSpineError, ValueError):
    """A recorded log cannot be identified as it is: the message names the column, rows or values at fault."""


@dataclass(frozen=True)
class MocapNoise:
    """A motion-capture system's noise: independent Gaussian per sample, `position` [m] per axis on each
    centroid and `rotation` [rad] per axis of a small rotation on each orientation, at `rate` [Hz]."""

    position: float = 0.5e-3
    rotation: float = 2e-3
    rate: float = 100.0

    def apply(self, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """`poses` (T, n, 7: centroid [m], quaternion w x y z) with this noise added (a new array)."""
        out = np.array(poses, dtype=float)
        T, n = out.shape[:2]
        out[..., :3] += rng.normal(0.0, self.position, (T, n, 3))
        half = 0.5 * rng.normal(0.0, self.rotation, (T, n, 3))  # a small rotation's quaternion (1, r/2), left-applied
        dq = np.concatenate([np.ones((T, n, 1)), half], axis=-1)
        dq /= np.linalg.norm(dq, axis=-1, keepdims=True)
        out[..., 3:] = _quat_mul(dq, out[..., 3:])
        out[..., 3:] *= np.where(out[..., 3:4] < 0, -1.0, 1.0)
        return out


#: The project's lab preset: a realistic motion-capture system (0.5 mm and 2 mrad std per vertebra pose, 100 Hz).
LAB_MOCAP = MocapNoise(0.5e-3, 2e-3, 100.0)
#: No noise (a simulator's exact poses).
NO_NOISE = MocapNoise(0.0, 0.0, 0.0)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


@dataclass
class MocapLog:
    """A recorded log (module docstring), as arrays.

    Attributes:
        time: (T,) [s], strictly increasing.
        phi: spindle angles (T, n_spindles) [rad].
        vertebrae: the measured moving vertebrae, 1-based (e.g. (1, 2, 3, 4), or (4,) for the tip alone).
        poses: (T, len(vertebrae), 7): centroid [m] and unit quaternion (w x y z), base frame.
        commands: commanded spindle speeds (T, n_spindles) [rad/s] (the command given at each sample, held until
            the next), or None.
        spindles: the spindles' names, in column order.
        robot: the robot named in the log ({"spine", "cable_model", "layout"}), or {}.
        source: where the log comes from (a path, a dataset id, a simulation).
    """

    time: np.ndarray
    phi: np.ndarray
    vertebrae: tuple[int, ...]
    poses: np.ndarray
    commands: np.ndarray | None = None
    spindles: tuple[str, ...] = ()
    robot: dict[str, str] = field(default_factory=dict)
    source: str = ""

    @property
    def duration(self) -> float:
        """The log's length [s]."""
        return float(self.time[-1] - self.time[0]) if len(self.time) > 1 else 0.0

    @property
    def rate(self) -> float:
        """Samples per second (median) [Hz]."""
        return float(1.0 / np.median(np.diff(self.time))) if len(self.time) > 1 else 0.0

    def rotations(self) -> np.ndarray:
        """The measured orientations as rotation matrices (T, n, 3, 3)."""
        q = self.poses[..., 3:]
        return quat_to_mat(q.reshape(-1, 4)).reshape(*q.shape[:-1], 3, 3)

    def check(self, n_vertebrae: int | None = None, travel: np.ndarray | None = None) -> None:
        """Raise LogError unless the arrays are consistent and physical (module docstring)."""
        where = f"log {self.source}: " if self.source else ""
        T = len(self.time)
        if T < 2:
            raise LogError(f"{where}{T} sample(s): a log too short to identify anything")
        if self.phi.shape[0] != T or self.poses.shape[0] != T:
            raise LogError(
                f"{where}time, spindle angles and poses have {T}, {self.phi.shape[0]}, {self.poses.shape[0]} rows"
            )
        _finite(where, "time", self.time[:, None], ["time"])
        _finite(where, "spindle angle", self.phi, [f"spindle_{s}" for s in self.spindles] or None)
        names = [f"v{v}_{c}" for v in self.vertebrae for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
        _finite(where, "pose", self.poses.reshape(T, -1), names)
        if self.commands is not None:
            _finite(where, "command", self.commands, [f"command_{s}" for s in self.spindles] or None)
        dt = np.diff(self.time)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise LogError(
                f"{where}time does not increase at row {k + 1} ({self.time[k]!r} s then {self.time[k + 1]!r} s)"
            )
        if n_vertebrae is not None:
            bad = [v for v in self.vertebrae if not 1 <= v < n_vertebrae]
            if bad:
                raise LogError(f"{where}vertebrae {bad}: this spine's moving vertebrae are 1..{n_vertebrae - 1}")
        dist = np.linalg.norm(self.poses[..., :3], axis=-1)
        if np.any(dist > MAX_DISTANCE):
            t, j = np.unravel_index(np.argmax(dist), dist.shape)
            raise LogError(
                f"{where}vertebra {self.vertebrae[j]} is {dist[t, j]:.4g} m from the base at row {t + 1} (time "
                f"{self.time[t]:.6g} s): positions must be in metres, in the base vertebra's frame (a spine of this "
                f"size stays within {MAX_DISTANCE} m)"
            )
        norm = np.linalg.norm(self.poses[..., 3:], axis=-1)
        if np.any(np.abs(norm - 1.0) > QUAT_TOLERANCE):
            t, j = np.unravel_index(np.argmax(np.abs(norm - 1.0)), norm.shape)
            raise LogError(
                f"{where}vertebra {self.vertebrae[j]}'s quaternion at row {t + 1} has norm {norm[t, j]:.4g}: expected "
                "a unit quaternion (w x y z)"
            )
        if travel is not None:
            lo, hi = travel[:, 0], travel[:, 1]
            span = hi - lo
            out = (self.phi < lo - 0.5 * span) | (self.phi > hi + 0.5 * span)
            if np.any(out):
                t, s = np.argwhere(out)[0]
                name = self.spindles[s] if self.spindles else str(s)
                raise LogError(
                    f"{where}spindle {name} is at {self.phi[t, s]:.4g} at row {t + 1}, far outside its travel "
                    f"[{lo[s]:.3g}, {hi[s]:.3g}] rad: spindle angles must be in radians"
                )


def _finite(where: str, what: str, values: np.ndarray, names: list[str] | None) -> None:
    bad = ~np.isfinite(values)
    if np.any(bad):
        rows = np.flatnonzero(bad.any(axis=1))
        cols = np.flatnonzero(bad.any(axis=0))
        colnames = [names[c] for c in cols] if names else [str(c) for c in cols]
        shown = ", ".join(str(r + 1) for r in rows[:8]) + (", ..." if len(rows) > 8 else "")
        raise LogError(
            f"{where}{len(rows)} row(s) with NaN or infinite {what} samples (rows {shown}; columns "
            f"{', '.join(colnames[:8])}{', ...' if len(colnames) > 8 else ''}): remove those rows (a dropout of the "
            "motion capture) or fill them"
        )


def pose_columns(vertebra: int) -> list[str]:
    """The seven column names of vertebra k's pose."""
    return [f"v{vertebra}_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]


def robot_comment(robot: dict[str, Any]) -> str:
    """The log's first comment line naming the robot."""
    return f"# robot: spine={robot['spine']} cable_model={robot['cable_model']} layout={robot['layout']}"


def write_table(log: MocapLog, path: str | Path | io.TextIOBase, digits: int = 9, decimals: int | None = None) -> None:
    """Write `log` as a table (module docstring), each value to `digits` significant digits (or, with `decimals`,
    to that many decimal places: 6 keeps a micrometre and a microradian); to `path` whole or not at all."""
    header = ["time", *(f"spindle_{s}" for s in log.spindles)]
    if log.commands is not None:
        header += [f"command_{s}" for s in log.spindles]
    for v in log.vertebrae:
        header += pose_columns(v)
    buf = io.StringIO()
    if log.robot:
        buf.write(robot_comment(log.robot) + "\n")
    buf.write(
        "# time [s]; spindle_* [rad]; command_* [rad/s]; v<k>_x,y,z [m] and v<k>_qw,qx,qy,qz: vertebra k's pose "
        "in the base vertebra's frame\n"
    )
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    fmt = f"{{:.{digits}g}}" if decimals is None else f"{{:.{decimals}f}}"
    for t in range(len(log.time)):
        row = [log.time[t], *log.phi[t]]
        if log.commands is not None:
            row += list(log.commands[t])
        row += list(log.poses[t].ravel())
        w.writerow([fmt.format(float(x)) for x in row])
    text = buf.getvalue()
    if isinstance(path, io.TextIOBase):
        path.write(text)
        return
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def read_table(
    path: str | Path, spindles: tuple[str, ...], n_vertebrae: int, travel: np.ndarray | None = None
) -> MocapLog:
    """Read and check a log table (module docstring) of a robot with spindles `spindles` (the layout's names) and
    `n_vertebrae` vertebrae.

    Raises:
        LogError: no such file, a missing column (naming it), an unparsable value (its row and column), or what
            `MocapLog.check` finds.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log {path}: no such file")
    robot: dict[str, str] = {}
    lines = []
    with path.open(newline="") as f:
        for k, line in enumerate(f):
            if line.startswith("#"):
                if k == 0 and line.startswith("# robot:"):
                    for item in line[len("# robot:") :].split():
                        if "=" in item:
                            key, value = item.split("=", 1)
                            robot[key] = value
                continue
            if line.strip():
                lines.append(line)
    if not lines:
        raise LogError(f"log {path}: no header row and no samples")
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader)]
    rows = list(reader)
    index = {h: i for i, h in enumerate(header)}
    if len(index) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise LogError(f"log {path}: columns {dup} appear twice")
    need = ["time", *(f"spindle_{s}" for s in spindles)]
    missing = [c for c in need if c not in index]
    if missing:
        raise LogError(
            f"log {path}: missing column(s) {', '.join(missing)} (a log has time [s] and spindle_<name> [rad] for "
            f"the spindles {', '.join(spindles)}; found {', '.join(header)})"
        )
    vertebrae = tuple(k for k in range(1, n_vertebrae) if any(c in index for c in pose_columns(k)))
    if not vertebrae:
        raise LogError(
            f"log {path}: no vertebra pose columns (v<k>_x, v<k>_y, v<k>_z, v<k>_qw, v<k>_qx, v<k>_qy, v<k>_qz for "
            f"k in 1..{n_vertebrae - 1})"
        )
    for k in vertebrae:
        missing = [c for c in pose_columns(k) if c not in index]
        if missing:
            raise LogError(f"log {path}: vertebra {k}'s pose lacks column(s) {', '.join(missing)}")
    commands = [f"command_{s}" for s in spindles]
    has_commands = any(c in index for c in commands)
    if has_commands and not all(c in index for c in commands):
        raise LogError(f"log {path}: missing column(s) {', '.join(c for c in commands if c not in index)}")
    cols = need + (commands if has_commands else []) + [c for k in vertebrae for c in pose_columns(k)]
    data = np.empty((len(rows), len(cols)))
    for r, row in enumerate(rows):
        if len(row) != len(header):
            raise LogError(f"log {path}: row {r + 1} has {len(row)} values, the header {len(header)}")
        for j, c in enumerate(cols):
            text = row[index[c]].strip()
            try:
                data[r, j] = float(text) if text else math.nan
            except ValueError:
                raise LogError(f"log {path}: row {r + 1}, column {c}: {text!r} is not a number") from None
    n_s = len(spindles)
    off = 1 + n_s
    log = MocapLog(
        time=data[:, 0],
        phi=data[:, 1:off],
        vertebrae=vertebrae,
        poses=data[:, off + (n_s if has_commands else 0) :].reshape(len(rows), len(vertebrae), 7),
        commands=data[:, off : off + n_s] if has_commands else None,
        spindles=tuple(spindles),
        robot=robot,
        source=str(path),
    )
    log.check(n_vertebrae, travel)
    return log


def check_robot(log: MocapLog, identity: dict[str, Any]) -> None:
    """Raise LogError if the log names a robot (its `# robot:` line) other than `identity` (`robot_identity`)."""
    for key in ("spine", "cable_model", "layout"):
        if key in log.robot and str(log.robot[key]) != str(identity[key]):
            raise LogError(
                f"log {log.source} was recorded on {key} {log.robot[key]!r}, this env has {key} {identity[key]!r}: "
                f"identify it with the env of its robot ({robot_comment(identity)[2:]} here)"
            )
