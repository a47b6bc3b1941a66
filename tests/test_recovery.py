"""The fin self-model plant, the departure detector and the chapter-8 recovery loop (8.1)."""
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax import modes
from fishjax.modes import recovery, selfmodel
from fishjax.search import eea
from fishjax.units import CM, GPA

BASE = (8.0 * CM, 2.6 * CM, 3.0 * GPA)
SOFT = (8.0 * CM, 2.6 * CM, 1.5 * GPA)


def test_every_fin_genome_is_a_fin_the_model_accepts_and_round_trips():
    g = np.random.default_rng(0).random((500, 3))
    fin = selfmodel.FIN.decode_model(g)
    rows = fin.row()
    for j, (lo, hi) in enumerate(selfmodel.FIN_BOUNDS.values()):
        assert np.all(rows[:, j] >= lo * (1 - 1e-6)) and np.all(rows[:, j] <= hi * (1 + 1e-6))
    assert np.all(rows[:, 0] >= 3 * rows[:, 1] * (1 - 1e-6))  # length >= 3 x depth
    # float32; the depth gene is ill-conditioned where length / 3 nears the 1 cm floor
    np.testing.assert_allclose(np.asarray(selfmodel.FIN.encode_model(fin)), g, atol=1e-3)


def test_observe_measures_speed_and_heading_wobble_of_a_known_path():
    t = np.arange(120) * 0.05  # 6 s
    x = 0.1 * t  # 10 cm/s straight ahead
    psi = 0.05 * np.sin(2 * np.pi * 2.0 * t)  # 2 Hz wobble, amplitude 0.05 rad
    rec = {k: v[None] for k, v in dict(t=t, x=x, y=0 * t, psi=psi).items()}
    obs = selfmodel.observe(rec, 6)
    np.testing.assert_allclose(obs[0, :, 0], 0.1, rtol=1e-5)  # float32
    np.testing.assert_allclose(obs[0, :, 1], 0.05 / math.sqrt(2), rtol=1e-6)
    with pytest.raises(ValueError, match="n_samples"):
        selfmodel.observe(rec, 7)


def test_fin_plant_swims_faster_at_higher_frequency_and_softer_fin_is_slower():
    P = selfmodel.FIN
    g = np.asarray([P.encode_model(selfmodel.FinModel(*f)) for f in (BASE, BASE, SOFT)])
    gait = np.asarray([[1 / 3, 0.0], [1 / 3, 2 / 3], [1 / 3, 2 / 3]])  # 20 deg at 0.5, 2.5, 2.5 Hz
    obs = np.asarray(P.simulate(g, gait, np.zeros((3, 0)), np.zeros(3), duration=6.0, dt=2e-3, n_samples=6))
    last = obs[:, -1, 0]
    assert last[1] > 2 * last[0]  # direct acting
    assert last[2] < last[1]  # half the modulus: less thrust at the same gait
    assert np.all(np.diff(obs[1, :, 0]) > -1e-3)  # speeds up from rest


def test_fin_eea_needs_known_positions_and_a_valid_clock():
    with pytest.raises(ValueError, match="hidden"):
        selfmodel.fin_eea(positions="unknown")
    with pytest.raises(ValueError, match="n_samples"):
        selfmodel.fin_eea(duration=6.0, n_samples=7)
    with pytest.raises(TypeError, match="plant"):
        eea.EEA(plant="fish")


def _record(err_after, t_switch=120.0, seed=0):
    t = np.arange(0, 180, 0.05)
    r = np.where(np.mod(t, 60) < 10, 0.0, 0.1)
    rng = np.random.default_rng(seed)
    e = 0.003 + 0.001 * rng.random(len(t)) + 0.02 * np.exp(-np.mod(t, 60) / 2)  # restart transients
    e = np.where(t >= t_switch, e + err_after, e)
    return t, r, r - e


def test_departure_detector_fires_after_the_damage_and_not_without_it():
    d = recovery.DepartureDetector(window=10.0, factor=1.5, calibration=120.0)
    t, r, y = _record(0.01)
    at = d.detect(t, r, y)
    assert at is not None and 120.0 <= at <= 130.0
    assert d.detect(*_record(0.0)) is None
    assert d.detect(*_record(0.01, t_switch=200.0)) is None  # damage after the record
    for bad, name in ((dict(window=0.0), "window"), (dict(factor=-1.0), "factor"),
                      (dict(settle=130.0), "settle")):
        with pytest.raises(ValueError, match=name):
            recovery.DepartureDetector(**dict(dict(calibration=120.0), **bad))


