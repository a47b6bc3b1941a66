"""Verdicts can fail: every judge of chapters 3-6 on data with the claimed outcome and on data
with the opposite one; the Mann-Whitney U test against scipy; kinds, counts, stale rows.
Pure numbers, no simulation."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from fishjax import report
from fishjax import verdicts as v

R, P, N, C, D, S, SAME = v.REPRODUCED, v.PARTLY, v.NOT, v.CALIBRATED, v.DEFINITION, v.STALE, v.SAME
LEVEL = v.TRACKING_LEVEL_CM_S
PUBLISHED = Path(__file__).resolve().parents[1] / "docs" / "results"


# ------------------------------------------------------------------ Mann-Whitney U vs scipy


@pytest.mark.parametrize("alternative", ["greater", "less", "two-sided"])
@pytest.mark.parametrize("n1,n2,ties", [(5, 7, False), (1, 30, False), (12, 9, False), (30, 30, False),
                                        (8, 11, True), (30, 25, True)])
def test_mann_whitney_matches_scipy(n1, n2, ties, alternative):
    rng = np.random.default_rng(n1 * 100 + n2)
    x, y = rng.normal(0.5, 1, n1), rng.normal(0, 1, n2)
    if ties:
        x, y = np.round(x * 2) / 2, np.round(y * 2) / 2
    methods = ["asymptotic"] if ties else ["asymptotic", "exact"]
    for method in methods:
        u, p = v.mann_whitney_u(x, y, alternative, method=method)
        ref = stats.mannwhitneyu(x, y, alternative=alternative, method=method, use_continuity=True)
        assert u == pytest.approx(ref.statistic)
        assert p == pytest.approx(ref.pvalue, rel=1e-6, abs=1e-12), method


def test_mann_whitney_auto_and_edge_cases():
    x, y = np.arange(10.0) + 10, np.arange(10.0)
    assert v.mann_whitney_u(x, y)[1] == pytest.approx(stats.mannwhitneyu(x, y, alternative="greater", method="exact").pvalue)
    assert v.mann_whitney_u(np.arange(30.0) + 2, [1.0])[1] == pytest.approx(1 / 31)  # one baseline value: exact
    assert np.isnan(v.mann_whitney_u([], [1.0])[1])
    assert v.mann_whitney_u([1.0, 1.0], [1.0, 1.0])[1] == 1.0  # all tied: no evidence
    with pytest.raises(ValueError):
        v.mann_whitney_u([1.0, 2.0], [2.0, 3.0], method="exact")
    assert v.significantly_greater(x, y)[0] == R and v.significantly_greater(y, x)[0] == N


def test_sign_test_against_one_value_matches_scipy_and_can_fail():
    rng = np.random.default_rng(3)
    runs = rng.normal(1.0, 1.0, 25)
    for alternative in ("greater", "less"):
        k = int(np.sum(runs > 0.8) if alternative == "greater" else np.sum(runs < 0.8))
        ref = stats.binomtest(k, 25, 0.5, alternative="greater").pvalue
        assert v.sign_test(runs, 0.8, alternative) == pytest.approx(ref, rel=1e-12)
    # every run on the same optimum (a few tied), twice the baseline: as published 3.7
    runs = np.r_[np.full(5, 12.15), 12.15 + np.arange(1, 26) * 1e-6]
    assert v.mann_whitney_u(runs, [6.09])[1] > v.ALPHA  # the rank test against one value cannot see it
    assert v.significantly_greater(runs, 6.09) == (R, pytest.approx(2.0 ** -30))
    assert v.significantly_greater(runs, [6.09])[0] == R
    assert v.significantly_greater(np.full(30, 5.0), 6.09)[0] == N  # every run below: not
    assert v.significantly_greater(np.r_[np.full(18, 7.0), np.full(12, 5.0)], 6.09)[0] == N  # 18 of 30: p = 0.18
    assert v.sign_test(np.full(4, 6.09), 6.09) == 1.0  # all equal to the value: no evidence


def test_spearman_matches_scipy():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=12), rng.normal(size=12)
    b[3] = b[4]
    assert v.spearman(a, b) == pytest.approx(stats.spearmanr(a, b).statistic)


# --------------------------------------------------------------------------------- primitives


def test_primitives_can_fail():
    # one partly rule per kind: a value within 2 rtol, symmetric (a doubled value is "not")
    assert (v.compare(1.1, 1.0), v.compare(1.5, 1.0), v.compare(0.35, 1.0), v.compare(2.0, 1.0),
            v.compare(float("nan"), 1)) == (R, P, N, N, N)
    assert v.fails_outside(5.1) == "outside 2.04 to 8.16"
    assert v.range_verdict(4.9, 5.7, 4.8, 5.8) == R
    assert v.range_verdict(4.5, 5.6, 4.8, 5.8, tol=0.02) == P  # ends off, overlap 0.8 of a union of 1.3
    assert v.range_verdict(5.2, 9.0, 4.8, 5.8) == N  # covers 0.6 of theirs, but a fifth of the union
    assert v.range_verdict(55, 115, 60, 137, slack=15) == P  # published 6.4 length: 55 of 82
    assert v.range_verdict(40, 140, 90, 160, slack=15) == N  # published 6.4 flexibility: 50 of 120
    assert (v.share(8, 8), v.share(5, 8), v.share(4, 8), v.share(0, 0)) == (R, P, N, N)
    assert (v.at_most(0.05, 0.1, 0.25), v.at_most(0.2, 0.1, 0.25), v.at_most(0.3, 0.1, 0.25)) == (R, P, N)
    assert (v.at_least(0.97, 0.95, 0.8), v.at_least(0.85, 0.95, 0.8), v.at_least(0.5, 0.95, 0.8)) == (R, P, N)
    assert v.kind("partly: slightly worse") == P and v.kind(S) == "stale"


def test_missing_numbers_are_stale_and_counts_skip_unscored():
    rows = v.judge("3.2", {"median_final_modulus_gpa": 1.9})
    assert [r["verdict"] for r in rows] == [R, S]
    rows = [dict(verdict=R), dict(verdict=C + ": x"), dict(verdict=D), dict(verdict=S), dict(verdict="-"),
            dict(verdict="partly: y"), dict(verdict=v.same_fact("a scored row"))]
    summaries = [dict(id="5.3", rows=[dict(r, dissertation=1.0) for r in rows])]
    c = v.counts(summaries)["5"]
    assert (c[R], c[P], c[N], c[C], c[D], c[SAME], c["stale"]) == (1, 1, 0, 1, 1, 1, 1)
    table = report.counts_table(summaries)
    assert "| 5 | 1 | 1 | 0 | 1 | 1 | 1 | 1 | 2 |" in table  # the same-fact row is shown, not scored
    assert report.headline(summaries).startswith("**2 independent facts scored: 1 reproduced, 1 partly, 0 not**")


def test_rejudge_replaces_rows_from_numbers(tmp_path):
    s = dict(id="3.3", median_best_modulus_gpa=1.9, median_best_speed_cm_s=9.0,
             rows=[dict(quantity="median best E (GPa)", fishjax=1.9, dissertation=1.9, verdict="not")])
    (tmp_path / "3.3").mkdir()
    (tmp_path / "3.3" / "summary.json").write_text(json.dumps(s))
    text = report.report(tmp_path, write=False, rejudge=True)
    assert "| median best E (GPa) | 1.9 | 1.9 | reproduced |" in text
    assert "| median best speed (cm/s) | 9 | 1.4 | not |" in text
    assert "| 3 | 1 | 0 | 1 |" in text  # counts per chapter


def test_rejudging_is_idempotent():
    old = dict(id="5.3", base_speed_cm_s=dict(v.TABLE_5_3), rows=[
        dict(quantity="best speed: PWR-sweep power range, low end (mW)", fishjax=24.0, verdict="reproduced")])
    once = v.rejudge(old)
    twice = v.rejudge(json.loads(json.dumps(once)))
    assert once["rows"] == twice["rows"]
    low = [r for r in twice["rows"] if r["quantity"].startswith("best speed: PWR-sweep power range, low")]
    assert low[0]["fishjax"] == 24.0 and low[0]["verdict"] == D


def test_measured_falls_back_to_an_old_rows_value_only():
    old = dict(rows=[dict(quantity="fastest Pareto speed (cm/s)", fishjax=8.0, verdict="whatever")])
    rows = {r["quantity"]: r for r in v.judge("5.1", old)}
    assert rows["fastest Pareto speed (cm/s)"]["verdict"] == R
    assert rows["final population feasible (fraction)"]["verdict"] == S


# ------------------------------------------------------------------------- every judge


def _runs(center, n=20, spread=0.05, seed=0):
    return list(np.random.default_rng(seed).normal(center, spread, n))


def _5_2(speed_freq, energy_freq, wins):
    pairs = [("frequency", "length"), ("frequency", "height"), ("frequency", "spring"),
             ("pwr", "length"), ("pwr", "height"), ("pwr", "spring")]
    bf = [dict(a=a, b=b, var_a=0.1 if i < wins else 0.01, var_b=0.05, significant=True) for i, (a, b) in enumerate(pairs)]
    bf.append(dict(a="frequency", b="pwr", var_a=0.1, var_b=0.2, significant=True))
    cl = lambda f, pwr, sp: dict(median_frequency=f, median_pwr=pwr, median_speed_cm_s=sp)
    return dict(median_length_cm=3.4, median_height_cm=1.0, median_spring_un_m=50.0, brown_forsythe=bf,
                clusters=dict(energy=cl(energy_freq, 0.2, 3.0), speed=cl(speed_freq, 0.5, 6.0)),
                activation_ms=dict(median=64.0))


def _6_3(tests_mae, single_mae):
    names = ["default fin", "length 80 %", "length 120 %", "flexibility 150 %", "length 80 %, flexibility 120 %",
             "length 120 %, flexibility 80 %", "repeated reference, second half", "alternating reference"]
    return dict(fitness_cm_s=[5.0, 4.0], test_mae_cm_s={n: [9.9, tests_mae] for n in names},
                single_test_mae_cm_s={n: single_mae for n in names})


def _6_6(switches):
    kind = "switching" if switches else "direct"
    t = [dict(segments=5, flexibility_pct=50.0, kind="direct", switch_frequencies_hz=[], peak_speed_cm_s=15.0),
         dict(segments=5, flexibility_pct=100.0, kind="switching" if not switches else "direct",
              switch_frequencies_hz=[] if switches else [1.0], peak_speed_cm_s=15.0),
         dict(segments=5, flexibility_pct=200.0, kind=kind, switch_frequencies_hz=switches),
         dict(segments=5, flexibility_pct=400.0, kind="switching", switch_frequencies_hz=[0.5])]
    return dict(table=t + [dict(segments=3, flexibility_pct=200.0, kind="direct", switch_frequencies_hz=[])])


def _6_7(after):
    return dict(table=[dict(mae_after_cm_s=a) for a in after])


def _3_10(irregular):
    base = dict(treatment="baseline", best_speed_cm_s=22.1, per_run_best_speed_cm_s=_runs(20, 10, 1))
    others = [dict(treatment=n, best_speed_cm_s=x, per_run_best_speed_cm_s=_runs(x - 2, 10, 1, i))
              for i, (n, x) in enumerate((("depth", 33.5), ("length", 38.9), ("flexibility", 22.1),
                                          ("irregular", irregular)))]
    return dict(table=[base] + others)


#: id -> (summary with the claimed outcome, summary with the opposite, [(quantity prefix, kind, opposite kind)])
CASES = {
    "3.1": (dict(peak_speed_cm_s=5.0, peak_modulus_gpa=1.0, config=dict(e_max_gpa=5.0, points=101)),
            dict(peak_speed_cm_s=1.0, peak_modulus_gpa=5.0, config=dict(e_max_gpa=5.0, points=101)),
            [("peak predicted", C, C), ("E at the peak", R, N), ("intermediate E", R, N)]),
    "3.2": (dict(median_final_modulus_gpa=1.9, median_final_speed_cm_s=1.4),
            dict(median_final_modulus_gpa=9.0, median_final_speed_cm_s=9.0), [("median final E", R, N)]),
    "3.3": (dict(median_best_modulus_gpa=1.9, median_best_speed_cm_s=1.4),
            dict(median_best_modulus_gpa=9.0, median_best_speed_cm_s=9.0), [("median best speed", R, N)]),
    "3.4": (dict(median_best=dict(modulus_gpa=7.5, length_cm=14.0, height_cm=1.43, stiffness_n_m=1.7e-3, speed_cm_s=2.2)),
            dict(median_best=dict(modulus_gpa=0.5, length_cm=4.5, height_cm=4.4, stiffness_n_m=1e-5, speed_cm_s=20.0)),
            [("longest fin wins", R, N), ("median best length", D, N), ("median best height", D, N),
             ("median best stiffness", D, N), ("median best E", R, N)]),
    "3.5": (dict(table=[dict(frequency_hz=f, best_spring_n_m=s, best_speed_cm_s=x) for f, (s, x) in v.TABLE_3_1.items()]),
            dict(table=[dict(frequency_hz=f, best_spring_n_m=1e-2 / (i + 1), best_speed_cm_s=50.0)
                        for i, f in enumerate(v.TABLE_3_1)]),
            [("0.3 Hz best speed", R, N), ("0.9 Hz best speed", C, C), ("0.6 Hz best spring", R, N),
             ("the best spring rises", R, N)]),
    "3.6": (dict(sinusoid=dict(amplitude_deg=[110.0], frequency_hz=[1.26], speed_cm_s=[3.9]),
                 mno=dict(fundamental_hz=[1.3], speed_cm_s=[3.9])),
            dict(sinusoid=dict(amplitude_deg=[700.0], frequency_hz=[1.26], speed_cm_s=[30.0]),
                 mno=dict(fundamental_hz=[5.0], speed_cm_s=[30.0])),
            [("MNO and sinusoid share", R, N), ("sinusoid median best amplitude", R, N)]),
    "3.7": (dict(sinusoid=dict(frequency=_runs(4.2), amplitude=_runs(np.radians(100)), spring=_runs(1.7e-2, spread=1e-4),
                               speed_cm_s=_runs(11.0)),
                 mno=dict(spring=_runs(9.2e-3, spread=1e-4), speed_cm_s=_runs(8.3)),
                 control_only_cm_s=6.0, morphology_only_cm_s=3.0),
            dict(sinusoid=dict(frequency=_runs(20.0), amplitude=_runs(0.1), spring=_runs(1e-4, spread=1e-6),
                               speed_cm_s=_runs(3.0, spread=0.5)),
                 mno=dict(spring=_runs(1e-4, spread=1e-6), speed_cm_s=_runs(3.0, spread=0.5, seed=1)),
                 control_only_cm_s=3.0, morphology_only_cm_s=[3.0, 3.5, 2.5]),
            [("sinusoid beats MNO", R, N), ("co-evolved beats control only", D, D),
             ("co-evolved beats morphology only", D, D), ("sinusoid best speed", R, N),
             ("sinusoid median best spring", R, N), ("sinusoid median best amplitude", D, N)]),
    "3.8": (dict(best=dict(turning_radius_cm=4.5, frequency_hz=2.2, spring_n_m=1.2e-2)),
            dict(best=dict(turning_radius_cm=45.0, frequency_hz=20.0, spring_n_m=1e-4)), [("best turner radius", R, N)]),
    "3.9": (dict(per_run=dict(spring=[1.5e-2]), turner=dict(turning_radius_cm=7.0, speed_cm_s=1.0),
                 swimmer=dict(swim_frequency_hz=4.6, spring_n_m=1.7e-2)),
            dict(per_run=dict(spring=[1e-4]), turner=dict(turning_radius_cm=70.0, speed_cm_s=10.0),
                 swimmer=dict(swim_frequency_hz=0.5, spring_n_m=1e-4)), [("median best spring", R, N)]),
    "3.10": (_3_10(51.8), _3_10(15.0), [("irregular beats the baseline", R, N), ("fastest treatment", R, N),
                                         ("irregular: speed-up", R, N), ("irregular: best speed", C, C),
                                         ("flexibility: speed-up", D, D)]),
    "4.1": (dict(front_speed_cm_s=[4.8, 5.8], front_efficiency_pct=[35.0, 42.0], front_size=20),
            dict(front_speed_cm_s=[6.5, 6.6], front_efficiency_pct=[80.0, 80.5], front_size=20),
            [("front speed", R, N), ("front efficiency", R, N), ("trade-off", R, N)]),
    "4.2": (dict(front_length_cm=[6.0, 12.0], slope_speed_per_length=0.5, slope_efficiency_per_length=-2.0,
                 median_ratio=3.2, scaled_median=dict(modulus=0.05, amplitude=0.9, frequency=0.2),
                 median_power_fraction=0.99),
            dict(front_length_cm=[13.0, 15.0], slope_speed_per_length=-0.5, slope_efficiency_per_length=2.0,
                 median_ratio=5.0, scaled_median=dict(modulus=0.6, amplitude=0.2, frequency=0.9),
                 median_power_fraction=0.5),
            [("front fin length", R, N), ("d speed", R, N), ("d efficiency", SAME, SAME), ("median length:height", R, N),
             ("median scaled modulus", R, N), ("median scaled amplitude", R, N), ("median power", R, N)]),
    "4.3": (dict(best_position=0.5, worst_position=1.0, front_size=10),
            dict(best_position=0.0, worst_position=0.3, front_size=10),
            [("front position of the lowest", D, D), ("front position of the highest", D, D)]),
    "5.1": (dict(fastest_speed_cm_s=8.6, lowest_power_mw=24.0, feasible_fraction=1.0),
            dict(fastest_speed_cm_s=40.0, lowest_power_mw=24.0, feasible_fraction=0.2),
            [("fastest Pareto speed", R, N), ("lowest Pareto power", D, D), ("final population feasible", D, D)]),
    "5.2": (_5_2(4.0, 1.5, 6), _5_2(5.0, 5.0, 1),
            [("control vs morphology variance", R, N), ("frequency separates", R, N),
             ("speed cluster median frequency", R, D), ("energy cluster median frequency", R, D),
             ("energy cluster median PWR", D, D), ("speed cluster median PWR", R, R)]),
    "5.3": (dict(base_speed_cm_s=dict(v.TABLE_5_3), control_sweep_min_cm_s=1.0, control_sweep_max_cm_s=9.0,
                 pwr_sweep_low_mw=24.0, pwr_sweep_high_mw=240.0, pwr_slope_ratio=0.1,
                 morphology_slows_best_speed=dict(length=True, height=True, spring=True),
                 morphology_slows_evolved_fastest=dict(length=True, height=True, spring=True),
                 morphology_spread_cm_s=dict(best_speed=5.0, best_energy=1.0)),
            dict(base_speed_cm_s=dict(best_speed=1.0, best_energy=9.0, dominated=1.5, hand_chosen=8.0),
                 control_sweep_min_cm_s=5.0, control_sweep_max_cm_s=2.0, pwr_sweep_low_mw=24.0, pwr_sweep_high_mw=240.0,
                 pwr_slope_ratio=1.0, morphology_slows_best_speed=dict(length=False, height=True, spring=True),
                 morphology_slows_evolved_fastest=dict(length=False, height=False, spring=True),
                 morphology_spread_cm_s=dict(best_speed=1.0, best_energy=5.0)),
            [("best speed simulated", C, C), ("best energy simulated", R, N), ("Table 5.3 ranking", R, N),
             ("PWR > 0.5 buys little", R, N), ("evolved fastest design", R, N), ("Table 5.2 Best Speed design", "-", "-"),
             ("morphology matters less", R, N),
             ("best speed: PWR-sweep power range, low", D, D), ("best speed: slowest", R, N),
             ("best speed: fastest", C, C)]),
    "6.1": (dict(mae_cm_s=2 * LEVEL, pid_mae_cm_s=0.5), dict(mae_cm_s=0.5 * LEVEL, pid_mae_cm_s=0.5),
            [("typical MFAC", R, N)]),
    "6.2": (dict(fitness_cm_s=[1.0, 0.5], mae_halves_cm_s=[[0.5, 3 * LEVEL], [0.5, 3 * LEVEL]],
                 table_6_2_mae_cm_s=[0.5, 3 * LEVEL]),
            dict(fitness_cm_s=[1.0, 0.5], mae_halves_cm_s=[[3 * LEVEL, 0.5], [3 * LEVEL, 0.5]],
                 table_6_2_mae_cm_s=[0.5, 0.6]),
            [("best single-evaluation MAE on its own", R, N), ("same controller, repeated", R, N),
             ("runs whose best loses", R, N), ("best single-evaluation MAE, worst", v.INFO, v.INFO)]),
    "6.3": (_6_3(0.5 * LEVEL, 2 * LEVEL), _6_3(2 * LEVEL, 0.5 * LEVEL),
            [("best 9-evaluation MAE", R, N), ("MAE on length 120 %", R, SAME), ("MAE on alternating", R, SAME),
             ("novel cases tracked", R, N)]),
    "6.4": (dict(length_range_pct=[60, 135], flexibility_range_pct=[90, 160]),
            dict(length_range_pct=[95, 105], flexibility_range_pct=[40, 60]),
            [("length adaptation", R, N), ("flexibility adaptation", R, N)]),
    "6.5": (dict(test_names=["default fin", "length 80 %"], wide_test_mae_cm_s={"default fin": _runs(1.0, 10),
                                                                               "length 80 %": _runs(1.2, 10)},
                 nine_test_mae_cm_s={"default fin": _runs(0.5, 10, seed=2), "length 80 %": _runs(0.6, 10, seed=3)}),
            dict(test_names=["default fin", "length 80 %"], wide_test_mae_cm_s={"default fin": _runs(0.5, 10),
                                                                               "length 80 %": _runs(0.4, 10)},
                 nine_test_mae_cm_s={"default fin": _runs(0.5, 10, seed=2), "length 80 %": _runs(0.6, 10, seed=3)}),
            [("default fin: wide-set", R, N), ("length 80 %: wide-set", R, N), ("test cases where", R, N)]),
    "6.6": (_6_6([1.5, 3.5]), _6_6([]),
            [("200 % fin: first", R, N), ("200 % fin: back", R, N), ("more flexible", R, N),
             ("default fin's top speed", C, C)]),
    "6.7": (_6_7([0.5, 3 * LEVEL, 3 * LEVEL, 2.0, 0.8]), _6_7([3 * LEVEL, 0.5, 0.5, 2.0, 0.8]),
            [("9-evaluation MFAC MAE after", R, N), ("same network", R, N), ("single-evaluation MFAC", R, N)]),
}


def test_every_judge_of_chapters_3_to_6_has_a_can_fail_case():
    judged = {e for e in v.JUDGES if v.chapter(e) in ("3", "4", "5", "6")}
    assert judged == set(CASES)


@pytest.mark.parametrize("eid", sorted(CASES, key=lambda e: tuple(map(int, e.split(".")))))
def test_judge_reproduces_the_claim_and_fails_the_opposite(eid):
    good, bad, checks = CASES[eid]
    for summary, col in ((good, 1), (bad, 2)):
        rows = v.judge(eid, summary)
        assert all(r["verdict"] != S for r in rows), (eid, [r for r in rows if r["verdict"] == S])
        assert all(v.kind(r["verdict"]) in v.KINDS + (v.INFO,) for r in rows), rows
        for check in checks:
            match = [r for r in rows if r["quantity"].startswith(check[0])]
            assert match, (eid, check[0], [r["quantity"] for r in rows])
            assert v.kind(match[0]["verdict"]) == check[col], (eid, col, match[0])


def test_constants_agree_with_the_code_they_stand_for():
    from fishjax.control.references import CH6_V_CM
    from fishjax.experiments.chapter3 import e3_4, e3_10
    from fishjax.experiments.chapter5 import e5_1, e5_3
    from fishjax.units import CM

    assert v.CH6_REFERENCE_PEAK_CM_S == float(np.max(CH6_V_CM))
    genes = e5_1.TABLE_5_1
    assert v.TABLE_5_1_FREQUENCY_MAX_HZ == pytest.approx(genes.genes[list(genes.names).index("frequency")].upper)
    assert v.LENGTH_MAX_3_4_CM == pytest.approx(e3_4.SHAPE_GENES.genes[1].upper / CM)
    assert v.TABLE_3_2 is e3_10.TABLE_3_2
    from fishjax.experiments.chapter3 import SPRING_GENES
    assert v.SPRING_MAX_3_7 == pytest.approx(SPRING_GENES.genes[0].upper)
    assert {k: s for k, (_, s) in e5_3.TABLE_5_2.items()} == v.TABLE_5_3


def test_report_sits_below_the_cli_and_the_experiments():
    code = ("import sys, fishjax.report; "
            "assert not {'fishjax.cli', 'fishjax.experiments'} & set(sys.modules), sorted(sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------- one fact, one row; no coin flips


def _kind(rows, prefix):
    return v.kind(next(r for r in rows if r["quantity"].startswith(prefix))["verdict"])


def test_7_2_a_grid_limit_is_compared_within_half_its_step():
    """The limits are grid points (1 mm steps): 1.2000000000000002 cm on the 1.2 cm edge of the
    depth lower limit's partly band is on the edge, not past it; a whole step past it is not."""
    cfg = dict(length_step=0.001, depth_step=0.001, modulus_step=5e5)  # m, m, Pa: as the published run

    def depth_lower(x, config=cfg):
        return _kind(v.judge("7.2", dict(limits=dict(length=[6.0, 8.4], depth=[x, 2.7], modulus=[2.5, 3.0]),
                                         best_cost_pct=[3.0], config=config)), "depth lower")

    assert depth_lower(1.2000000000000002) == P  # 20 % off 1.0: the partly band's edge, float-rounded
    assert depth_lower(1.0) == R and depth_lower(1.1) == R  # one step off the text's 1.0: within 10 % + half a step
    assert depth_lower(1.3) == N  # a whole grid step past the edge
    assert depth_lower(0.7) == N
    assert depth_lower(1.2000000000000002, config={}) == N  # without the step: float rounding decides
    rows = v.judge("7.2", dict(limits=dict(length=[6.0, 8.4], depth=[1.2000000000000002, 2.7], modulus=[2.5, 3.0]),
                               best_cost_pct=[3.0], config=cfg))
    row = next(r for r in rows if r["quantity"].startswith("depth lower"))
    assert row["fails_if"] == "outside 0.75 to 1.25" and row["margin"] == "+5 %"  # the half step, 0.05 cm


