"""Verdicts can fail: every judge of chapters 3-6 on data with the claimed outcome and on data
with the opposite one; the Mann-Whitney U test against scipy; kinds, counts, stale rows.
Pure numbers, no simulation."""
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from fishjax import report
from fishjax import verdicts as v

R, P, N, C, D, S = v.REPRODUCED, v.PARTLY, v.NOT, v.CALIBRATED, v.DEFINITION, v.STALE
LEVEL = v.TRACKING_LEVEL_CM_S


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
            dict(verdict="partly: y")]
    summaries = [dict(id="5.3", rows=[dict(r, dissertation=1.0) for r in rows])]
    c = v.counts(summaries)["5"]
    assert (c[R], c[P], c[N], c[C], c[D], c["stale"]) == (1, 1, 0, 1, 1, 1)
    table = report.counts_table(summaries)
    assert "| 5 | 1 | 1 | 0 | 1 | 1 | 1 | 2 |" in table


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
            [("front fin length", R, N), ("d speed", R, N), ("d efficiency", R, N), ("median length:height", R, N),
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
                 morphology_spread_cm_s=dict(best_speed=5.0, best_energy=1.0)),
            dict(base_speed_cm_s=dict(best_speed=1.0, best_energy=9.0, dominated=1.5, hand_chosen=8.0),
                 control_sweep_min_cm_s=5.0, control_sweep_max_cm_s=2.0, pwr_sweep_low_mw=24.0, pwr_sweep_high_mw=240.0,
                 pwr_slope_ratio=1.0, morphology_slows_best_speed=dict(length=False, height=True, spring=True),
                 morphology_spread_cm_s=dict(best_speed=1.0, best_energy=5.0)),
            [("best speed simulated", C, C), ("best energy simulated", R, N), ("Table 5.3 ranking", R, N),
             ("PWR > 0.5 buys little", R, N), ("best speed: every morphology", R, P), ("morphology matters less", R, N),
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
            [("best 9-evaluation MAE", R, N), ("MAE on length 120 %", R, N), ("MAE on alternating", R, N),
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
