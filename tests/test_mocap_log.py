"""The recorded log's table: what it holds, and bad data named before anything is identified."""

import numpy as np
import pytest

from ultra_spine_agents.identify.fit import find_holds, sway_fit
from ultra_spine_agents.identify.mocap import LAB_MOCAP, LogError, MocapLog, read_table, write_table

SPINDLES = ("column_A", "column_B", "column_C", "column_D")
ROBOT = {"spine": "paper", "cable_model": "routed", "layout": "columns"}


def make_log(T: int = 200, vertebrae=(1, 2, 3, 4), holds: int = 4) -> MocapLog:
    """Spindles still in `holds` runs of T/holds samples at 50 Hz, vertebrae upright 75 mm apart, with lab noise."""
    t = np.arange(T) * 0.02
    phi = np.repeat(np.linspace(0.0, 0.6, holds), T // holds)[:, None] * np.array([1.0, -1.0, 0.5, -0.5])
    poses = np.zeros((T, len(vertebrae), 7))
    poses[..., 2] = 0.075 * np.array(vertebrae)
    poses[..., 3] = 1.0
    poses = LAB_MOCAP.apply(poses, np.random.default_rng(0))
    return MocapLog(t, phi, tuple(vertebrae), poses, 0.1 * np.ones((T, 4)), SPINDLES, dict(ROBOT), "synthetic")


def read(path):
    return read_table(path, SPINDLES, 5, np.array([[-1.5, 1.5]] * 4))


def test_a_table_round_trips(tmp_path):
    log = make_log()
    write_table(log, tmp_path / "log.csv")
    back = read(tmp_path / "log.csv")
    assert back.vertebrae == (1, 2, 3, 4) and back.robot == ROBOT
    np.testing.assert_allclose(back.poses, log.poses, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(back.commands, log.commands)
    assert back.rate == pytest.approx(50.0)


def test_the_top_vertebra_alone_is_a_log(tmp_path):
    write_table(make_log(vertebrae=(4,)), tmp_path / "tip.csv")
    assert read(tmp_path / "tip.csv").vertebrae == (4,)


def edit(tmp_path, fn) -> str:
    write_table(make_log(), tmp_path / "log.csv")
    lines = (tmp_path / "log.csv").read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    fn(lines, header)
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    return tmp_path / "bad.csv"


def _drop_column(lines, h, name):
    cols = lines[h].split(",")
    k = cols.index(name)
    for i in range(h, len(lines)):
        parts = lines[i].split(",")
        del parts[k]
        lines[i] = ",".join(parts)


def _set(lines, h, row, name, value):
    cols = lines[h].split(",")
    parts = lines[h + 1 + row].split(",")
    parts[cols.index(name)] = value
    lines[h + 1 + row] = ",".join(parts)


def test_a_missing_column_is_named(tmp_path):
    with pytest.raises(LogError, match="missing column.*spindle_column_C"):
        read(edit(tmp_path, lambda lines, h: _drop_column(lines, h, "spindle_column_C")))
    with pytest.raises(LogError, match="vertebra 2's pose lacks column.*v2_qz"):
        read(edit(tmp_path, lambda lines, h: _drop_column(lines, h, "v2_qz")))


def test_nan_samples_are_named_with_their_rows_and_columns(tmp_path):
    def nan(lines, h):
        _set(lines, h, 4, "v3_x", "nan")
        _set(lines, h, 9, "v3_x", "")

    with pytest.raises(LogError, match=r"2 row\(s\) with NaN.*rows 5, 10; columns v3_x"):
        read(edit(tmp_path, nan))


def test_units_that_cannot_be_right_are_named(tmp_path):
    with pytest.raises(LogError, match="vertebra 4 is 10 m from the base at row 3.*metres"):
        read(edit(tmp_path, lambda lines, h: _set(lines, h, 2, "v4_z", "10")))
    with pytest.raises(LogError, match="quaternion at row 2 has norm 2"):
        read(edit(tmp_path, lambda lines, h: _set(lines, h, 1, "v1_qw", "2")))
    with pytest.raises(LogError, match="spindle column_A is at 90 at row 1.*radians"):
        read(edit(tmp_path, lambda lines, h: _set(lines, h, 0, "spindle_column_A", "90")))
    with pytest.raises(LogError, match="time does not increase at row 6"):
        read(edit(tmp_path, lambda lines, h: _set(lines, h, 6, "time", "0.01")))


def test_a_log_too_short_to_identify_anything_is_named(tmp_path):
    with pytest.raises(LogError, match="1 sample"):
        MocapLog(np.zeros(1), np.zeros((1, 4)), (4,), np.zeros((1, 1, 7))).check()
    with pytest.raises(LogError, match=r"1 hold\(s\).*at least 3"):
        find_holds(make_log(T=60, holds=1))
    assert len(find_holds(make_log())) == 4


def test_the_sway_fit_finds_the_rest_value_under_a_lightly_damped_sway():
    rng = np.random.default_rng(1)
    n, sd = 45, 5e-5
    tau = np.arange(n) * 0.02  # a hold of 0.9 s at 50 Hz
    rest = np.array([0.01, -0.02, 0.2])
    w = 2 * np.pi * 1.6  # a sway mode of 1.6 Hz, damped at 4.5 %
    sway = 1e-3 * np.exp(-0.045 * w * tau) * np.cos(w * tau + 2.0)
    Y = rest + sway[:, None] * np.array([1.0, 0.5, 0.2]) + rng.normal(0.0, sd, (n, 3))
    c, factor, modes = sway_fit(tau, Y, np.full(3, sd))
    assert modes >= 1
    assert np.max(np.abs(c - rest)) < 3 * sd * np.sqrt(factor)  # within its noise
    assert np.max(np.abs(Y.mean(axis=0) - rest)) > 10 * sd / np.sqrt(n)  # the plain mean keeps a part of the sway
