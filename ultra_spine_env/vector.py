"""A native vector env: N spines in one process, stepped together on MuJoCo's threads.

`UltraSpineVectorEnv` is a `gymnasium.vector.VectorEnv` of N copies of an id's env: the N face of
`ultra_spine_env.core.SpineStep`, whose N = 1 face is `UltraSpineEnv`. The spines are split over
`threads` MuJoCo models (`SpineBatch`, each holding several spines, one thread each); a step advances
every model on its thread, MuJoCo releasing the GIL, and does everything else (the drive, spindle
angles, rest lengths, tip errors, reward terms, observation, info) in numpy over the batch. Resets
(their statics) run only for the spines whose episode ended. What this face adds is Gymnasium's
vector API: seeding env i with seed + i, the autoreset modes, and infos with their `_key` masks.

Env i reset with seed s + i (as Gymnasium seeds a vector env's envs) has the episode of
`gym.make(id)` reset with s + i, autoresets included: the same targets, hardware draws and physics,
bit for bit (a test checks it): both faces run the same step; observations and rewards agree within 1e-12
(numpy's matrix products may round a batch of one and a batch of eight differently in the last bits).

    envs = gym.make_vec("UltraSpine/Bend-v3", num_envs=32, vectorization_mode="vector_entry_point")
    obs, infos = envs.reset(seed=0)
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

## Backends
`backend="mujoco"` (the default) steps the spines on the C engine, as above: numpy arrays in and out.
`backend="warp"` (with the warp extra, `pip install "ultra-spine-env[warp]"`) makes the N spines the worlds
of one MuJoCo Warp model on `device` ("cuda", "cpu", ...): the same step (`core.SpineStep`, its array
namespace torch on the device), the physics, the cable law and the drive on the device
(`ultra_spine_env.warp_plant`), the resets' statics on the host. Its observations, rewards, terminations,
truncations and infos are torch tensors on the device (no copy to the host), as GPU batch envs give them;
actions may be tensors on the device or numpy arrays. For numpy, wrap it in Gymnasium's array conversion:
`gymnasium.wrappers.vector.ArrayConversion(envs, env_xp=torch, target_xp=numpy)` (needs array-api-compat,
part of the warp extra).

    envs = gym.make_vec("UltraSpine/Bend-v3", num_envs=4096, vectorization_mode="vector_entry_point",
                        backend="warp", device="cuda")
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .core import SpineStep
from .env_config import EnvConfig, load_env_config
from .errors import ConfigError


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity; `os.cpu_count()` where there is none)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def autoreset_mode_of(mode: AutoresetMode | str) -> AutoresetMode:
    """Gymnasium's `AutoresetMode` from itself, its value ("NextStep") or its name in any case ("next_step")."""
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if isinstance(mode, str) and mode in (m.value, m.name, m.name.lower()):
            return m
    raise ValueError(
        f"autoreset_mode must be one of {[m.name.lower() for m in AutoresetMode if m != AutoresetMode.DISABLED]} "
        f"(or gymnasium.vector.AutoresetMode), got {mode!r}"
    )


