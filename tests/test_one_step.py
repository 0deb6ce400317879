"""One step for one spine and a batch: the single env, the vector env with N = 1, and env i of an N = 8 batch give
the same episodes (the same info keys, the same values, observations within 1e-12), through autoresets and a
divergence injected into one of them."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env
from ultra_spine_env.info import INFO_KEYS
from ultra_spine_env.vector import UltraSpineVectorEnv

RANDOM = {
    "randomization": {
        "gear_ratio_error": 0.15,
        "stiffness_spread": 0.1,
        "mass_spread": 0.1,
        "damping_spread": 0.2,
    },
    "sensors": {  # every part of the sensor model at work: noise, latency, rates, the velocity estimator
        "pose": {"position_std": 0.001, "orientation_std": 0.002, "latency": 0.01, "rate": 100.0},
        "velocity": {"estimator": "poses", "cutoff": 10.0},
        "spindles": {"std": 0.001, "latency": 0.02, "rate": 25.0},
    },
}
EPISODE = 30  # steps: short episodes, so that a run crosses several autoresets
STEPS = 100
DIVERGE_AT = 47  # the step at which the followed spine's state is made non-finite
SEED = 21
EVERY_ENTRY = {
    "observe_tensions": True,
    "observe_last_action": True,
    "observe_gear_ratio_error": True,
    "reward": {"action_rate": 0.3, "precision": 0.5, "precision_worst": 0.5},
}
SET_POINT_ENTRIES = {**EVERY_ENTRY, "observe_spindle_correction": True, "observe_correction_integral": True}
CASES = [(env_id, {}) for env_id in ultra_spine_env.ENV_IDS] + [
    ("UltraSpine/Bend-v3", SET_POINT_ENTRIES),
    ("UltraSpine/Track-v3", EVERY_ENTRY),
    ("UltraSpine/BendTwist-v3", {**SET_POINT_ENTRIES, "action_curve": "cubic", "start": "ik"}),
]


def _blow_up(physics) -> None:
    """Make one spine's state non-finite (MuJoCo's state, as a physics blow-up leaves it)."""
    physics.free_joint_state()[1][:] = np.nan
    physics.batch.invalidate()


class SingleEnv:
    """The single env, stepped like one env of a NEXT_STEP vector env (the reset one step after the end)."""

    def __init__(self, env_id, extra, seed):
        self.env = gym.make(env_id, max_episode_steps=EPISODE, **RANDOM, **extra)
        self.obs, self.info = self.env.reset(seed=seed)
        self.pending = False

    def physics(self):
        return self.env.unwrapped.physics

    def step(self, action):
        if self.pending:
            obs, info = self.env.reset()
            out = (obs, 0.0, False, False, info)
        else:
            out = self.env.step(action)
        self.pending = out[2] or out[3]
        return out


class VectorEnv:
    """Env `i` of a native vector env of `n` (the others stepped with their own actions)."""

    def __init__(self, env_id, extra, seed, n, i):
        config = ultra_spine_env.ENV_IDS[env_id]
        self.venv = UltraSpineVectorEnv(n, config, max_episode_steps=EPISODE, threads=2, **RANDOM, **extra)
        self.i, self.n = i, n
        obs, info = self.venv.reset(seed=seed - i)  # env i is seeded with seed - i + i
        self.obs, self.info = obs[i], {k: v[i] for k, v in info.items() if not k.startswith("_")}
        self.rng = np.random.default_rng(99)

    def physics(self):
        return self.venv.plant.physics(self.i)

    def step(self, action):
        actions = self.rng.uniform(-1, 1, (self.n, len(action))).astype(np.float32)
        actions[self.i] = action
        obs, reward, terminated, truncated, info = self.venv.step(actions)
        i = self.i
        return (
            obs[i],
            reward[i],
            terminated[i],
            truncated[i],
            {k: v[i] for k, v in info.items() if not k.startswith("_")},
        )


def _same(a, b, what):
    (o1, r1, t1, tr1, i1), (o2, r2, t2, tr2, i2) = a, b
    np.testing.assert_allclose(o2, o1, rtol=0, atol=1e-12, err_msg=f"{what}: observation")
    assert abs(r2 - r1) <= 1e-12 and t2 == t1 and tr2 == tr1, what
    assert set(i2) == set(i1), f"{what}: info keys {sorted(set(i1) ^ set(i2))}"
    for k, v in i1.items():
        x, y = np.asarray(v, float), np.asarray(i2[k], float)
        assert x.shape == y.shape, f"{what}: {k} shapes {x.shape} {y.shape}"
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12, err_msg=f"{what}: info {k}")


@pytest.mark.parametrize(("env_id", "extra"), CASES, ids=lambda x: x if isinstance(x, str) else "+".join(x) or "plain")
def test_single_env_vector_env_of_one_and_env_i_of_eight_step_alike(env_id, extra):
    faces = {
        "single env": SingleEnv(env_id, extra, SEED),
        "vector env, N = 1": VectorEnv(env_id, extra, SEED, 1, 0),
        "env 5 of N = 8": VectorEnv(env_id, extra, SEED, 8, 5),
    }
    ref = faces["single env"]
    first = (ref.obs, 0.0, False, False, ref.info)
    for name, face in faces.items():
        _same(first, (face.obs, 0.0, False, False, face.info), f"{name}, reset")
    actions = np.random.default_rng(3).uniform(-1.2, 1.2, (STEPS, 4)).astype(np.float32)
    seen = {"diverged": 0, "ends": 0}
    for k, a in enumerate(actions):
        if k == DIVERGE_AT:
            for face in faces.values():
                _blow_up(face.physics())
        outs = {name: face.step(a) for name, face in faces.items()}
        for name, out in outs.items():
            _same(outs["single env"], out, f"{name}, step {k}")
        info = outs["single env"][4]
        seen["diverged"] += info["diverged"]
        seen["ends"] += outs["single env"][2] or outs["single env"][3]
    assert seen["diverged"] == 1 and seen["ends"] >= 3  # the injected divergence, and the time limits


def test_every_step_reports_every_info_key():
    """One set of info keys whatever happens: at a reset, a step, a diverged step (the single env used to drop
    `family_*_error`, `spindle_angles` and `target` on divergence)."""
    env = gym.make("UltraSpine/Bend-v3", reward={"precision": 1.0})
    expected = {k.name for k in INFO_KEYS} | {f"reward_{t}" for t in env.unwrapped.task.term_names}
    _, info = env.reset(seed=0)
    assert set(info) == expected
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert set(info) == expected and not info["diverged"]
    _blow_up(env.unwrapped.physics)
    _, reward, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert set(info) == expected and info["diverged"] and terminated and reward == 0.0
    assert np.isnan(info["tip_orientation_error"]) and np.isnan(info["family_position_error"])
    assert info["is_success"] is False and info["reward_precision"] == 0.0
    assert np.isfinite(info["spindle_angles"]).all() and np.isfinite(info["target"]).all()