def test_7_1_modulus_at_the_fabrication_limit_is_the_bound_rule():
    """Section 7.1: the evolved modulus converged on the maximum the fabrication allows, the gene's
    3.0 GPa bound: on it within BOUND_TOL of the range, or not (2.85 GPa is 5 % of the range off)."""
    def modulus(e):
        s = dict(best_speed_cm_s=[22.0], mean_best_per_generation_cm_s=[22.0] * 10,
                 median_design=dict(length_cm=8.0, depth_cm=2.6, modulus_gpa=e))
        return next(r for r in v.judge("7.1", s) if r["quantity"].startswith("evolved modulus"))

    assert v.kind(modulus(3.0)["verdict"]) == R and v.kind(modulus(2.998)["verdict"]) == R  # 0.07 % of the range
    assert v.kind(modulus(2.85)["verdict"]) == N  # the published median
    assert modulus(2.85)["margin"] == "-0.147 GPa"  # 0.15 GPa off, less the bound's 0.0029 GPa
    assert v.kind(modulus(0.1)["verdict"]) == N  # the other bound is no fabrication limit
    assert v.kind(modulus(1.5)["verdict"]) == N


def test_5_2_activation_time_is_calibrated_on_the_rotor_fit():
    """The rotor is fitted on section 5.2's 50 ms lower limit of the same pulses whose median the
    row compares: shown, never counted, whatever the median."""
    for median in (64.0, 55.5, 20.0, 200.0):
        s = dict(_5_2(4.0, 1.5, 6), activation_ms=dict(median=median))
        row = next(r for r in v.judge("5.2", s) if r["quantity"].startswith("median pulse"))
        assert v.kind(row["verdict"]) == C and row["fails_if"] == "" and row["margin"] == ""