class UltraSpineVectorEnv(VectorEnv):
    """N spines of one env config, stepped together (module docstring).

    Args:
        num_envs: N.
        config: an env config name or path (as `UltraSpineEnv`); keyword overrides as for `gym.make`.
        max_episode_steps: the episodes' length in control steps, at which the task truncates them ("config":
            the env config's episode_duration, 250 steps of the registered ids; None: no end).
        threads: MuJoCo models, one thread each (default: the CPUs this process may use, at most N).
        autoreset_mode: Gymnasium's NEXT_STEP (default: an ended env is reset at the next `step`, which
            ignores its action and returns its first observation) or SAME_STEP (reset within the step that
            ended it; `infos["final_obs"]` and `infos["final_info"]` hold the last step's); an
            `AutoresetMode`, its value ("NextStep") or its name ("next_step").
        render_mode: None or "rgb_array": `render()` returns a frame of every env (as `UltraSpineEnv.render`; the
            mujoco backend).
        backend: "mujoco" (the C engine, numpy) or "warp" (MuJoCo Warp on `device`, torch tensors; module
            docstring).
        device: the warp backend's device ("cpu", "cuda", "cuda:1", ...; default "cpu").
        warp_options: the warp backend's options (`warp_plant.WarpPlant`): nconmax, njmax (contacts and
            constraint rows per world), graph (capture a control period as a graph, default True).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        num_envs: int,
        config: str | EnvConfig = "bend",
        *,
        max_episode_steps: int | str | None = "config",
        threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        backend: str = "mujoco",
        device: str | None = None,
        warp_options: dict | None = None,
        **overrides: Any,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"a vector env's render_mode must be None or 'rgb_array', got {render_mode!r}")
        if backend not in ("mujoco", "warp"):
            raise ValueError(f"backend must be 'mujoco' (the C engine) or 'warp' (MuJoCo Warp), got {backend!r}")
        if backend == "warp" and render_mode is not None:
            raise ValueError(f"backend='warp' does not render (render_mode {render_mode!r}); use backend='mujoco'")
        if backend == "mujoco" and (device is not None or warp_options):
            raise ValueError(f"device={device!r} and warp_options are for backend='warp', got backend={backend!r}")
        if (
            max_episode_steps != "config"
            and max_episode_steps is not None
            and (isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1)
        ):
            raise ValueError(f"max_episode_steps must be a positive whole number, None or 'config', got "
                             f"{max_episode_steps!r}")  # fmt: skip
        self.render_mode = render_mode
        self._renderer = None
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive whole number, got {num_envs!r}")
        if isinstance(config, EnvConfig) and overrides:
            raise ConfigError("pass overrides with a config name, not with an EnvConfig")
        self.config = config if isinstance(config, EnvConfig) else load_env_config(config, **overrides)
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported; use NEXT_STEP or SAME_STEP")
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = N = num_envs
        length = -1 if max_episode_steps == "config" else max_episode_steps
        threads = max(1, min(N, threads if threads is not None else usable_cpus()))
        if backend == "mujoco":
            self.core = core = SpineStep(self.config, N, threads, episode_steps=length)
        else:
            self.core = core = SpineStep(
                self.config, N, backend="warp", device=device, episode_steps=length, **dict(warp_options or {})
            )
            self.metadata["torch"] = True  # arrays in and out are torch tensors (Gymnasium's convention)
        self.backend, self.xp = backend, core.xp
        self.device = getattr(core.xp, "device", None)
        self.design, self.plant, self.task = core.design, core.plant, core.task
        self.threads = getattr(self.plant, "threads", 1)
        self.batches = getattr(self.plant, "batches", ())
        self.observation_structure = core.structure
        self.n_spindles, self.n_substeps, self.dt = self.design.n_spindles, self.plant.n_substeps, core.dt
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.n_spindles,), np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (self.observation_structure.size,), np.float32)
        self.action_space = batch_space(self.single_action_space, N)
        self.observation_space = batch_space(self.single_observation_space, N)
        self._autoreset = np.zeros(N, dtype=bool)
        core.rngs = [seeding.np_random()[0] for _ in range(N)]

    @property
    def steps(self) -> Any:
        """Control steps since each env's reset, (N,)."""
        return self.core.state.steps

    @property
    def max_episode_steps(self) -> int | None:
        """The episodes' length in control steps (the task's; None: no end)."""
        return self.task.episode_steps

    @max_episode_steps.setter
    def max_episode_steps(self, steps: int | None) -> None:
        self.task.episode_steps = steps

    # --- gym API ---
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every env (or those of `options["reset_mask"]`); env i is seeded with seed + i."""
        N = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(N, bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (N,):
            raise ValueError(f"options['reset_mask'] must have shape ({N},), got {mask.shape}")
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed must be an int or a list of {N} seeds, got {len(seeds)}")
        idx = np.flatnonzero(mask)
        for i in idx:
            if seeds[i] is not None:
                self.core.rngs[i] = seeding.np_random(seeds[i])[0]
        _, info = self.core.reset(idx, options)
        self._autoreset[idx] = False
        return self.xp.copy(self.core.state.last_obs), self._full_info(idx, info)

    def step(self, actions: Any):
        N, core, xp = self.num_envs, self.core, self.xp
        # NEXT_STEP: the envs that ended at the last step are reset within this one (their physics step discarded).
        pending = self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        r = core.step(actions, reset=pending)
        obs, info = r.obs, self._full_info(np.arange(N), r.info)
        ended = r.terminated | r.truncated
        ended_host = xp.to_numpy(ended)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = np.flatnonzero(ended_host)
            if len(done):
                info["final_obs"] = xp.copy(obs)
                info["_final_obs"] = xp.copy(ended)
                info["final_info"] = {k: xp.copy(v) for k, v in info.items() if not k.startswith(("_", "final"))}
                info["_final_info"] = xp.copy(ended)
                ix = core.index_of(done)
                o, inf = core.reset(done)
                obs[ix] = o
                for k, v in inf.items():
                    info[k][ix] = v
        else:
            self._autoreset = ended_host
        return obs, r.reward, r.terminated, r.truncated, info

    def _full_info(self, idx: np.ndarray, info: dict[str, Any]) -> dict[str, Any]:
        """Infos of the envs `idx` (host indices) as arrays over all N envs, with Gymnasium's `_key` masks."""
        N, xp = self.num_envs, self.xp
        if len(idx) == N:
            out = dict(info)
        else:
            ix = self.core.index_of(idx)
            out = {}
            for k, v in info.items():
                full = xp.zeros((N, *v.shape[1:]), v.dtype)
                full[ix] = v
                out[k] = full
        mask = np.zeros(N, bool)
        mask[idx] = True
        mask = xp.asarray(mask)
        out.update({f"_{k}": xp.copy(mask) for k in info})
        return out

    def render(self) -> tuple[np.ndarray, ...] | None:
        """A frame (480 x 640 x 3 uint8) of every env, its target's ghost included (`render_mode="rgb_array"`)."""
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        from .env import add_target_ghost, framing_camera, open_renderer

        frames = []
        for b_index, batch in enumerate(self.batches):
            if self._renderer is None:
                self._renderer = {}
            if b_index not in self._renderer:
                self._renderer[b_index] = open_renderer(batch.model)
            renderer = self._renderer[b_index]
            m = batch.model
            spine_of_tendon = np.full(m.ntendon, -1)
            spine_of_tendon[batch.tendon_ids] = np.arange(batch.n)[:, None]
            obj = mujoco.mjtObj
            spine_of = {
                int(obj.mjOBJ_GEOM): batch.spine_of_body[m.geom_bodyid],
                int(obj.mjOBJ_SITE): batch.spine_of_body[m.site_bodyid],
                int(obj.mjOBJ_TENDON): spine_of_tendon,
            }
            for k in range(batch.n):
                renderer.update_scene(batch.data, camera=framing_camera())
                keep_only_spine(renderer.scene, k, spine_of)
                i = self.plant.bounds[b_index] + k
                pose = self.task.target_pose(i, int(self.steps[i]))
                add_target_ghost(renderer.scene, *pose, self.design.spine_cfg)
                frames.append(renderer.render())
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer:
            for r in self._renderer.values():
                r.close()
            self._renderer = None
        self.core.close()


