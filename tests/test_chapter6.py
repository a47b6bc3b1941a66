"""Chapter 6: MFAC in the closed speed loop, controller x scenario batches, the
direct / reverse / switching classifier, and the chapter-6 experiments end to end.

Short swims (3-segment fins, dt 5 ms) so each closed-loop configuration compiles once."""
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from quick_runs import check_quick_outputs, run_quick

from fishjax import units
from fishjax.control.mfac import MFACParams, decode_ch6, mfac_init
from fishjax.experiments.chapter6.response import classify_response, speed_frequency_curve
from fishjax.experiments.chapter6.speed_control import run_controllers, scenario_fish
from fishjax.loops.speed import track

pytestmark = pytest.mark.slow  # quick experiments: the fast tier (-m 'not slow') leaves them out

CM = units.CM
DT, SEGS = 5e-3, 3


def test_classify_synthetic_curves():
    f = np.linspace(0.5, 3.5, 13)
    assert classify_response(f, f**0.5)["kind"] == "direct"
    assert classify_response(f, 4 - f)["kind"] == "reverse"
    hump = classify_response(f, -(f - 2.0) ** 2)
    assert hump["kind"] == "switching" and abs(hump["switch_frequencies"][0] - 2.0) < 0.3
    wiggle = f + 0.01 * np.sin(40 * f)  # 1 % noise on a rising curve: still direct
    assert classify_response(f, wiggle)["kind"] == "direct"
    back = classify_response(f, np.sin(2 * f))  # rise, fall, rise: two switches
    assert back["kind"] == "switching" and len(back["switch_frequencies"]) == 2
    with pytest.raises(ValueError, match="increasing"):
        classify_response(f[::-1], f)
    with pytest.raises(ValueError, match="finite"):
        classify_response(f, np.where(f > 2, np.nan, f))


def test_flexible_fin_is_switching_stiff_fin_direct():
    """The speed-vs-frequency curve of a very flexible fin (400 % = 0.75 GPa) peaks and
    falls (switching); a stiff one (50 % = 6 GPa) rises throughout (direct-acting).
    5 segments: the 3-segment fin smooths the dip below the 5 % significance level."""
    freqs = np.linspace(0.25, 3.5, 8)  # the 6.6 quick grid: one compilation for both
    kinds = {}
    for flex in (400.0, 50.0):
        fish = jax.tree.map(lambda x: x[0], scenario_fish(flex, 100.0, 5))
        v = speed_frequency_curve(fish, freqs, units.deg(20.0), duration=6.0, window_start=3.0, dt=2e-3)
        kinds[flex] = classify_response(freqs, v)
    assert kinds[400.0]["kind"] == "switching", kinds
    assert kinds[50.0]["kind"] == "direct", kinds


def _constant(t, args):
    return args


@pytest.fixture(scope="module")
def mfac_batch():
    """Two controllers (typical, and a decoded gene vector) x two fins (default, 150 % flexibility)."""
    genes = jnp.array([[0.5, 0.3, 0.3, 0.4, 0.3]])
    params = jax.tree.map(lambda *x: jnp.concatenate(x), jax.tree.map(lambda x: x[None], MFACParams.typical()),
                          decode_ch6(genes))
    state = jax.vmap(lambda p: mfac_init(jax.random.key(3), p))(params)
    return params, state, run_controllers(params, state, [(100, 100), (150, 100)], "ch6", 12.0, dt=DT, segments=SEGS)


def test_controllers_x_scenarios_equal_members(mfac_batch):
    params, state, out = mfac_batch
    from fishjax.experiments.chapter6.speed_control import REFERENCES

    for c in range(2):
        for s, flex in enumerate((100.0, 150.0)):
            fish = jax.tree.map(lambda x: x[0], scenario_fish(flex, 100.0, SEGS))
            one = track(fish, jax.tree.map(lambda x, c=c: x[c], params), jax.tree.map(lambda x, c=c: x[c], state),
                        REFERENCES["ch6"], 12.0, dt=DT)
            np.testing.assert_allclose(float(one["mae"]), out["mae"][c, s], rtol=1e-4)
            np.testing.assert_allclose(np.asarray(one["record"]["u"]), out["record"]["u"][c, s], rtol=1e-4, atol=1e-6)