def test_5_3_morphology_optimum_is_judged_on_our_evolved_fastest_design():
    """The claim is that the evolved fastest design is a morphological optimum: our own (5.1's
    fastest), not the Table 5.2 design our model does not find; a summary without those sweeps
    (a run before 5.3 swept our design) is stale, never guessed."""
    published = json.loads((PUBLISHED / "5.3" / "summary.json").read_text())
    rows = v.judge("5.3", published)
    assert _kind(rows, "evolved fastest design") in (R, P, N)  # the published run swept it
    older = {k: x for k, x in published.items() if k != "morphology_slows_evolved_fastest"}
    assert _kind(v.judge("5.3", older), "evolved fastest design") == "stale"
    assert _kind(rows, "Table 5.2 Best Speed design") == v.INFO  # the text's design in our model: shown
    for slows, expected in (((True, True, True), R), ((True, True, False), P), ((False, False, True), N),
                            ((False, False, False), N)):
        s = dict(published, morphology_slows_evolved_fastest=dict(zip(("length", "height", "spring"), slows)))
        assert _kind(v.judge("5.3", s), "evolved fastest design") == expected


def test_3_6_an_mno_on_the_sinusoid_stroke_is_the_same_fact():
    """When the MNO drives the sinusoid's stroke its fundamental and speed are the sinusoid rows
    again (shown, not counted); "share the fundamental" is the fact about the MNO. An MNO on
    another stroke is scored on its own numbers."""
    one = dict(sinusoid=dict(amplitude_deg=[110.0], frequency_hz=[1.26], speed_cm_s=[3.9]),
               mno=dict(fundamental_hz=[1.27], speed_cm_s=[3.85]))
    rows = v.judge("3.6", one)
    assert _kind(rows, "MNO median fundamental") == SAME and _kind(rows, "MNO median best speed") == SAME
    assert _kind(rows, "MNO and sinusoid share") == R and _kind(rows, "sinusoid median best speed") == R
    other = dict(one, mno=dict(fundamental_hz=[1.2], speed_cm_s=[1.0]))  # near the frequency, far slower
    rows = v.judge("3.6", other)
    assert _kind(rows, "MNO median fundamental") == SAME and _kind(rows, "MNO median best speed") == N
    apart = dict(one, mno=dict(fundamental_hz=[4.0], speed_cm_s=[3.9]))
    rows = v.judge("3.6", apart)
    assert _kind(rows, "MNO median fundamental") == N and _kind(rows, "MNO and sinusoid share") == N


