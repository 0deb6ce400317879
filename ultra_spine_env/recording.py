"""Rerun recordings of ULTRA Spine rollouts: the drawing of the spine and a Gymnasium wrapper.

`RecordRerun` wraps any env whose unwrapped env is an `UltraSpineEnv` and writes its rollouts to a
`.rrd` file (open it with `rerun FILE.rrd`). It reads the env's state after each `reset` and `step`:
it sits around the env, never inside `UltraSpineEnv.step`. `SpineDrawing` does the drawing into a
`rerun.RecordingStream` and can be used on its own.

## Timelines
- `step`: env steps since the recording started. An episode's reset state is logged at its first
  step, each `env.step` one step later; so a T-step episode has T + 1 rows. Episodes that share a
  file follow each other on this timeline.
- `sim_time`: simulated time since the recording started [s] (the control period per step).
- `episode`: index of the env's episode (counting every reset of the wrapper, recorded or not).

## Entity paths
| path | archetype | content |
|---|---|---|
| `world` | ViewCoordinates | right-handed, z up, metres |
| `world/spine/vertebra_<i>` | Transform3D | pose of vertebra i (centroid, rotation); the base's is static |
| `world/spine/vertebra_<i>/rods` | LineStrips3D | the four rods, centroid to nodes (static, vertebra frame) |
| `world/spine/vertebra_<i>/nodes` | Points3D | nodes A, B, C, D (static, vertebra frame) |
| `world/spine/cables` | LineStrips3D | one strip per cable along its path, coloured by its tension |
| `world/target/vertebra_<i>` | Transform3D | the target pose, a pale blue ghost (at resets; tracking: every step) |
| `world/target/vertebra_<i>/rods`, `.../nodes` | LineStrips3D, Points3D | the ghost's rods and nodes |
| `plots/tip_error/orientation` | Scalars | tip orientation error [rad] |
| `plots/tip_error/position` | Scalars | tip position error [m] |
| `plots/spindle_angles` | Scalars (4 series) | spindle angles [rad], layout order |
| `plots/actions` | Scalars (4 series) | spindle commands a in [-1, 1] (speed a or a^3 x max_speed) |
| `plots/motor_torques` | Scalars (4 series) | spindle motor torques [N m] |
| `plots/cable_tensions` | Scalars (one series per cable) | cable tensions [N], tendon order |
| `plots/reward_terms` | Scalars | each `reward_<term>` and their sum `reward` |
| `events` | TextLog | episode starts (seed, target) and ends (outcome) |
| `description` | TextDocument | this table, the colour scale, the run's metadata |

Cable colours go from blue (0 N) through green and yellow to red (`tension_scale` [N] and above);
slack cables (exactly 0 N) are grey and thinner.

## Interruptions
The recording is flushed to disk every `flush_every` steps and at the end of every episode, so a
process killed mid-episode (even by SIGKILL) leaves a file readable up to the last flushed step:
the viewer opens it and `rerun.chunk.RrdReader(path).stream()` reads it (`rerun rrd verify` reports
the missing footer, which only a closed recording has). If the kill landed in the middle of a
write, the file ends in a partial message; `recover_recording` cuts it off and writes a complete,
verifiable copy.
"""

from __future__ import annotations

import math
import struct
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from .env import UltraSpineEnv
from .geometry import NODE_NAMES, vertebra_nodes

APPLICATION_ID = "ultra_spine"
WORLD = "world"
SPINE = "world/spine"
CABLES = "world/spine/cables"
TARGET = "world/target"
TIP_ORIENTATION = "plots/tip_error/orientation"
TIP_POSITION = "plots/tip_error/position"
SPINDLE_ANGLES = "plots/spindle_angles"
ACTIONS = "plots/actions"
MOTOR_TORQUES = "plots/motor_torques"
CABLE_TENSIONS = "plots/cable_tensions"
REWARD = "plots/reward_terms"
EVENTS = "events"
DESCRIPTION = "description"

