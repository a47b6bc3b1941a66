"""Chapter 4: quick end-to-end runs of 4.1-4.3, the speed-efficiency trade-off, constraints.

Every simulation here uses the quick config and batches of exactly the quick population on
device 0 (as inside the search callback), so the simulator compiles once for the module.
"""

import numpy as np
import pytest
from quick_runs import check_quick_outputs, run_quick

from fishjax import experiments
from fishjax.experiments.chapter4 import e4_1
from fishjax.units import CM, GPA

QUICK = experiments.get("4.1").quick
N = QUICK["population"] * QUICK["runs"]  # members per simulator call in the quick search


def _swim(**genes):
    """Objectives and constraints of designs (SI genes), through the quick search's own
    Problem and padded to N members, so the simulator call reuses its compilation."""
    n = len(next(iter(genes.values())))
    assert n <= N
    genomes = e4_1.TABLE_4_1.encode({k: np.resize(np.asarray(v, float), N) for k, v in genes.items()})
    assert np.all((np.asarray(genomes) >= -1e-6) & (np.asarray(genomes) <= 1 + 1e-6))
    f, g = e4_1.problem(QUICK).evaluate(np.clip(np.asarray(genomes), 0, 1))
    return np.asarray(f, float)[:n], np.asarray(g, float)[:n]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run_quick(tmp_path_factory.mktemp("ch4"), ("4.1", "4.2", "4.3"))


@pytest.mark.parametrize("eid", ["4.1", "4.2", "4.3"])
def test_quick_run_outputs(results, eid):
    d = results / eid
    s = check_quick_outputs(d, eid)
    if eid == "4.1":
        with np.load(d / "data.npz") as z:
            f, feas = z["combined_objectives"], z["final_feasible"]
            assert len(f) >= 1 and feas.any()
            # the combined front is nondominated and sorted by speed: efficiency falls as speed rises
            assert np.all(np.diff(f[:, 0]) >= 0) and np.all(np.diff(f[:, 1]) <= 0)
            assert np.all(z["combined_constraints"] <= 0)  # front members are feasible
            assert z["history_objectives"].shape[:3] == (QUICK["generations"], QUICK["runs"], QUICK["population"])
            assert np.all(f[:, 1] > 0) and np.all(f[:, 1] < 1)  # efficiency is a fraction
    else:
        assert s["source"].startswith("4.1")  # 4.2 and 4.3 reuse 4.1's fronts, and record which run
        assert s["sources"]["4.1"]["id"] == "4.1" and len(s["sources"]["4.1"]["fingerprint"]) == 16


def test_fallback_runs_own_search(tmp_path):
    """Without a 4.1 sibling, 4.3 runs the NSGA-II itself (the compiled step is cached)."""
    s = experiments.run_experiment("4.3", tmp_path / "alone", quick=True, progress=False)
    assert s["source"] == "own run" and s["front_size"] >= 1


def test_speed_efficiency_tradeoff():
    """The prototype's 8 x 2.5 cm, 1.9 GPa fin at 0.5 rad, frequency 0.6-2 Hz: faster costs
    efficiency. The sweep's nondominated set has several designs over a wide speed range,
    its slow end clearly more efficient, and the power drawn rises with frequency."""
    freq = np.linspace(0.6, 2.0, N)
    f, g = _swim(amplitude=np.full(N, 0.5), frequency=freq, length=np.full(N, 8 * CM), height=np.full(N, 2.5 * CM),
                 modulus=np.full(N, 1.9 * GPA), damping=np.full(N, 3.8e-5))
    assert np.all(np.isfinite(f)) and np.all(g[:, 0] <= 0) and np.all(g[:, 2] <= 0)
    nd = e4_1.nondominated(f)
    front = f[nd][np.argsort(f[nd, 0])]
    assert len(front) >= 3
    assert front[-1, 0] > 1.5 * front[0, 0]  # a real speed range
    assert front[0, 1] > front[-1, 1] + 0.05  # the slow end is clearly more efficient
    assert np.argmax(f[:, 0]) != np.argmax(f[:, 1])
    # power / MAX_POWER grows with frequency (~f^3: 180x over the sweep); near 2 Hz, with the
    # lighter C_D of revision 3, the faster fish's power dips by 1 % at the last step
    rises = np.diff(g[:, 1]) > 0
    assert rises.mean() > 0.9 and g[-1, 1] + 1 > 50 * (g[0, 1] + 1), (rises, g[:, 1])


def test_aspect_constraint_reported_infeasible():
    """Eq. 4.1: a fin shorter than 3 x its height is swum (no exception) but infeasible."""
    L = np.array([6.0, 6.0, 9.0, 4.0]) * CM
    H = np.array([1.5, 2.5, 2.9, 2.0]) * CM  # ratios 4, 2.4, 3.1, 2
    f, g = _swim(amplitude=np.full(4, 0.3), frequency=np.full(4, 1.0), length=L, height=H,
                 modulus=np.full(4, 1.0 * GPA), damping=np.full(4, 1e-5))
    assert np.all(np.isfinite(f))
    np.testing.assert_allclose(g[:, 0], 3 * H / L - 1, rtol=1e-5, atol=1e-6)
    viol = g[:, 0] > 0
    assert viol.tolist() == [False, True, False, True]
    from fishjax.search.operators import violation
    cv = np.asarray(violation(g, len(g)))
    assert np.all(cv[viol] > 0)


def test_power_constraint_and_genes():
    """Eq. 4.2 bites for a hard-driven long fin and not for a gentle one; genes decode to Table 4.1."""
    f, g = _swim(amplitude=[0.5, 0.1], frequency=[3.0, 0.6], length=[15 * CM, 6 * CM], height=[5 * CM, 1.5 * CM],
                 modulus=[3 * GPA, 0.5 * GPA], damping=[1e-4, 1e-5])
    assert g[0, 1] > 0 and g[1, 1] < 0
    lo, hi = e4_1.decode_np(np.zeros(6)), e4_1.decode_np(np.ones(6))
    assert (lo["amplitude"], hi["amplitude"], lo["frequency"], hi["frequency"]) == pytest.approx((0.08, 0.5, 0.5, 3.0))
    assert (lo["length"], hi["length"], lo["height"], hi["height"]) == pytest.approx((0.03, 0.15, 0.01, 0.05))
    assert (lo["modulus"], hi["modulus"]) == pytest.approx((0.1e9, 3e9), rel=1e-6)
    assert (lo["damping"], hi["damping"]) == pytest.approx(e4_1.DAMPING_RANGE, rel=1e-5)
    p = experiments.get("4.1").full
    assert (p["runs"], p["population"], p["generations"], p["duration"], p["window_start"]) == (20, 200, 500, 10.0, 5.0)