def test_4_2_the_efficiency_slope_of_one_monotone_front_is_the_speed_slopes_fact():
    base = CASES["4.2"][0]
    for speed, eff, kinds in ((0.5, -2.0, (R, SAME)), (-0.5, 2.0, (N, SAME)),  # opposite signs: one front
                              (0.5, 2.0, (R, N)), (-0.5, -2.0, (N, R))):  # the same sign: two facts
        rows = v.judge("4.2", dict(base, slope_speed_per_length=speed, slope_efficiency_per_length=eff))
        assert (_kind(rows, "d speed"), _kind(rows, "d efficiency")) == kinds, (speed, eff)


def test_6_3_a_case_the_single_evaluation_controller_tracks_too_is_no_contrast():
    tracked = dict(_6_3(0.5 * LEVEL, 0.5 * LEVEL))  # as published: both controllers track every case
    rows = v.judge("6.3", tracked)
    cases = [r for r in rows if r["quantity"].startswith("MAE on")]
    assert len(cases) == 7 and all(v.kind(r["verdict"]) == SAME for r in cases)
    assert _kind(rows, "novel cases tracked") == N and _kind(rows, "best 9-evaluation MAE") == R
    rows = v.judge("6.3", _6_3(0.5 * LEVEL, 2 * LEVEL))  # the single-evaluation one loses them: each case tests
    assert all(v.kind(r["verdict"]) == R for r in rows if r["quantity"].startswith("MAE on"))
    assert _kind(rows, "novel cases tracked") == R
    rows = v.judge("6.3", _6_3(2 * LEVEL, 2 * LEVEL))  # both lose them
    assert all(v.kind(r["verdict"]) == N for r in rows if r["quantity"].startswith("MAE on"))