#: Default top of the tension colour scale [N] (the neutral spine's largest tension is ~85 N).
TENSION_SCALE = 100.0
_RAMP = np.array([[60, 120, 255], [40, 200, 120], [250, 220, 40], [235, 50, 35]], dtype=float)
_SLACK = np.array([140, 140, 140, 255], dtype=np.uint8)
_SPINE_COLORS = {"base": (190, 110, 40, 255), "moving": (245, 175, 70, 255), "ghost": (190, 200, 255, 110)}
_ROD_RADIUS = {"spine": 0.004, "ghost": 0.002}  # [m] drawn rod radius
_NODE_RADIUS = {"spine": 0.007, "ghost": 0.004}  # [m]
_CABLE_RADIUS = 0.0018  # [m] taut; slack cables are drawn at half this
#: Arrow type of a batch of 3D line strips (rerun's LineStrip3D component: a list of float32 xyz points);
#: building the batch directly is ~30x faster than from a list of arrays (a test checks rerun reads it).
_STRIP_TYPE = pa.list_(pa.field("item", pa.list_(pa.field("item", pa.float32(), nullable=False), 3), nullable=False))


def vertebra_path(i: int, root: str = SPINE) -> str:
    """Entity path of vertebra `i` under `root` (`SPINE` or `TARGET`)."""
    return f"{root}/vertebra_{i}"


def tension_colors(tensions: np.ndarray, scale: float = TENSION_SCALE) -> np.ndarray:
    """RGBA colours (n, 4) uint8 for tensions (n,) [N]: blue at 0 N to red at `scale` [N]; slack grey."""
    t = np.asarray(tensions, dtype=float)
    x = np.clip(np.nan_to_num(t, nan=0.0) / scale, 0.0, 1.0) * (len(_RAMP) - 1)
    lo = np.minimum(np.floor(x).astype(int), len(_RAMP) - 2)
    f = (x - lo)[:, None]
    rgb = _RAMP[lo] * (1.0 - f) + _RAMP[lo + 1] * f
    out = np.empty((t.size, 4), dtype=np.uint8)
    out[:, :3] = np.round(rgb).astype(np.uint8)
    out[:, 3] = 255
    out[~(t > 0.0)] = _SLACK
    return out


def spine_blueprint() -> rrb.Blueprint:
    """The viewer layout: the 3D spine beside the time series (tip errors, spindles, torques, ...)."""

    def series(name: str, origin: str, legend: bool = True) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=origin, plot_legend=rrb.PlotLegend(visible=legend))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                name="Spine",
                origin=f"/{WORLD}",
                eye_controls=rrb.EyeControls3D(
                    position=(0.42, -0.42, 0.32), look_target=(0.0, 0.0, 0.15), eye_up=(0.0, 0.0, 1.0)
                ),
            ),
            rrb.Vertical(
                rrb.Horizontal(
                    series("Tip orientation error [rad]", f"/{TIP_ORIENTATION}", legend=False),
                    series("Tip position error [m]", f"/{TIP_POSITION}", legend=False),
                ),
                rrb.Horizontal(
                    series("Spindle angles [rad]", f"/{SPINDLE_ANGLES}"),
                    series("Motor torques [N m]", f"/{MOTOR_TORQUES}"),
                ),
                rrb.Tabs(
                    series("Cable tensions [N]", f"/{CABLE_TENSIONS}", legend=False),
                    series("Reward terms", f"/{REWARD}"),
                    series("Actions [-1, 1]", f"/{ACTIONS}"),
                    rrb.TextLogView(name="Events", origin=f"/{EVENTS}"),
                    rrb.TextDocumentView(name="About", origin=f"/{DESCRIPTION}"),
                ),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="step"),
        collapse_panels=True,
    )