def test_mfac_tracks_constant_reference():
    """Typical MFAC holds 10 cm/s on the default fin within a few percent after settling."""
    fish = jax.tree.map(lambda x: x[0], scenario_fish(100.0, 100.0, SEGS))
    p = MFACParams.typical()
    out = track(fish, p, mfac_init(jax.random.key(0), p), _constant, 20.0, reference_args=10 * CM, dt=DT,
                window_start=12.0)
    assert bool(out["feasible"])
    assert float(out["mae"]) < 0.05 * 10 * CM, float(out["mae"]) / CM
    u = np.asarray(out["record"]["u"])
    assert 0.5 < u[-40:].mean() < 3.5  # it settles to a real tail frequency


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    # "-quick" directories: 6.7 finds the 6.2 / 6.3 controllers as a user's quick runs would
    return run_quick(tmp_path_factory.mktemp("ch6"), ("6.2", "6.3", "6.7", "6.6"), suffix="-quick")


@pytest.mark.parametrize("eid", ["6.2", "6.3", "6.7", "6.6"])
def test_quick_runs_write_outputs(quick_results, eid):
    d = quick_results / f"{eid}-quick"
    check_quick_outputs(d, eid)
    if eid in ("6.2", "6.3"):
        c = json.loads((d / "controller.json").read_text())
        assert len(c["genes"]) == 5 and all(0 <= g <= 1 for g in c["genes"])


def test_damage_adaptive_beats_frozen(quick_results):
    """After the fin is cut and softened, the evolved 9-evaluation MFAC (read from the 6.3
    quick run) keeps tracking better than the same network with learning switched off at
    the damage (it had adapted to the intact fin until then)."""
    s = json.loads((quick_results / "6.7-quick" / "summary.json").read_text())
    assert "read from" in s["controllers"]["nine"]
    table = {r["controller"]: r for r in s["table"]}
    adaptive = table["9-evaluation MFAC (6.3)"]["mae_after_cm_s"]
    frozen = table["same, learning off at the damage"]["mae_after_cm_s"]
    assert adaptive < 0.8 * frozen, (adaptive, frozen)
    assert adaptive < 1.5  # cm/s on a 0-13 cm/s reference


def test_anti_windup_removes_the_repetition_failure():
    """A fast-learning MFAC (the kind the 9-evaluation DE found: T_s 5 ms, eta 2.5, N 2)
    winds up while u sits at 0 Hz during the final deceleration of the chapter-6 reference
    and then fails the repetition; skipping updates while saturated (anti_windup) keeps the
    second 60 s as good as the first, and changes nothing before the saturation."""
    from fishjax.experiments.chapter6.speed_control import mae_halves

    ps = [MFACParams.create(k_c=0.81, e_b=0.073, eta=2.5, n_inputs=2, t_out=0.005, anti_windup=a)
          for a in (False, True)]
    params = jax.tree.map(lambda *x: jnp.stack(x), *ps)
    state = jax.vmap(lambda p: mfac_init(jax.random.key(0), p))(params)
    out = run_controllers(params, state, [(100, 100)], "ch6_repeated", 120.0, dt=DT, segments=SEGS)
    (first, second), (first_aw, second_aw) = (
        mae_halves({k: v[i, 0] for k, v in out["record"].items()}, 60.0) for i in range(2))
    assert second > 5 * first, (first, second)  # wound up
    assert second_aw < 1.5 * first_aw, (first_aw, second_aw)
    assert abs(first_aw - first) < 0.05 * first  # identical until the saturation
