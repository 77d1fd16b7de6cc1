"""The occupancy grids' update rule worked by hand, their bounds, OctoMap output and the
critical distance."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from skysense.inference.config import GridConfig
from skysense.inference.critical import critical_distance
from skysense.inference.grid import (
    FREE,
    OCCLUDED,
    OCCUPIED,
    UNKNOWN,
    OccupancyGrid,
    grid2d_states,
    write_octomap,
)

CFG = GridConfig()


def _pts(cell: tuple[int, int, int], n: int) -> np.ndarray:
    """n points inside the 300 m cell with integer key ``cell``."""
    return (np.asarray(cell, float) + 0.5) * 300.0 + np.linspace(-100, 100, n)[:, None]


def test_update_rule_by_hand() -> None:
    g = OccupancyGrid(CFG, 3)
    # update 1: 10 points in A -> p_new 0.5 -> 0.125; 40 points in B -> p_new 1 -> 0.25
    g.update(np.concatenate([_pts((10, 0, -5), 10), _pts((12, 1, -5), 40)]))
    p = dict(zip(map(tuple, g.keys), g.p, strict=True))
    assert p[(10, 0, -5)] == pytest.approx(0.125) and p[(12, 1, -5)] == pytest.approx(0.25)
    # update 2: only B again (20 points) -> 0.5; A decays -> 0.09375
    g.update(_pts((12, 1, -5), 20))
    p = dict(zip(map(tuple, g.keys), g.p, strict=True))
    assert p[(10, 0, -5)] == pytest.approx(0.125 * 0.75) and p[(12, 1, -5)] == pytest.approx(0.5)
    assert len(g.occupied()[0]) == 0  # 0.5 is not above 0.5
    # updates 3-6: B saturates at 1
    for _ in range(4):
        g.update(_pts((12, 1, -5), 25))
    keys, probs = g.occupied()
    assert keys.tolist() == [[12, 1, -5]] and probs[0] == pytest.approx(1.0)
    # an empty update decays everything
    g.update(np.zeros((0, 3)))
    assert dict(zip(map(tuple, g.keys), g.p, strict=True))[(12, 1, -5)] == pytest.approx(0.75)


def test_decay_only_where_visible_and_bounded_memory() -> None:
    g = OccupancyGrid(CFG, 3)
    for _ in range(3):
        g.update(np.concatenate([_pts((5, 0, 0), 20), _pts((-5, 0, 0), 20)]))
    # cells north of 0 are "visible", south not
    g.update(np.zeros((0, 3)), decays=lambda c: c[:, 0] > 0)
    p = dict(zip(map(tuple, g.keys), g.p, strict=True))
    assert p[(5, 0, 0)] == pytest.approx(0.75 * 0.75) and p[(-5, 0, 0)] == pytest.approx(0.75)
    # cells decay below min_p and are dropped: a long flight without clouds leaves nothing
    for _ in range(40):
        g.update(np.zeros((0, 3)))
    assert len(g) == 0
    # cells beyond extent_m from the aircraft are dropped even when nothing decays
    g.update(
        _pts((5, 0, 0), 20),
        decays=lambda c: np.zeros(len(c), bool),
        aircraft_ne=np.array([0.0, 0.0]),
    )
    assert len(g) == 1
    g.update(
        np.zeros((0, 3)),
        decays=lambda c: np.zeros(len(c), bool),
        aircraft_ne=np.array([40000.0, 0.0]),
    )
    assert len(g) == 0


def test_2d_states_free_occluded_occupied() -> None:
    g = OccupancyGrid(CFG, 2)
    for _ in range(3):
        g.update(_pts((10, 0, 0), 30)[:, :2])  # a cloud 3.15 km north
    prob, k0 = g.dense_window(np.array([0.0, 0.0]), 6000.0)
    st = grid2d_states(
        prob, k0, 300.0, np.array([0.0, 0.0]), 0.0, math.radians(60), 20000.0, 0.5, True
    )

    def at(n: int, e: int) -> int:
        return int(st[n - k0[0], e - k0[1]])

    assert at(10, 0) == OCCUPIED
    assert at(15, 0) == OCCLUDED  # behind the cloud
    assert at(5, 0) == FREE and at(15, 5) == FREE  # in view, before the cloud / beside its shadow
    assert at(-5, 0) == UNKNOWN and at(0, 15) == UNKNOWN  # behind the aircraft / outside the view
    plain = grid2d_states(
        prob, k0, 300.0, np.array([0.0, 0.0]), 0.0, math.radians(60), 20000.0, 0.5, False
    )
    assert set(np.unique(plain)) == {UNKNOWN, OCCUPIED}


def test_octomap_files_round_trip(tmp_path: Path) -> None:
    octomap = pytest.importorskip("octomap")
    keys = np.array([[10, 0, -5], [12, 1, -5], [-3, 4, 2]])
    probs = np.array([0.9, 0.6, 0.2])
    assert write_octomap(keys, probs, 300.0, str(tmp_path / "g.bt"), str(tmp_path / "g.ot"))
    tree = octomap.OcTree(0.1)
    assert tree.readBinary(str(tmp_path / "g.bt").encode())
    assert tree.getResolution() == pytest.approx(300.0)
    # ENU: east, north, up = (e, n, -d) of the NED cell centre
    c = (keys[0] + 0.5) * 300.0
    node = tree.search(np.array([c[1], c[0], -c[2]]))
    assert tree.isNodeOccupied(node)
    c = (keys[2] + 0.5) * 300.0
    assert not tree.isNodeOccupied(tree.search(np.array([c[1], c[0], -c[2]])))


def test_octomap_ot_keeps_each_cells_probability(tmp_path: Path) -> None:
    """grid.ot is read back and every cell's probability compared (.bt keeps only 0/1)."""
    octomap = pytest.importorskip("octomap")
    keys = np.array([[10, 0, -5], [12, 1, -5], [-3, 4, 2], [0, 0, 0]])
    probs = np.array([0.9, 0.6, 0.2, 0.35])
    assert write_octomap(keys, probs, 300.0, str(tmp_path / "g.bt"), str(tmp_path / "g.ot"))
    tree = octomap.OcTree.read(str(tmp_path / "g.ot").encode())
    assert tree.getResolution() == pytest.approx(300.0)
    for k, p in zip(keys, probs, strict=True):
        c = (k + 0.5) * 300.0
        node = tree.search(np.array([c[1], c[0], -c[2]]))  # ENU
        assert node.getOccupancy() == pytest.approx(p, abs=1e-6)