class SpineDrawing:
    """Draws one `UltraSpineEnv` into a rerun recording stream: geometry once, then state per call.

    The caller sets the timelines (`set_time`) before each `log_*` call.

    Args:
        env: the env (or a wrapper of it) whose state is drawn.
        rec: the recording stream to log into.
        tension_scale: top of the cable colour scale [N].
    """

    def __init__(self, env: gym.Env, rec: rr.RecordingStream, tension_scale: float = TENSION_SCALE):
        u = env.unwrapped
        if not isinstance(u, UltraSpineEnv):
            raise TypeError(f"SpineDrawing needs an UltraSpineEnv (possibly wrapped), got {type(u).__name__}")
        if not (math.isfinite(tension_scale) and tension_scale > 0):
            raise ValueError(f"tension_scale must be a positive number of newtons, got {tension_scale!r}")
        self.env = u
        self.rec = rec
        self.tension_scale = float(tension_scale)
        ph = u.physics
        self.n_vertebrae = u.design.spine_cfg.n_vertebrae
        self.cables = ph.spine.cables  # tendon order, as every per-cable array
        self.cable_names = tuple(c.name for c in self.cables)
        if self.cable_names != tuple(ph.cable_names):
            raise RuntimeError("the model's cables are not in the physics' cable order")
        # Flat node indices (4 * vertebra + node) of every cable's path, all cables end to end, and
        # the offsets where each cable starts: the Arrow layout of a batch of line strips.
        self._cable_nodes = np.array([4 * v + j for c in self.cables for v, j in c.path])
        self._cable_offsets = pa.array(np.cumsum([0] + [len(c.path) for c in self.cables]), type=pa.int32())
        self.spindle_names = u.design.layout.spindle_names
        self._tracking = u.task.tracks
        self.reward_terms = u.task.term_names
        self.local_nodes = vertebra_nodes(u.design.spine_cfg.edge_length)

    # --- static ---
    def log_static(self, properties: Mapping[str, Any] | None = None) -> None:
        """Coordinates, vertebra geometry (spine and ghost), series names and the description."""
        rec = self.rec
        rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rods = [[[0.0, 0.0, 0.0], node] for node in self.local_nodes]
        base_R, base_p = self.env.physics.base_R, self.env.physics.base_pos
        for root, kind in ((SPINE, "spine"), (TARGET, "ghost")):
            for i in range(self.n_vertebrae):
                color = _SPINE_COLORS["ghost" if kind == "ghost" else "base" if i == 0 else "moving"]
                path = vertebra_path(i, root)
                rec.log(f"{path}/rods", rr.LineStrips3D(rods, radii=_ROD_RADIUS[kind], colors=color), static=True)
                rec.log(
                    f"{path}/nodes",
                    rr.Points3D(
                        self.local_nodes,
                        radii=_NODE_RADIUS[kind],
                        colors=color,
                        labels=[f"{n}{i}" for n in NODE_NAMES],
                        show_labels=False,
                    ),
                    static=True,
                )
            rec.log(vertebra_path(0, root), rr.Transform3D(translation=base_p, mat3x3=base_R), static=True)
        rec.log(CABLES, rr.LineStrips3D.from_fields(labels=self.cable_names, show_labels=False), static=True)
        rec.log(TIP_ORIENTATION, rr.SeriesLines(names="orientation error [rad]"), static=True)
        rec.log(TIP_POSITION, rr.SeriesLines(names="position error [m]"), static=True)
        rec.log(SPINDLE_ANGLES, rr.SeriesLines(names=self.spindle_names), static=True)
        rec.log(ACTIONS, rr.SeriesLines(names=self.spindle_names), static=True)
        rec.log(MOTOR_TORQUES, rr.SeriesLines(names=self.spindle_names), static=True)
        rec.log(CABLE_TENSIONS, rr.SeriesLines(names=self.cable_names), static=True)
        rec.log(REWARD, rr.SeriesLines(names=[*self.reward_terms, "reward"]), static=True)
        rec.log(DESCRIPTION, rr.TextDocument(self.description(properties), media_type="text/markdown"), static=True)

    def description(self, properties: Mapping[str, Any] | None = None) -> str:
        """Markdown text of the `description` entity: what is where, units, the colour scale."""
        c = self.env.config
        lines = [
            "# ULTRA Spine rollout",
            "",
            f"Config: spine `{c.spine}`, cable model `{c.cable_model}`, layout `{c.layout}`, task `{c.task}`, "
            f"control period {self.env.dt:g} s.",
            "",
        ]
        if properties:
            lines += [f"- {k}: `{v}`" for k, v in properties.items()] + [""]
        lines += [
            "- Spine: vertebra rods and nodes (base dark orange, moving vertebrae orange); "
            "target pose: a thin pale blue ghost.",
            f"- Cables coloured by tension: blue 0 N, green, yellow, red at {self.tension_scale:g} N and above; "
            "slack grey.",
            "- Timelines: `step` (env steps since the recording started), `sim_time` [s], `episode`.",
            "- Plots: tip errors [rad, m], spindle angles [rad], actions (spindle commands in [-1, 1], speed "
            f"{'a^3' if c.action_curve == 'cubic' else 'a'} * max_speed), motor torques [N m], cable tensions [N], "
            "reward terms.",
        ]
        return "\n".join(lines)

    # --- per step ---
    def log_target(self) -> None:
        """The target pose as the ghost spine: at reset, and at every step of a tracking task (the reference
        moves)."""
        R, p = self.env.task.target_pose(0)
        for i in range(1, self.n_vertebrae):
            self.rec.log(vertebra_path(i, TARGET), rr.Transform3D(translation=p[i], mat3x3=R[i]))

    def log_state(self, info: Mapping[str, Any], action: np.ndarray | None = None, reward: float | None = None) -> None:
        """The spine's current state (poses, cables) and the time series of `info` (an env info dict).

        A diverged step (`info["diverged"]`) has no meaningful state: only the reward terms are logged.
        """
        rec = self.rec
        if action is not None:
            rec.log(ACTIONS, rr.Scalars(np.asarray(action, dtype=float)))
        if reward is not None:
            terms = [float(info.get(f"reward_{t}", math.nan)) for t in self.reward_terms]
            rec.log(REWARD, rr.Scalars([*terms, float(reward)]))
        if info.get("diverged", False):
            return
        if self._tracking and action is not None:
            self.log_target()
        ph = self.env.physics
        R, p = ph.vertebra_poses()
        for i in range(1, self.n_vertebrae):
            rec.log(vertebra_path(i), rr.Transform3D(translation=p[i], mat3x3=R[i]))
        tensions = ph.cable_tensions()
        rec.log(
            CABLES,
            rr.LineStrips3D(
                self._cable_strips(ph.node_positions().reshape(-1, 3)),
                colors=tension_colors(tensions, self.tension_scale),
                radii=np.where(tensions > 0.0, _CABLE_RADIUS, 0.5 * _CABLE_RADIUS),
            ),
        )
        rec.log(CABLE_TENSIONS, rr.Scalars(tensions))
        rec.log(TIP_ORIENTATION, rr.Scalars(float(info["tip_orientation_error"])))
        rec.log(TIP_POSITION, rr.Scalars(float(info["tip_position_error"])))
        rec.log(SPINDLE_ANGLES, rr.Scalars(self.env.spindle_angles))
        rec.log(MOTOR_TORQUES, rr.Scalars(np.asarray(info["motor_torque"], dtype=float)))

    def _cable_strips(self, X: np.ndarray) -> pa.Array:
        """The cables as one Arrow batch of line strips, from flat node positions X (4n, 3) [m]."""
        points = pa.FixedSizeListArray.from_arrays(
            pa.array(X[self._cable_nodes].astype(np.float32).ravel()), type=_STRIP_TYPE.value_type
        )
        return pa.ListArray.from_arrays(self._cable_offsets, points, type=_STRIP_TYPE)

    def log_event(self, text: str, level: str = rr.TextLogLevel.INFO) -> None:
        """A line in the `events` log."""
        self.rec.log(EVENTS, rr.TextLog(text, level=level))


