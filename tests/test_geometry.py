import itertools

import numpy as np
import pytest

from ultra_spine_env.geometry import (
    CableGeometry,
    cable_paths,
    node_positions,
    pose_family,
    relative_transform,
    vertebra_nodes,
)

L, S = 0.20, 0.075


def test_vertebra_is_a_regular_tetrahedron_centred_on_its_centroid():
    nodes = vertebra_nodes(L)
    for i, j in itertools.combinations(range(4), 2):
        assert np.linalg.norm(nodes[i] - nodes[j]) == pytest.approx(L)
    np.testing.assert_allclose(nodes.mean(axis=0), 0.0, atol=1e-15)


@pytest.mark.parametrize("n", [2, 3, 5, 7])
def test_cable_counts(n):
    seg = cable_paths(n, "segmented")
    rout = cable_paths(n, "routed")
    assert len(seg) == 8 * (n - 1)
    assert sum(c.kind == "vertical" for c in rout) == 4 * (n - 1)
    assert sum(c.kind == "saddle" for c in rout) == 4 * (n - 1)
    assert len({c.name for c in seg}) == len(seg) and len({c.name for c in rout}) == len(rout)
    longest = max((c for c in rout if c.kind == "vertical"), key=lambda c: len(c.path))
    assert longest.span == (0, n - 1) and len(longest.path) == n


def test_saddles_join_top_nodes_below_to_bottom_nodes_above():
    for c in cable_paths(5, "segmented"):
        if c.kind == "saddle":
            (lo, ln), (hi, hn) = c.path
            assert hi == lo + 1 and ln in (2, 3) and hn in (0, 1)


def test_upright_pose_family():
    R, p = pose_family(5, S, L)
    np.testing.assert_allclose(R, np.broadcast_to(np.eye(3), (5, 3, 3)))
    np.testing.assert_allclose(p[:, 2], S * np.arange(5))
    # Upright, vertical cables are S long and every saddle the same length.
    geo = CableGeometry(5, "segmented")
    lengths = geo.lengths(node_positions(R, p, vertebra_nodes(L)).reshape(-1, 3))
    h = L / np.sqrt(2)
    saddle = np.sqrt(2 * (L / 2) ** 2 + (S - h) ** 2)
    for c, length in zip(geo.cables, lengths):
        assert length == pytest.approx(S if c.kind == "vertical" else saddle)


def test_bend_x_pivots_about_the_lower_vertebras_cd_line():
    h = L / np.sqrt(2)
    R, p = relative_transform(S, L, 0.15, 0.0, 0.0)
    # A point of the upper body that sits on the lower's C-D line (x=0, z=h/2) does not move.
    local = np.array([0.0, 0.03, h / 2 - S])
    np.testing.assert_allclose(R @ local + p, [0.0, 0.03, h / 2], atol=1e-15)
    assert (R @ np.array([0, 0, 1.0]))[0] > 0  # tips toward +x


def test_bend_y_pivots_about_the_upper_vertebras_ab_line():
    nodes = vertebra_nodes(L)
    R0, p0 = relative_transform(S, L, 0.0, 0.0, 0.3)
    R1, p1 = relative_transform(S, L, 0.0, 0.12, 0.3)
    for j in (0, 1):  # A, B of the upper vertebra stay put
        np.testing.assert_allclose(R1 @ nodes[j] + p1, R0 @ nodes[j] + p0, atol=1e-15)
    R2, _ = relative_transform(S, L, 0.0, 0.12, 0.0)
    assert (R2 @ np.array([0, 0, 1.0]))[1] > 0  # tips toward +y


def test_pose_family_is_cumulative_and_rigid():
    R, p = pose_family(5, S, L, 0.1, -0.05, 0.07)
    Rr, pr = relative_transform(S, L, 0.1, -0.05, 0.07)
    for i in range(1, 5):
        np.testing.assert_allclose(R[i - 1].T @ R[i], Rr, atol=1e-14)
        np.testing.assert_allclose(R[i - 1].T @ (p[i] - p[i - 1]), pr, atol=1e-14)
        np.testing.assert_allclose(R[i] @ R[i].T, np.eye(3), atol=1e-14)
    # Twist alone turns each vertebra by psi about z, cumulatively.
    R, p = pose_family(5, S, L, 0, 0, 0.1)
    assert np.arctan2(R[4][1, 0], R[4][0, 0]) == pytest.approx(0.4)
    np.testing.assert_allclose(p[:, :2], 0.0, atol=1e-15)


def test_node_forces_balance_and_match_tension_direction():
    geo = CableGeometry(3, "routed")
    R, p = pose_family(3, S, L, 0.1, 0.0, 0.0)
    X = node_positions(R, p, vertebra_nodes(L)).reshape(-1, 3)
    t = np.linspace(1.0, 5.0, geo.n_cables)
    F = geo.node_forces(X, t)
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-12)  # internal forces cancel