@pytest.mark.parametrize(
    ("speed", "legal", "paper"), [(70, 0.0, 980.22), (70, 1500.0, 2480.22), (250, 1500.0, 5171.89)]
)
def test_critical_distance_matches_the_paper(speed: float, legal: float, paper: float) -> None:
    assert critical_distance(speed, legal_distance_m=legal) == pytest.approx(paper, abs=1.5)


def test_critical_distance_grows_with_speed_and_shrinks_with_bank() -> None:
    assert critical_distance(120) > critical_distance(70)
    assert critical_distance(70, max_bank_deg=45) < critical_distance(70)
    assert critical_distance(0, cloud_diameter_m=1000) == pytest.approx(500.0)


def test_a_refused_octomap_write_raises_and_keeps_the_old_files(tmp_path: Path, monkeypatch):
    """OctoMap's own file writer only printed a warning on a full disk; the bytes now go
    through core.files, so the run stops with one WriteError and grid.bt stays whole."""
    import errno
    import os

    from skysense.core.errors import WriteError

    pytest.importorskip("octomap")
    keys, probs = np.array([[10, 0, -5]]), np.array([0.9])
    bt, ot = tmp_path / "g.bt", tmp_path / "g.ot"
    assert write_octomap(keys, probs, 300.0, str(bt), str(ot))
    before = bt.read_bytes(), ot.read_bytes()

    def full(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(WriteError, match="no space left"):
        write_octomap(np.array([[1, 2, 3]]), np.array([0.8]), 300.0, str(bt), str(ot))
    assert (bt.read_bytes(), ot.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.bt", "g.ot"]


def test_unique_rows_packs_keys_and_keeps_numpys_order() -> None:
    from skysense.inference.grid import unique_rows

    keys = np.array([[1, -2, 0], [0, 5, 5], [1, -2, 0], [-3, 0, 1]])
    rows, where = unique_rows(keys)
    assert rows.tolist() == [[-3, 0, 1], [0, 5, 5], [1, -2, 0]]  # lexicographic
    assert where.tolist() == [2, 1, 2, 0]
    rng = np.random.default_rng(4)
    for dims in (2, 3):
        k = rng.integers(-60, 60, (5000, dims))
        k[0, 0] = 1 << 40  # beyond the packable range: NumPy's own unique, same answer
        for sample in (k, k[1:]):
            ref, inv = np.unique(sample, axis=0, return_inverse=True)
            got, where = unique_rows(sample)
            assert np.array_equal(got, ref) and np.array_equal(where, inv.reshape(-1))