class _Recording:
    """One open `.rrd` file: its stream, drawing and position on the timelines."""

    def __init__(self, env: gym.Env, path: Path, name: str, tension_scale: float, properties: Mapping[str, Any]):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.rec = rr.RecordingStream(APPLICATION_ID)
        self.rec.save(path, default_blueprint=spine_blueprint())
        self.rec.send_recording_name(name)
        if properties:
            self.rec.send_property("rollout", rr.AnyValues(**{k: str(v) for k, v in properties.items()}))
        self.drawing = SpineDrawing(env, self.rec, tension_scale)
        self.drawing.log_static(properties)
        self.step = -1  # last step logged on the `step` timeline
        self.time_offset = 0.0  # [s] sim_time of the current episode's reset
        self.episode_time = 0.0  # [s] simulated time within the current episode
        self.steps_since_flush = 0

    def set_time(self, episode: int) -> None:
        self.rec.set_time("step", sequence=self.step)
        self.rec.set_time("sim_time", duration=self.time_offset + self.episode_time)
        self.rec.set_time("episode", sequence=episode)

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


class RecordRerun(gym.Wrapper):
    """Write rollouts of an ULTRA Spine env (any wrapper stack around an `UltraSpineEnv`) to rerun.

    Every episode chosen by `episode_trigger` (default: every `every`-th, starting with the first)
    is logged at its reset and after each step; see the module docstring for the timelines and
    entity paths. Episodes go into one file in order, or one file each when `path` contains
    ``{episode}`` (formatted with the episode index, e.g. ``"runs/x/ep_{episode:03d}.rrd"``).

    Args:
        env: the env to record.
        path: the `.rrd` file to write (its folder is created).
        episode_trigger: `f(episode_index) -> bool`, which episodes to record (index from 0).
        every: record every `every`-th episode when no trigger is given.
        flush_every: write the recording to disk every this many steps (and at each episode end).
        name: the recording's name in the viewer (default: the file name).
        properties: metadata shown in the recording's properties and description (controller, ...).
        tension_scale: top of the cable colour scale [N].

    Use it from a script:

        env = RecordRerun(gym.make("UltraSpine/Bend-v3"), "rollout.rrd")
        obs, info = env.reset(seed=0)
        ...
        env.close()  # flushes and finalises the file
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | Path,
        *,
        episode_trigger: Callable[[int], bool] | None = None,
        every: int = 1,
        flush_every: int = 10,
        name: str | None = None,
        properties: Mapping[str, Any] | None = None,
        tension_scale: float = TENSION_SCALE,
    ):
        super().__init__(env)
        if not isinstance(env.unwrapped, UltraSpineEnv):
            got = type(env.unwrapped).__name__
            raise TypeError(f"RecordRerun needs an UltraSpineEnv (possibly wrapped), got {got}")
        if int(every) < 1:
            raise ValueError(f"every must be a positive number of episodes, got {every!r}")
        if int(flush_every) < 1:
            raise ValueError(f"flush_every must be a positive number of steps, got {flush_every!r}")
        if not (math.isfinite(tension_scale) and tension_scale > 0):
            raise ValueError(f"tension_scale must be a positive number of newtons, got {tension_scale!r}")
        self.path_template = str(path)
        self.per_episode = "{episode" in self.path_template
        self.episode_trigger = episode_trigger or (lambda i: i % int(every) == 0)
        self.flush_every = int(flush_every)
        self.name = name
        self.properties = dict(properties or {})
        self.tension_scale = float(tension_scale)
        self.episode_index = -1  # index of the current episode (resets so far - 1)
        self.recorded_episodes: list[int] = []
        self.paths: list[Path] = []  # every file written, in order
        self._recording: _Recording | None = None
        self._recording_episode = False
        self._episode_steps = 0

    @property
    def recording(self) -> bool:
        """True while the current episode is being recorded."""
        return self._recording_episode

    def _open(self) -> _Recording:
        if self._recording is not None and not self.per_episode:
            return self._recording
        if self._recording is not None:
            self._recording.close()
        path = Path(self.path_template.format(episode=self.episode_index) if self.per_episode else self.path_template)
        name = self.name or path.stem
        if self.per_episode and self.name:
            name = f"{self.name} episode {self.episode_index}"
        self._recording = _Recording(self.env, path, name, self.tension_scale, self.properties)
        self.paths.append(path)
        return self._recording

    def _end_episode(self, outcome: str, level: str = rr.TextLogLevel.INFO) -> None:
        r = self._recording
        if not self._recording_episode or r is None:
            return
        r.drawing.log_event(f"episode {self.episode_index} {outcome} after {self._episode_steps} steps", level)
        r.rec.flush()
        r.steps_since_flush = 0
        r.time_offset += r.episode_time + self.env.unwrapped.dt  # the next reset follows one period later
        r.episode_time = 0.0
        self._recording_episode = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._end_episode("was reset")
        self.episode_index += 1
        self._episode_steps = 0
        self._recording_episode = bool(self.episode_trigger(self.episode_index))
        if self._recording_episode:
            r = self._open()
            self.recorded_episodes.append(self.episode_index)
            r.step += 1
            r.episode_time = 0.0
            r.set_time(self.episode_index)
            target = ", ".join(f"{x:.4f}" for x in self.env.unwrapped.target)
            r.drawing.log_event(
                f"episode {self.episode_index} starts: seed {seed}, target (theta_x, theta_y, psi) = ({target}) rad/gap"
            )
            r.drawing.log_target()
            r.drawing.log_state(info)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._episode_steps += 1
        r = self._recording
        if self._recording_episode and r is not None:
            r.step += 1
            r.episode_time = self._episode_steps * self.env.unwrapped.dt
            r.set_time(self.episode_index)
            r.drawing.log_state(info, action, reward)
            r.steps_since_flush += 1
            if r.steps_since_flush >= self.flush_every:
                r.rec.flush()
                r.steps_since_flush = 0
            if terminated or truncated:
                if info.get("diverged"):
                    self._end_episode("diverged", rr.TextLogLevel.ERROR)
                elif info.get("overload"):
                    self._end_episode("ended by cable overload", rr.TextLogLevel.WARN)
                else:
                    outcome = "succeeded" if info.get("is_success") else "failed"
                    self._end_episode(
                        f"{'truncated' if truncated else 'terminated'}, {outcome} "
                        f"(tip errors {info['tip_orientation_error']:.4f} rad, {info['tip_position_error']:.4f} m)"
                    )
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Flush and finalise the recording, then close the env."""
        if self._recording is not None:
            self._end_episode("was closed")
            self._recording.close()
            self._recording = None
        super().close()