def test_7_7_known_beats_unknown_is_the_ratio_rows_fact():
    err = dict(known=list(np.linspace(0.0, 0.02, 12)), unknown=list(np.linspace(1.0, 2.0, 12)),
               inference=list(np.linspace(0.3, 0.7, 12)))
    s = dict(battery_error=err, intact_error=5.0, score_pct=dict(known=[99.0], unknown=[70.0], inference=[90.0]))
    rows = v.judge("7.7", s)
    assert _kind(rows, "known beats unknown") == SAME and _kind(rows, "known / unknown") == R
    worse = dict(s, battery_error=dict(err, known=list(np.linspace(0.5, 1.0, 12))))  # lower, but far from 0
    rows = v.judge("7.7", worse)
    assert _kind(rows, "known beats unknown") == SAME and _kind(rows, "known / unknown") == N


def test_margins_read_how_far_inside_or_outside_the_band():
    assert v.value_margin(1.0, 1.0) == "+30 %" and v.value_margin(1.25, 1.0) == "+5 %"
    assert v.compare(1.3, 1.0) == P and v.value_margin(1.3, 1.0) == "-5.6e-15 %"  # a float-rounding flip reads as one
    assert v.value_margin(1.3004, 1.0) == "-0.04 %"  # partly, 0.04 % of 1.0 from reproduced
    assert v.value_margin(1.59, 1.0) == "+1 %"  # partly, 1 % from not
    assert v.value_margin(2.0, 1.0) == "-40 %" and v.compare(2.0, 1.0) == N
    assert v.value_margin(0.765, 1.9).startswith("+0.2")  # the published 3.3 E: just inside partly
    assert v.past(0.442, LEVEL, "cm/s", below=True) == (R, "+0.858 cm/s")
    assert v.past(7, 7, strict=True) == (N, "-0")
    assert (v.share_margin(6, 6), v.share_margin(5, 8), v.share_margin(7, 8), v.share_margin(0, 20)) == \
        ("+1 case", "+1 case", "-1 case", "-11 cases")
    assert v.range_margin(60, 135, 60, 137, slack=15) == "ends +13"
    assert v.range_margin(40, 140, 90, 160, slack=15) == "overlap -8.3 % of the union"
    assert v.comparison_margin(1e-9, 0.10) == "effect +5 % pts" and v.comparison_margin(0.3, 0.1).startswith("p 0.3")
    assert v.bound_margin(14.0, 4.0, 14.0, "upper", "cm") == "+0.01 cm"