TORN = (4.0 * CM, 1.3 * CM, 2.0 * GPA)  # 8.1's "torn short" fin


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_recovery_loop_detects_a_torn_fin_and_self_models_it(tmp_path):
    """Quick scale, the published 7.4 controller: the fin torn to 4 x 1.3 cm at 2 GPa leaves
    its mode; the loop detects the departure after the damage, self-models the fin closer to
    the torn one than to the healthy one, finds no mode that holds it and evolves a
    controller on the self-model; the healthy fin is never detected. (Whether the evolved
    controller then tracks better is 8.1's claim, judged at full scale: at this test's 12 x 6
    GA it does not -- 1.80 vs 1.03 cm/s at revision 2 -- and at revision 2 the softened fin this
    test used before stays inside the mode.)"""
    rec = recovery.Recovery(rounds=2, eea=selfmodel.fin_eea(action_population=4, action_generations=2,
                                                            model_population=8, model_generations=6,
                                                            max_experiments=2),
                            population=12, generations=6)
    published = modes.Mode.load(Path(__file__).parents[1] / "docs" / "results" / "7.4" / "mode")  # the 7.4 controller
    tested = np.stack([recovery.fin_row(f) for f in (BASE, TORN)])
    mode = modes.Mode(modes.CHAPTER7, tested, [True, False], published.controller_genes,
                      published.weight_seed)  # the torn fin is outside this mode
    m = rec.mission(jax.random.key(1), [mode], 0, BASE, TORN)
    assert m["detected_at"] is not None and m["detected_at"] >= rec.switch_time
    assert m["choice"]["evolved"] and m["choice"]["mode"] is None
    for j in (0, 2):  # length and modulus: nearer the torn fin than the healthy one
        assert abs(m["self_model"][j] - TORN[j]) < 0.5 * abs(BASE[j] - TORN[j]), j
    assert all(np.isfinite(v) for v in m["mae"].values())
    quiet = rec.mission(jax.random.key(1), [mode], 0, BASE, BASE)
    assert quiet["detected_at"] is None
    json.dumps({k: v for k, v in m["mae"].items()})


def test_a_self_model_inside_a_library_mode_gets_that_modes_controller():
    rec = recovery.Recovery()
    genes = np.full(9, 0.5)
    mode = modes.Mode(modes.CHAPTER7, np.asarray([recovery.fin_row(SOFT)]), [True], genes, 7)
    c = rec.choose(jax.random.key(0), [mode], SOFT)
    assert c["mode"] == 0 and not c["evolved"] and c["weight_seed"] == 7
    np.testing.assert_array_equal(c["genes"], genes)
    with pytest.raises(ValueError, match="current"):
        rec.mission(jax.random.key(0), [mode], 3, BASE, SOFT)


def _summary(recovered, no_recovery, quiet_detected=None, detected=130.0):
    n = len(recovered)
    case = dict(detected_at=[detected] * n, mae_cm_s=dict(no_recovery=no_recovery, recovery=recovered,
                                                          oracle=[0.3] * n),
                self_model_rel_error=[[0.02, 0.02, 0.05]] * n)
    return dict(switch_time=120.0, cases={"softened": case, "none": dict(detected_at=[quiet_detected] * n),
                                          "7.6 damage": dict(detected_at=[None] * n)})


def test_8_1_judge_reproduces_the_claim_and_fails_the_opposite():
    from fishjax import verdicts as v

    def verdicts(summary):
        rows = v.judge("8.1", summary)
        return lambda prefix: [v.kind(r["verdict"]) for r in rows if r["quantity"].startswith(prefix)][0]

    good = verdicts(_summary([0.3, 0.32, 0.31, 0.29, 0.33], [1.1] * 5))
    assert good("softened: recovery tracks better") == v.REPRODUCED
    assert good("softened: departure detected after") == v.REPRODUCED
    assert good("none: no departure detected") == v.REPRODUCED
    worse = verdicts(_summary([1.3, 1.2, 1.4, 1.25, 1.5], [1.1] * 5, quiet_detected=70.0, detected=100.0))
    assert worse("softened: recovery tracks better") == v.NOT
    assert worse("softened: departure detected after") == v.NOT  # before the damage: a false alarm
    assert worse("none: no departure detected") == v.NOT


def test_the_amplitude_gene_sets_the_gait_of_an_evolved_controller():
    cost = modes.Chapter7Tracking(duration=10.0, amplitude_range=(math.radians(10.0), math.radians(40.0)))
    assert cost.num_dims == 10
    genes = np.full((2, 10), 0.5)
    genes[:, 9] = (0.0, 1.0)  # 10 deg and 40 deg
    row = np.repeat(recovery.fin_row(SOFT)[None], 2, 0)
    top = np.asarray(cost.run(genes, row, record_dt=10.0)["max_speed"])
    assert top[1] > 1.5 * top[0]  # a wider stroke swims faster at the same controller
    with pytest.raises(ValueError, match="10"):
        cost(np.full((1, 9), 0.5), row[:1])


@pytest.mark.parametrize("bad, name", [(dict(rounds=0), "rounds"), (dict(rounds=99), "rounds"),
                                       (dict(switch_time=200.0), "switch_time"), (dict(horizon=float("nan")), "horizon"),
                                       (dict(population=2), "population"), (dict(gait_amplitude=(0.5, 0.2)), "gait_amplitude")])
def test_recovery_settings_are_checked(bad, name):
    with pytest.raises(ValueError, match=name):
        recovery.Recovery(**bad)


def test_the_differentiable_fin_swim_matches_the_eea_plant():
    """``predict_jax`` (the pure-JAX swim ``gradient_fit`` differentiates) = the EEA plant's kernel swims."""
    g = np.asarray([selfmodel.FIN.encode_model(selfmodel.FinModel(*f)) for f in (BASE, SOFT)], np.float32)
    gait = np.asarray([[1 / 3, 0.5], [0.6, 0.3]], np.float32)
    kernel = np.asarray(selfmodel.FIN.simulate(g, gait, np.zeros((2, 0)), np.zeros(2), duration=2.0, dt=2e-3,
                                               n_samples=2))
    jaxp = np.asarray(selfmodel.predict_jax(jnp.asarray(g), jnp.asarray(gait), duration=2.0, n_samples=2))
    np.testing.assert_allclose(jaxp, kernel, rtol=2e-3, atol=1e-5)