_RRD_MAGIC = b"RRF2"
_RRD_HEADER = 12  # [bytes] magic, version, encoding options
_RRD_FRAME = struct.Struct("<QQ")  # message kind, payload length [bytes]


def recover_recording(path: str | Path, out: str | Path | None = None) -> tuple[Path, int]:
    """Make a complete recording of an interrupted one: everything up to its last whole message.

    The file is cut after its last complete message, then rewritten by `rerun rrd filter` (which
    adds the footer of a closed recording), so `out` passes `rerun rrd verify`.

    Args:
        path: the interrupted `.rrd` file (left unchanged).
        out: where to write the recovered copy (default: `<name>.recovered.rrd` beside it).

    Returns:
        (the recovered file, the number of bytes cut off the end of `path`).

    Raises:
        ValueError: `path` is not an RRD file of this rerun version's format.
        RuntimeError: `rerun rrd filter` failed.
    """
    path = Path(path)
    out = path.with_name(path.stem + ".recovered.rrd") if out is None else Path(out)
    data = path.read_bytes()
    if data[:4] != _RRD_MAGIC or len(data) < _RRD_HEADER:
        raise ValueError(f"{path} is not an RRD file (expected it to start with {_RRD_MAGIC!r})")
    end = offset = _RRD_HEADER
    while offset + _RRD_FRAME.size <= len(data):
        kind, length = _RRD_FRAME.unpack_from(data, offset)
        if offset + _RRD_FRAME.size + length > len(data):
            break  # the partial message of an interrupted write
        offset += _RRD_FRAME.size + length
        end = offset
        if kind == 0:  # end of stream: a closed recording (its footer follows)
            end = len(data)
            break
    partial = out.with_name(out.name + ".partial")
    partial.write_bytes(data[:end])
    try:
        cmd = [sys.executable, "-m", "rerun_cli", "rrd", "filter", str(partial), "-o", str(out)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"rerun rrd filter failed on {path}: {proc.stderr.strip()[-500:]}")
    finally:
        partial.unlink(missing_ok=True)
    return out, len(data) - end