def keep_only_spine(scene, k: int, spine_of: dict) -> None:
    """Drop from a MuJoCo scene the geoms, sites and tendons of every spine but `k` (the spines of one model
    overlap); `spine_of` maps mjtObj -> each object's spine (-1: none)."""
    kept = 0
    for j in range(scene.ngeom):
        g = scene.geoms[j]
        owner = spine_of.get(int(g.objtype))
        if owner is not None and 0 <= g.objid < len(owner) and owner[g.objid] not in (k, -1):
            continue
        if kept != j:
            _copy_geom(scene.geoms[kept], g)
        kept += 1
    scene.ngeom = kept


#: The fields of a `mujoco.MjvGeom`, copied one by one (the struct has no copy).
_GEOM_FIELDS = (
    "type",
    "dataid",
    "objtype",
    "objid",
    "category",
    "matid",
    "texcoord",
    "segid",
    "size",
    "pos",
    "mat",
    "rgba",
    "emission",
    "specular",
    "shininess",
    "reflectance",
    "label",
    "transparent",
    "camdist",
    "modelrbound",
    "castshadow",
    "texid",
    "texrepeat",
    "texuniform",
)


def _copy_geom(dst, src) -> None:
    for name in _GEOM_FIELDS:
        if hasattr(src, name):
            setattr(dst, name, getattr(src, name))