def test_every_published_scored_row_shows_its_margin_in_the_table():
    summaries = [v.rejudge(json.loads(p.read_text())) for p in sorted(PUBLISHED.glob("*/summary.json"))]
    yes_no = {("7.3", "fin 6.4 x 2.1 cm, 2.1 GPa (outside the box) is feasible")}  # a yes / no outcome: no number
    for s in summaries:
        for r in s["rows"]:
            if v.kind(r["verdict"]) in v.SCORED and (s["id"], r["quantity"]) not in yes_no:
                assert r["margin"], (s["id"], r["quantity"])
            elif v.kind(r["verdict"]) not in v.SCORED:
                assert r["margin"] == "", (s["id"], r["quantity"])
    table = report.rows_table(summaries)
    assert "| verdict | margin | would fail if |" in table
    assert "| depth lower limit (cm) | 1.2 | 1 | partly | +5 % | outside 0.75 to 1.25 |" in table


def test_3_4_the_longest_fin_wins_on_the_upper_bound_only():
    m = dict(modulus_gpa=7.5, height_cm=1.43, stiffness_n_m=1.7e-3, speed_cm_s=2.2)
    assert _kind(v.judge("3.4", dict(median_best=dict(m, length_cm=14.0))), "longest fin wins") == R
    assert _kind(v.judge("3.4", dict(median_best=dict(m, length_cm=4.0))), "longest fin wins") == N  # the shortest
    assert _kind(v.judge("3.4", dict(median_best=dict(m, length_cm=13.5))), "longest fin wins") == N
