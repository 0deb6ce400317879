"""`ultra-spine hardware`, `excite` and `identify`: a robot from a seed to a file, its excitation recorded, its
hardware fitted back; bad data named with exit status 2 and nothing written."""

import json
from pathlib import Path

import numpy as np
import pytest

from ultra_spine_agents.cli.main import main
from ultra_spine_agents.identify.mocap import read_table

RANDOM = '{"randomization": {"gear_ratio_error": 0.15, "stiffness_spread": 0.1, "mass_spread": 0.1}}'
EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "mocap_log.csv"
SPINDLES = ("column_A", "column_B", "column_C", "column_D")


def status(args: list[str]) -> int:
    """The exit status of `ultra-spine ARGS` (bad input raises SystemExit(2) from the subcommand)."""
    try:
        return main(args)
    except SystemExit as exc:
        return int(exc.code)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A hidden robot drawn from a seed, its file, and a short excitation of it recorded with lab noise."""
    d = tmp_path_factory.mktemp("bench")
    assert main(["hardware", "--env-kwargs", RANDOM, "--seed", "4", "--out", str(d / "robot.json")]) == 0
    args = ["excite", "--hardware", str(d / "robot.json"), "--seconds", "20", "--out", str(d / "log.csv")]
    assert main(args + ["--commands", str(d / "commands.csv"), "--truth", str(d / "truth.json")]) == 0
    return d


def test_a_recorded_excitation_is_identified_into_a_hardware_file(recorded, tmp_path, capsys):
    d = recorded
    out, plot, report = tmp_path / "identified.json", tmp_path / "fit.png", tmp_path / "report.json"
    args = ["identify", str(d / "log.csv"), "--out", str(out), "--plot", str(plot), "--json", str(report)]
    assert main(args + ["--truth", str(d / "robot.json")]) == 0
    text = capsys.readouterr().out
    assert "gear vert_A_0_1@column_A" in text and "not determined by these data" in text
    doc = json.loads(out.read_text())
    assert doc["identification"]["holds"] == 5 and len(doc["drums"]) == 16
    assert plot.stat().st_size > 10_000
    truth = {dr["cable"]: dr["ratio"] for dr in json.loads((d / "robot.json").read_text())["drums"]}
    errors = [abs(dr["ratio"] / truth[dr["cable"]] - 1) for dr in doc["drums"]]
    assert np.median(errors) < 0.02
    assert json.loads(report.read_text())["kinds"]["gear"]["count"] == 16
    # the commanded speeds were recorded: the delay is identified (none here)
    assert doc["actuation_delay_s"] < 0.01
    # the calibrated controller on that robot, pinned for every episode
    report = tmp_path / "eval.json"
    args = ["evaluate", "--controller", "ik_open_loop", "--model", str(out), "--hardware", str(d / "robot.json")]
    assert main(args + ["--episodes", "1", "--no-progress", "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert doc["hardware"] == str(d / "robot.json") and "ik_open_loop@identified" in doc["controllers"]


def test_the_command_file_is_for_a_robot(recorded):
    lines = (recorded / "commands.csv").read_text().splitlines()
    assert lines[0].startswith("# ultra-spine excitation")
    assert lines[1].split(",") == ["time", *(f"spindle_{s}" for s in SPINDLES), *(f"speed_{s}" for s in SPINDLES)]
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[2:]])
    assert np.allclose(np.diff(rows[:, 0]), 0.01) and np.max(np.abs(rows[:, 5:])) <= 1.0


def test_the_example_log_reads(tmp_path):
    log = read_table(EXAMPLE, SPINDLES, 5, np.array([[-1.5, 1.5]] * 4))
    assert log.vertebrae == (1, 2, 3, 4) and log.robot["layout"] == "columns" and log.commands is not None


def bad_copy(src: Path, dst: Path, fn) -> Path:
    lines = src.read_text().splitlines()
    fn(lines, next(i for i, line in enumerate(lines) if not line.startswith("#")))
    dst.write_text("\n".join(lines) + "\n")
    return dst


def test_bad_data_is_named_and_nothing_is_written(recorded, tmp_path, capsys):
    out = tmp_path / "identified.json"

    def no_column(lines, h):
        k = lines[h].split(",").index("v2_y")
        for i in range(h, len(lines)):
            parts = lines[i].split(",")
            del parts[k]
            lines[i] = ",".join(parts)

    def nan(lines, h):
        parts = lines[h + 40].split(",")
        parts[10] = "nan"
        lines[h + 40] = ",".join(parts)

    def millimetres(lines, h):
        cols = lines[h].split(",")
        for i in range(h + 1, len(lines)):
            parts = lines[i].split(",")
            for c in ("v4_x", "v4_y", "v4_z"):
                parts[cols.index(c)] = str(1000 * float(parts[cols.index(c)]))
            lines[i] = ",".join(parts)

    def short(lines, h):
        del lines[h + 80 :]

    log = recorded / "log.csv"
    cases = {
        "no_column": (no_column, "lacks column.*v2_y"),
        "nan": (nan, r"NaN or infinite pose samples \(rows 40"),
        "millimetres": (millimetres, "metres"),
        "short": (short, r"hold\(s\).*at least 3"),
    }
    for name, (fn, message) in cases.items():
        bad = bad_copy(log, tmp_path / f"{name}.csv", fn)
        assert status(["identify", str(bad), "--out", str(out)]) == 2, name
        err = capsys.readouterr().err
        assert __import__("re").search(message, err), (name, err)
        assert not out.exists()
    # NaN rows can be dropped on purpose
    bad = bad_copy(log, tmp_path / "dropout.csv", nan)
    assert main(["identify", str(bad), "--drop-nan", "--out", str(out)]) == 0 and out.exists()
    # another layout's hardware file
    other = ["excite", "--env", "UltraSpine/BendTwist-v3", "--hardware", str(recorded / "robot.json")]
    assert status(other + ["--out", str(tmp_path / "x.csv")]) == 2
    assert "layout 'columns'" in capsys.readouterr().err and not (tmp_path / "x.csv").exists()
    assert status(["identify", "missing.csv"]) == 2
    # a log of another robot's layout
    assert status(["identify", str(log), "--env", "UltraSpine/BendTwist-v3", "--out", str(out)]) == 2
    assert "recorded on layout 'columns', this env has layout 'bend_twist'" in capsys.readouterr().err


def test_a_minari_dataset_of_the_excitation_is_identified(recorded, tmp_path):
    pytest.importorskip("minari")
    name = "ultra-spine/bend-v3-excite-v0"
    args = ["excite", "--hardware", str(recorded / "robot.json"), "--seconds", "20", "--dataset", name]
    assert main(args + ["--path", str(tmp_path)]) == 0
    out = tmp_path / "identified.json"
    assert main(["identify", name, "--path", str(tmp_path), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["identification"]["holds"] == 5
