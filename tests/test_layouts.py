"""The paper's two spindle layouts side by side (agents/paper/layouts.py), the prototype's env, and the eyelet
friction sweep (agents/paper/friction.py)."""

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.paper.friction import friction_sweep, markdown_friction
from ultra_spine_agents.paper.layouts import (
    corner_poses,
    gap_bends,
    needed_ratios,
    rated_springs,
    reachable_collides,
)
from ultra_spine_agents.paper.report import markdown_layouts
from ultra_spine_env.config import load_spine_config
from ultra_spine_env.design import SpineDesign
from ultra_spine_env.errors import ForwardStaticsError


@pytest.fixture(scope="module")
def designs():
    return {name: SpineDesign("paper", "routed", name) for name in ("columns", "prototype")}


def test_the_prototype_solves_statics_at_the_workspace_corners(designs):
    d = designs["prototype"]
    for tx, ty in corner_poses(0.15):
        sol = d.inverse.solve(tx, ty, 0.0)
        assert sol.residual < 1e-8 and np.all(sol.rest_lengths > 0)
    # Its spindles' motors ride on vertebrae 1 and 3, two each.
    assert d.layout.mounted_mass(5) == (0.3, 0.0, 0.3, 0.0)


def test_needed_ratios_are_the_ik_rest_length_changes_over_the_first_windings(designs):
    d = designs["columns"]
    rows = needed_ratios(d, 0.15)
    act = d.actuation
    for s, row in enumerate(rows):
        wound = np.flatnonzero(act.G[:, s])
        assert row["ratios"] == [1.0, 2.0, 3.0, 4.0]
        for side in ("elongating", "contracting"):
            tx, ty = row[side]["pose_rad"]
            change = act.neutral_rest_lengths[wound] - d.inverse.solve(tx, ty, 0.0).rest_lengths[wound]
            assert np.allclose(row[side]["ratios"], change / change[0])
            # elongating: the cables lengthen (the spindle pays out); contracting: they shorten
            assert (change.sum() < 0) == (side == "elongating")


def test_one_spindle_bends_the_prototypes_gaps_less_evenly(designs):
    spread = {name: max(g["spread"] for g in gap_bends(d)) for name, d in designs.items()}
    assert 1.0 < spread["columns"] < 2.0 < spread["prototype"]


def test_the_columns_reachable_corners_do_not_collide(designs):
    assert not any(c["rods_collide"] for c in reachable_collides(designs["columns"], 0.15))


def test_rated_springs_hold_what_their_rating_covers(designs, tmp_path):
    d = designs["columns"]
    table3 = rated_springs(d, 0.15, n_grid=3)
    assert table3["pretensioned"]["share_held"] == 0.0 and table3["taut"]["share_held"] == 0.0
    assert table3["taut"]["upright_needed_N"] < table3["pretensioned"]["upright_needed_N"]
    # Springs rated at the largest need over the grid hold all of it.
    strong = SpineDesign(
        load_spine_config("paper").replace(spring_rating=table3["pretensioned"]["max_needed_N"] + 1e-6),
        "routed",
        "columns",
    )
    assert rated_springs(strong, 0.15, n_grid=3)["pretensioned"]["share_held"] == 1.0


def test_the_layouts_table_has_a_column_per_layout(designs):
    from ultra_spine_agents.paper.layouts import compare_layouts

    table = markdown_layouts(compare_layouts(episodes=False))
    assert table.splitlines()[0] == "| quantity | `columns` | `prototype` |"
    assert all(line.count("|") == 4 for line in table.splitlines())


def test_the_prototype_env_steps_in_its_workspace():
    env = gym.make("UltraSpine/BendPrototype-v3")
    obs, info = env.reset(seed=3)
    assert np.abs(info["target"][:2]).max() <= 0.06
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not info["diverged"] and np.isfinite(obs).all()
    assert env.unwrapped.action_space.shape == (4,)


def test_a_target_out_of_the_layouts_reach_names_the_layout():
    env = gym.make("UltraSpine/Bend-v3", layout="prototype")
    with pytest.raises(ForwardStaticsError, match="out of layout 'prototype'"):
        env.reset(seed=0, options={"target": (-0.12, 0.0)})


def test_the_friction_sweep_at_zero_is_the_frictionless_env():
    from ultra_spine_agents.evaluation.paired import ControllerSpec, evaluate_many

    sweep = friction_sweep((0.0, 0.2), episodes=1, seed=7)
    plain = evaluate_many([ControllerSpec("baseline", "ik_open_loop")], "UltraSpine/Bend-v3", 1, 7)
    ((summary, _),) = plain.values()
    assert sweep["rows"][0]["ik_open_loop"]["orientation_error_rad"] == summary["orientation_error_rad"]
    assert sweep["rows"][1]["ik_open_loop"]["orientation_error_rad"] != summary["orientation_error_rad"]
    assert len(markdown_friction(sweep).splitlines()) == 4
