"""`ultra-spine design`: the spring formulas against Table 3's spring and a hand-worked case, the paper's design
through the study's evaluation (docs/paper.md's 85 / 37 / 126 / 71 N, the ratios of Tables 1-2), a tiny study's
files and its choice on the front, bad design input named, and the `rated` spine in the envs (its layout, its springs
per cable kind in MuJoCo and the statics, its upright pose held still)."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import yaml

import ultra_spine_env  # noqa: F401
from ultra_spine_agents.cli.main import main
from ultra_spine_agents.design import study as study_module
from ultra_spine_agents.design.candidate import (
    PAPER_DESIGN,
    Design,
    design_from_mapping,
    design_from_spine,
    evaluate,
    spring_from_mapping,
)
from ultra_spine_agents.design.ratios import compare_ratios, paper_tables
from ultra_spine_agents.design.springs import (
    INCH,
    LBF,
    PSI,
    TABLE3_OUTER_DIAMETER,
    TABLE3_RATED_LOAD,
    TABLE3_STIFFNESS,
    TABLE3_TUBE,
    ExtensionSpring,
    initial_stress_range,
    music_wire_strength,
    spring_for,
    spring_in_tube,
    tube_shares,
    wahl_factor,
)
from ultra_spine_agents.design.study import StudySpec, choose, pareto_front, run_study
from ultra_spine_env.checks import hold_drift
from ultra_spine_env.config import load_spine_config, resolve_config
from ultra_spine_env.env_config import load_env_config
from ultra_spine_env.errors import ConfigError

ENV = "UltraSpine/Bend-v3"


# --- springs ---
def test_table3_spring_checks_against_the_formulas():
    # Table 3: 0.25 in outer diameter, 6.96 lbf/in, 7.03 lbf. The paper gives no wire; the formulas' rated load at
    # that diameter brackets 7.03 lbf between the stocked 0.031 and 0.032 in wires, 0.032 in within 3 %.
    thin, wire = (spring_for(d * INCH, TABLE3_OUTER_DIAMETER, TABLE3_STIFFNESS) for d in (0.031, 0.032))
    assert thin.rated_load < TABLE3_RATED_LOAD < wire.rated_load
    assert wire.rated_load / LBF == pytest.approx(7.03, rel=0.03)
    assert wire.stiffness == pytest.approx(TABLE3_STIFFNESS, rel=1e-12)
    assert wire.active_coils == pytest.approx(21.8, abs=0.1)  # G d^4 / (8 D^3 k): 12.0 Mpsi, D = 0.218 in
    assert wire.index == pytest.approx(6.8125)
    # It fits Table 3's tube: 0.25 in in the 0.375 in bore; at its rating 1.09 in free (machine hooks) + 7.2 / 6.96 in
    # = 2.12 in long, within the 2.75 in of a spring's half tube (Table 3's catalogue spring: 2.64 in, longer ends).
    assert wire.fits(TABLE3_TUBE)
    assert wire.free_length / INCH == pytest.approx(1.09, abs=0.005)
    assert wire.rated_length / INCH == pytest.approx(2.12, abs=0.005)


def test_a_hand_worked_spring():
    # d = 1 mm music wire, C = 8 (D = 8 mm), 10 active coils. G at 0.039 in: 11.85 Mpsi = 81.703 GPa.
    s = ExtensionSpring(1e-3, 8.0, 10.0, initial=0.5)
    # k = G d^4 / (8 D^3 N) = 81.703e9 * 1e-12 / (8 * 5.12e-7 * 10) = 1994.7 N/m
    assert s.stiffness == pytest.approx(1994.7, abs=0.1)
    # Wahl: (4*8 - 1) / (4*8 - 4) + 0.615 / 8 = 31/28 + 0.076875 = 1.184018
    assert wahl_factor(8.0) == pytest.approx(1.184018, abs=1e-6)
    # S_ut = 2211 MPa / 1^0.145; 45 % of it = 994.95 MPa; F = 994.95e6 pi 1e-9 / (8 * 1.184018 * 8e-3) = 41.25 N
    assert music_wire_strength(1e-3) == pytest.approx(2211e6)
    assert s.rated_load == pytest.approx(41.25, abs=0.01)
    # Initial stress at C = 8: 33500 / e^0.84 = 14461 psi -+ 1000 (4 - 5 / 6.5) = 3231 psi; half the top: 8846 psi
    lo, hi = initial_stress_range(8.0)
    assert (lo / PSI, hi / PSI) == pytest.approx((11230, 17692), abs=2)
    assert s.initial_tension == pytest.approx(math.pi * 1e-9 * 0.5 * hi / (8 * 8e-3), rel=1e-12)
    # Free length 2 (D - d) + (N_a - G/E + 1) d = 14 mm + (10 - 0.4086 + 1) mm = 24.59 mm
    assert s.free_length == pytest.approx(24.59e-3, abs=0.01e-3)


def test_springs_sized_for_the_tube_fit_it():
    for d_in in (0.02, 0.04, 0.06):
        for share in (0.0, 0.5, 1.0):
            s = spring_in_tube(d_in * INCH, share, share, share)
            assert s.fits(TABLE3_TUBE), s.misfits(TABLE3_TUBE)
            assert tube_shares(s) == pytest.approx((share, share), abs=1e-9)


# --- the paper's design through the study ---
@pytest.fixture(scope="module")
def paper_result():
    return evaluate(PAPER_DESIGN, taut_lp=True)


def test_the_papers_design_needs_the_springs_docs_paper_md_reports(paper_result):
    lp = paper_result["metrics"]["least_peak_tension_N"]
    assert lp["pretensioned"]["upright"] == pytest.approx(85.4, abs=0.05)
    assert lp["taut"]["upright"] == pytest.approx(36.9, abs=0.05)
    assert lp["pretensioned"]["workspace"] == pytest.approx(125.9, abs=0.05)
    assert lp["taut"]["workspace"] == pytest.approx(71.4, abs=0.05)
    o = paper_result["objectives"]
    m = paper_result["metrics"]
    assert m["held_share"] == 0.0 and o["peak_over_rating"] > 3.0  # every pose: a cable past Table 3's 31.3 N
    assert 0.0 < o["held"] < 1 / 49  # the objective: no pose held, the tie-break by the cables that are within
    assert o["mismatch"] == pytest.approx(0.25, abs=0.005)  # docs/paper.md: 25 % on the columns layout


def test_the_ratios_of_tables_1_2_and_the_fitted_ones():
    tables = paper_tables()
    assert tables["paper"]["table1_elongating"] == pytest.approx([1, 2, 3, 4], abs=1e-9)
    assert tables["paper"]["table2_contracting"] == pytest.approx([1, 2.02, 3.16, 4.39], abs=0.005)
    assert tables["exact"]["table2_contracting"] == pytest.approx([1, 2, 3, 4.74], abs=0.005)
    compared = compare_ratios(PAPER_DESIGN)
    cols, proto = compared["columns"], compared["prototype"]
    assert cols["layout"]["largest_mismatch"] == pytest.approx(0.25, abs=0.005)
    assert proto["layout"]["largest_mismatch"] == pytest.approx(1.33, abs=0.005)  # docs/paper.md: 133 %
    assert cols["fitted"]["largest_mismatch"] < cols["table2"]["largest_mismatch"] < cols["layout"]["largest_mismatch"]
    assert proto["fitted"]["largest_mismatch"] < proto["layout"]["largest_mismatch"]
    # Fitted: each drum the mean of what the elongating and contracting sides need (the minimax of the mismatch).
    need = cols["layout"]["needed"][0]
    fitted = cols["fitted"]["ratios"][0]
    assert fitted == pytest.approx(0.5 * (np.array(need["elongating"]) + need["contracting"]), abs=5e-4)


# --- the study ---
TINY = {"candidates": 5, "minutes": 2.0, "grid": 3, "population": 4}


def test_a_tiny_study_writes_its_front_and_chooses_on_it(tmp_path):
    results = run_study(StudySpec(**TINY), tmp_path, progress=False, log=lambda s: None)
    for name in ("study.json", "candidates.jsonl", "results.json", "front.md", "front.png", "references.json"):
        assert (tmp_path / name).is_file(), name
    assert len((tmp_path / "candidates.jsonl").read_text().splitlines()) == 5
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["candidates"] == 5 and saved["status"] == "finished"
    assert saved["chosen"] in saved["front"]
    by_number = {r["number"]: r for r in saved["records"]}
    assert choose([by_number[n] for n in saved["front"]])["number"] == saved["chosen"]
    assert [r["number"] for r in pareto_front(saved["records"])] == sorted(saved["front"])
    assert "paper" in saved["references"] and "Pareto front" in (tmp_path / "front.md").read_text()
    spine = yaml.safe_load((tmp_path / "rated_spine.yaml").read_text())
    assert spine["layout"] == "rated_layout.yaml" and (tmp_path / "rated_layout.yaml").is_file()
    assert results["chosen"] == saved["chosen"]
    # Resumed with a larger budget, it continues from the finished candidates.
    more = run_study(StudySpec(**{**TINY, "candidates": 7}), tmp_path, resume=True, progress=False, log=lambda s: None)
    assert more["candidates"] == 7 and len((tmp_path / "candidates.jsonl").read_text().splitlines()) == 7
    with pytest.raises(ConfigError, match="--resume"):
        run_study(StudySpec(**TINY), tmp_path, progress=False, log=lambda s: None)


def test_an_interrupted_study_keeps_the_finished_candidates(tmp_path, monkeypatch):
    real = study_module.run_candidate

    def stop_at_third(number, params, spec):
        if number == 2:
            raise KeyboardInterrupt
        return real(number, params, spec)

    monkeypatch.setattr(study_module, "run_candidate", stop_at_third)
    with pytest.raises(KeyboardInterrupt):
        run_study(StudySpec(**TINY), tmp_path, progress=False, log=lambda s: None)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["status"] == "interrupted" and saved["candidates"] == 2
    assert len((tmp_path / "candidates.jsonl").read_text().splitlines()) == 2


# --- bad input ---
def test_bad_design_input_is_named():
    with pytest.raises(ConfigError, match=r"springs\.vertical\.stiffness.*-5"):
        spring_from_mapping("vertical", {"stiffness": -5, "rated_load": 30})
    with pytest.raises(ConfigError, match=r"'mass'.*out of range"):
        Design(mass=-1.0)
    with pytest.raises(ConfigError, match=r"springs\.vertical.*table4.*did you mean 'table3'"):
        design_from_mapping({"springs": {"vertical": "table4"}})
    with pytest.raises(ConfigError, match=r"layout.*colums.*did you mean 'columns'"):
        design_from_mapping({"layout": "colums"})
    with pytest.raises(ConfigError, match=r"springs\.verticals.*did you mean 'vertical'"):
        design_from_mapping({"springs": {"verticals": "table3"}})
    weak = design_from_mapping({"springs": {"saddle": {"stiffness": 1220, "rated_load": 20}}})
    with pytest.raises(ConfigError, match=r"springs\.saddle\.rated_load.*below the pretension"):
        evaluate(weak, grid=3, strict=True)
    short = design_from_mapping({"ratios": [[0.1, 0.2, 0.3, 0.4]] * 4})
    with pytest.raises(ConfigError, match=r"'ratios'.*do not reach the workspace.*travel"):
        evaluate(short, grid=3, strict=True)


def test_bad_study_flags_exit_2(tmp_path, capsys):
    assert main(["design", "--layouts", "columns,protoype", "--out", str(tmp_path)]) == 2
    assert "did you mean 'prototype'" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"springs": {"vertical": {"stiffness": -1, "rated_load": 30}}}))
    assert main(["design", "--evaluate", str(bad)]) == 2
    assert "springs.vertical.stiffness" in capsys.readouterr().err


# --- the rated spine in the envs ---
def test_a_spines_own_layout_wins_unless_one_is_given():
    rated = load_spine_config("rated")
    assert rated.layout == "rated"
    assert load_env_config("bend", spine="rated").layout == "rated"
    assert load_env_config("bend_prototype", spine="rated").layout == "rated"  # over the env file's
    assert load_env_config("bend", spine="rated", layout="columns").layout == "columns"  # an explicit one wins
    assert load_env_config("bend").layout == "columns"  # the paper's spine names none


def test_a_tool_runs_on_the_rated_spine():
    from ultra_spine_agents.cli.evaluate import make_env

    env = make_env("evaluate", ENV, {"spine": "rated"})
    assert env.unwrapped.config.layout == "rated" and env.unwrapped.design.layout.name == "rated"
    env.close()


@pytest.fixture(scope="module")
def rated_env():
    env = gym.make(ENV, spine="rated")
    env.reset(seed=0)
    yield env
    env.close()


def test_the_rated_spine_has_its_springs_per_kind_in_mujoco_and_the_statics(rated_env):
    u = rated_env.unwrapped
    data = yaml.safe_load(resolve_config("rated", "spine").read_text())
    want = {
        "vertical": data.get("spring_stiffnesses", {}).get("vertical", data["stiffness"]),
        "saddle": data.get("spring_stiffnesses", {}).get("saddle", data["stiffness"]),
    }
    assert want["vertical"] != want["saddle"]  # the design sets the kinds apart
    kinds = [c.kind for c in u.design.inverse.geometry.cables]
    expected = np.array([want[k] for k in kinds])
    np.testing.assert_array_equal(u.plant.physics(0).cable_stiffness(), expected)  # MuJoCo's cable law
    np.testing.assert_array_equal(u.design.inverse.stiffness, expected)  # the statics
    np.testing.assert_array_equal(u.design.forward.stiffness, expected)
    np.testing.assert_array_equal(u.plant.hardware.stiffness[0], expected)  # the nominal hardware
    ratings = u.design.spine_cfg.spring_rating_of(u.design.inverse.geometry.cables)
    assert len(set(ratings.tolist())) == 2  # a rating per kind
    sol = u.design.inverse.solve(0.05, -0.03, 0.0)
    np.testing.assert_allclose(sol.rest_lengths, sol.lengths - sol.tensions / expected, rtol=0, atol=1e-15)


def test_the_rated_spine_holds_its_workspace_within_its_ratings():
    # The shipped config through the study's evaluation (the envs' reachable poses; initial tensions taken as 0):
    # every pose of the 7 x 7 grid held with every cable 2 N taut, a 10 % margin on the ratings, the motor's torque.
    result = evaluate(design_from_spine("rated"), slack_margin=2.0)
    m = result["metrics"]
    assert m["held_share"] == 1.0 and m["counts"]["reached"] == 49
    assert m["peak_over_rating"] <= 0.9 and m["max_torque_Nm"] < m["motor_max_torque_Nm"]
    assert m["mismatch"] <= 0.10


def test_mujoco_holds_the_rated_spines_upright_ik_still(rated_env):
    u = rated_env.unwrapped
    sol = u.design.inverse.solve(0.0, 0.0, 0.0)
    out = hold_drift(u.plant.physics(0), sol, seconds=2.0)
    assert out["tension_error_N"] < 1e-6
    assert out["hold_drift_m"] < 1e-4
    assert not out["diverged"]


def test_the_over_rating_reward_term_is_off_unless_weighted():
    from ultra_spine_env.tasks import PoseTask

    env = gym.make(ENV, reward={"orientation": 1.0, "over_rating": 2.0})
    env.reset(seed=1)
    assert "over_rating" in PoseTask.reward_terms
    u = env.unwrapped
    _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    ratings = u.design.spine_cfg.spring_rating_of(u.design.inverse.geometry.cables)
    T = u.plant.reading().tensions[0]
    assert info["reward_over_rating"] == pytest.approx(-2.0 * np.sum(np.maximum(T - ratings, 0.0) / ratings))
    assert info["reward_over_rating"] < 0  # the paper's springs: past their rating at once
    env.close()
    default = gym.make(ENV)
    _, info = default.reset(seed=1)
    _, _, _, _, info = default.step(np.zeros(4, dtype=np.float32))
    assert "reward_over_rating" not in info
    default.close()
