"""Chapter-3 experiments 3.1, 3.3, 3.4, 3.6-3.9: quick end-to-end runs, gene tables, and
the chapter's robust trend -- co-evolving control and morphology beats evolving either
alone. One quick simulation config for all, so each controller type compiles once."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from quick_runs import check_quick_outputs

from fishjax import experiments
from fishjax.design import evaluate_designs
from fishjax.experiments import chapter3 as c3
from fishjax.search.operators import single_point_crossover

pytestmark = pytest.mark.slow  # quick experiments: the fast tier (-m 'not slow') leaves them out

IDS = ["3.1", "3.3", "3.4", "3.6", "3.7", "3.8", "3.9"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("chapter3")
    return {eid: (experiments.run_experiment(eid, root / eid, quick=True, seed=0, progress=False), root / eid)
            for eid in IDS}


@pytest.mark.parametrize("eid", IDS)
def test_quick_run_writes_its_files(results, eid):
    s, d = results[eid]
    check_quick_outputs(d, eid)
    with np.load(d / "data.npz") as z:
        assert z.files and all(np.size(z[k]) for k in z.files)


def test_coevolution_beats_either_factor_alone(results):
    """3.7's co-evolved sinusoid + spring outswims the fixed-spring control grid and the
    fixed-control spring grid (direct comparison), and the GA-evolved single factors of
    3.3 (E only) and 3.6 (control only) at the same quick budget."""
    co = results["3.7"][0]
    best = co["best_speed_cm_s"]["sinusoid"]
    assert best > co["control_only_cm_s"] > 0 and best > co["morphology_only_cm_s"] > 0
    assert best > max(results["3.6"][0]["sinusoid"]["speed_cm_s"])
    assert best > max(results["3.3"][0]["best_speed_cm_s"])


def test_anchored_model_has_interior_optimum(results):
    s, d = results["3.1"]
    with np.load(d / "data.npz") as z:
        v = z["speed_cm_s"]
    k = int(np.argmax(v))
    # a peak near 0.8 GPa above both ends (model revision 3, quick: 4.61 at 0.85 GPa vs 0.93 and 4.21 cm/s;
    # the stiff end rises again under the 1.79 rad/s servo)
    assert 0 < k < len(v) - 1 and v[k] > 1.05 * max(v[0], v[-1])


def test_reswim_reproduces_search_fitness(results):
    """Re-swimming each run's best genome (padded to the search's batch) gives the
    fitness the GA recorded: single swim (3.8) and two swims per genome (3.9)."""
    with np.load(results["3.8"][1] / "data.npz") as z:
        np.testing.assert_allclose(z["reswim_angular_velocity_rad_s"], z["angular_velocity_rad_s"], rtol=1e-5)
    with np.load(results["3.9"][1] / "data.npz") as z:
        np.testing.assert_allclose(z["speed_cm_s"] / 100 * z["angular_velocity_rad_s"], z["fitness"], rtol=1e-4)


def test_turning_and_shape_outputs_are_physical(results):
    t = results["3.8"][0]["best"]
    assert t["angular_velocity_rad_s"] > 0 and 0 < t["turning_radius_cm"] < 100
    assert 0 <= t["spring_n_m"] <= c3.SPRING_MAX and 0 <= t["frequency_hz"] <= 20
    b = results["3.4"][0]["best"]
    assert 4.0 - 1e-4 <= b["length_cm"] <= 14.0 + 1e-4 and b["length_cm"] * b["height_cm"] == pytest.approx(20.0, rel=1e-4)


def test_gene_tables_match_section_3_1_3():
    hi = lambda space: {k: float(v) for k, v in space.decode(jnp.ones(space.size)).items()}
    assert hi(c3.TURNING_SINUSOID_GENES) == pytest.approx({"amplitude": np.deg2rad(720), "frequency": 20.0,
                                                          "bias": np.deg2rad(720)})
    assert hi(c3.SPRING_GENES) == pytest.approx({"spring": 1.8e-2})
    assert hi(c3.MNO_GENES) == pytest.approx(dict(a=10.0, b=10.0, c=10.0, tau=10.0, T=10.0))
    lo = c3.MNO_GENES.decode(jnp.zeros(5))
    assert float(lo["a"]) == 0.0 and float(lo["tau"]) == pytest.approx(c3.TIME_CONSTANT_MIN)
    dual = c3.join(c3.SINUSOID_GENES, c3.SPRING_GENES, prefixes=["swim_", ""])
    assert dual.names == ("swim_amplitude", "swim_frequency", "spring")
    with pytest.raises(ValueError, match="prefixes"):
        c3.join(c3.SINUSOID_GENES, prefixes=["a", "b"])
    with pytest.raises(ValueError, match="unique"):
        c3.join(c3.SPRING_GENES, c3.SPRING_GENES)
    with pytest.raises(ValueError, match="pad_to"):
        evaluate_designs(c3.SPRING_GENES, None, np.zeros((1, 1)), duration=1.0, window_start=0.0, pad_to=0)


def test_single_point_crossover_takes_a_prefix_and_a_suffix():
    """3.4's GA operator: every child is a[:cut] + b[cut:] with 1 <= cut <= D-1."""
    a, b = jnp.zeros((200, 4)), jnp.ones((200, 4))
    child = np.asarray(single_point_crossover(jax.random.key(0), a, b, 1.0))
    cuts = (child == 0).sum(1)
    assert np.all(np.diff(child, axis=1) >= 0)  # zeros then ones
    assert set(cuts.tolist()) == {1, 2, 3}
    same = np.asarray(single_point_crossover(jax.random.key(0), a, b, 0.0))
    assert np.all(same == 0)
