"""fishjax.search.hypervolume: exact in any number of objectives without moocore at run time;
moocore (the test extra) is the oracle on random fronts in 3 and 4 objectives."""
import sys

import numpy as np
import pytest

import fishjax.search as fs
from fishjax.search.hypervolume import _nondominated

moocore = pytest.importorskip("moocore")


def _oracle(pts, ref):
    """moocore's hypervolume of the rows strictly inside ``ref`` (0 for none)."""
    pts = np.asarray(pts, np.float64)
    inside = pts[np.all(pts < ref, axis=1) & ~np.isnan(pts).any(axis=1)]
    return float(moocore.hypervolume(inside, ref=ref)) if len(inside) else 0.0


def _messy(rng, n, m):
    """A front on the unit sphere's positive orthant, plus dominated points, duplicates,
    points beyond the reference (in one or every objective) and points on it."""
    front = np.abs(rng.normal(size=(n, m)))
    front /= np.linalg.norm(front, axis=1, keepdims=True)
    dominated = front[: n // 3] + rng.uniform(0.0, 0.3, (n // 3, m))
    beyond = rng.uniform(0.0, 1.0, (n // 5, m))
    beyond[np.arange(len(beyond)), rng.integers(0, m, len(beyond))] = rng.uniform(1.1, 2.0, len(beyond))
    on_ref = rng.uniform(0.0, 1.0, (3, m))
    on_ref[:, 0] = 1.1  # equal to the reference: no volume
    pts = np.concatenate([front, dominated, front[:5], beyond, rng.uniform(1.2, 3.0, (4, m)), on_ref])
    return pts[rng.permutation(len(pts))]


@pytest.mark.parametrize("m", [3, 4])
@pytest.mark.parametrize("seed", range(3))
def test_matches_moocore_on_random_fronts(m, seed):
    rng = np.random.default_rng(100 * m + seed)
    ref = np.full(m, 1.1)
    for n in (1, 2, 7, 40 if m == 4 else 120):
        pts = _messy(rng, n, m)
        np.testing.assert_allclose(fs.hypervolume(pts, ref), _oracle(pts, ref), rtol=1e-12, atol=1e-15)
    # uniform points in a box wider than the reference (most dominated, some beyond)
    pts = rng.uniform(0.0, 1.3, (150, m))
    np.testing.assert_allclose(fs.hypervolume(pts, ref), _oracle(pts, ref), rtol=1e-12)
    # an uneven reference point and float32 input, as the driver passes it
    ref2 = rng.uniform(0.8, 1.5, m)
    pts32 = rng.uniform(0.0, 1.2, (60, m)).astype(np.float32)
    np.testing.assert_allclose(fs.hypervolume(pts32, ref2), _oracle(pts32, ref2), rtol=1e-12)


def test_mask_nan_and_edge_cases():
    rng = np.random.default_rng(7)
    pts = rng.uniform(0.0, 1.0, (50, 3))
    ref = np.full(3, 1.1)
    mask = rng.random(50) < 0.6
    np.testing.assert_allclose(fs.hypervolume(pts, ref, mask), _oracle(pts[mask], ref), rtol=1e-12)
    with_nan = pts.copy()
    with_nan[::7, 1] = np.nan  # NaN rows contribute nothing
    np.testing.assert_allclose(fs.hypervolume(with_nan, ref), _oracle(with_nan, ref), rtol=1e-12)
    assert fs.hypervolume(pts, ref, np.zeros(50, bool)) == 0.0
    assert fs.hypervolume(np.full((4, 3), 2.0), ref) == 0.0
    assert fs.hypervolume(np.zeros((0, 4)), np.ones(4)) == 0.0
    assert fs.hypervolume([[0.5, 0.5, 0.5, 0.5]], np.ones(4)) == pytest.approx(0.5**4, rel=1e-15)
    assert fs.hypervolume([[0.2], [0.5], [1.5]], [1.0]) == pytest.approx(0.8)  # one objective
    # 2 objectives still go through the sort-and-sweep path
    p2 = rng.uniform(0.0, 1.2, (80, 2))
    np.testing.assert_allclose(fs.hypervolume(p2, [1.1, 1.1]), _oracle(p2, np.array([1.1, 1.1])), rtol=1e-12)
    with pytest.raises(ValueError, match="ref"):
        fs.hypervolume(pts, [1.0, 1.0])


def test_five_objectives_and_nondominated_filter():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.0, 1.0, (25, 5))
    np.testing.assert_allclose(fs.hypervolume(pts, np.full(5, 1.05)), _oracle(pts, np.full(5, 1.05)), rtol=1e-12)
    a = np.array([[0.1, 0.5, 0.5], [0.1, 0.5, 0.5], [0.2, 0.6, 0.5], [0.5, 0.1, 0.9], [0.5, 0.1, 0.9]])
    np.testing.assert_array_equal(_nondominated(a), [[0.1, 0.5, 0.5], [0.5, 0.1, 0.9]])


def test_needs_no_moocore(monkeypatch):
    """A plain install has no moocore: 3 and 4 objectives are computed without it."""
    monkeypatch.setitem(sys.modules, "moocore", None)  # any import of it now fails
    assert fs.hypervolume([[0.5, 0.5, 0.5]], [1.0, 1.0, 1.0]) == pytest.approx(0.125)
    assert fs.hypervolume([[0.5, 0.5, 0.5, 0.5], [0.25, 0.75, 0.5, 0.5]], [1.0] * 4) == pytest.approx(
        0.5**4 + 0.75 * 0.25 * 0.5 * 0.5 - 0.5 * 0.25 * 0.5 * 0.5)
