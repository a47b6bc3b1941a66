"""The scoring rules as one mechanism: every scored row says what would fail it, evolved values
on a gene bound are "definition", comparisons need significance and a practical effect, the
rows decided by construction are proved to be, and the beyond-the-dissertation rows are
counted apart. Each can-fail case uses an outcome the simulation could really produce."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fishjax import report
from fishjax import verdicts as v

R, P, N, D = v.REPRODUCED, v.PARTLY, v.NOT, v.DEFINITION
PUBLISHED = sorted((Path(__file__).resolve().parents[1] / "docs" / "results").glob("*/summary.json"))


def _row(rows, prefix):
    match = [r for r in rows if r["quantity"].startswith(prefix)]
    assert match, (prefix, [r["quantity"] for r in rows])
    return match[0]


# ------------------------------------------------------------------ every scored row can fail


@pytest.mark.parametrize("path", PUBLISHED, ids=lambda p: p.parent.name)
def test_every_published_scored_row_says_what_would_fail_it(path):
    s = json.loads(path.read_text())
    for r in v.rejudge(s)["rows"]:
        if v.kind(r["verdict"]) in v.SCORED:
            assert r["fails_if"], (s["id"], r["quantity"])
        else:
            assert r["fails_if"] == "", (s["id"], r["quantity"])


def test_a_scored_claim_without_a_failing_outcome_is_a_judge_error():
    @v.judges("test.nofail")
    def _j(s):
        yield v.Claim("a claim nothing could fail", "yes", lambda: (1.0, R))

    try:
        with pytest.raises(ValueError, match="says no outcome"):
            v.judge("test.nofail", {})
    finally:
        del v.JUDGES["test.nofail"]


# ---------------------------------------------------------------------------- gene bounds


def test_on_bound_tolerance_and_log_genes():
    assert v.on_bound(1.8e-2, 0.0, 1.8e-2) and v.on_bound(0.017999999, 0.0, 1.8e-2)
    assert v.on_bound(4.9979, 0.1, 5.0)  # the published 5.2 energy cluster: 0.04 % of the range
    assert not v.on_bound(7.9e-5, 0.0, 1.8e-2)  # 3.5's 0.3 Hz spring: 0.44 % of the range, measured
    assert not v.on_bound(1.5e-2, 0.0, 1.8e-2) and not v.on_bound(float("nan"), 0.0, 1.0)
    assert v.on_bound(50.02, 50.0, 1e5, "log") and not v.on_bound(691.0, 50.0, 1e5, "log")


@pytest.mark.parametrize("eid,summary,prefix", [
    ("3.9", dict(per_run=dict(spring=[1.8e-2] * 30), turner=dict(turning_radius_cm=7.0, speed_cm_s=1.0),
                 swimmer=dict(swim_frequency_hz=4.6, spring_n_m=1.8e-2)), "median best spring"),
    ("3.8", dict(best=dict(turning_radius_cm=4.5, frequency_hz=2.2, spring_n_m=1.8e-2)), "best turner spring"),
    ("5.2", None, "energy cluster median frequency"),
    ("7.1", dict(best_speed_cm_s=[22.0], mean_best_per_generation_cm_s=[22.0] * 10,
                 median_design=dict(length_cm=20.0, depth_cm=2.6, modulus_gpa=3.0)), "evolved fin length"),
])
def test_an_evolved_value_on_its_bound_is_definition_and_off_it_is_scored(eid, summary, prefix):
    if summary is None:  # 5.2 as published, its energy cluster on the 5 Hz bound (as at model revision 1)
        summary = json.loads((PUBLISHED[0].parents[1] / "5.2" / "summary.json").read_text())
        summary["clusters"]["energy"]["median_frequency"] = 4.9979
    assert v.kind(_row(v.judge(eid, summary), prefix)["verdict"]) == D
    moved = json.loads(json.dumps(summary))
    if eid == "3.9":
        moved["per_run"]["spring"] = [1.2e-2] * 30  # interior: 20 % off 1.5e-2, reproduced
    elif eid == "3.8":
        moved["best"]["spring_n_m"] = 1.7e-2  # interior, 42 % off 1.2e-2: partly
    elif eid == "5.2":
        moved["clusters"]["energy"]["median_frequency"] = 4.5  # interior, far from 1.5: not
    else:
        moved["median_design"]["length_cm"] = 12.0  # interior, 50 % off 8 cm: not
    expected = {"3.9": R, "3.8": P, "5.2": N, "7.1": N}[eid]
    assert v.kind(_row(v.judge(eid, moved), prefix)["verdict"]) == expected


def test_bound_constants_are_the_experiments_gene_bounds():
    from fishjax.experiments.chapter3 import AMPLITUDE, FREQUENCY, SPRING, e3_3, e3_4
    from fishjax.experiments.chapter5 import e5_1
    from fishjax.experiments.chapter7 import e7_1
    from fishjax.units import CM, DEG, GPA

    genes = lambda space: {g.name: (g.lower, g.upper) for g in space.genes}
    assert v.SPRING_N_M == pytest.approx(SPRING) and v.FREQUENCY_HZ == pytest.approx(FREQUENCY)
    assert v.AMPLITUDE_DEG == pytest.approx(tuple(a / DEG for a in AMPLITUDE))
    assert v.E_MAX_3_3_GPA == pytest.approx(genes(e3_3.MODULUS_GENES)["modulus"][1] / GPA)
    assert v.E_MAX_3_4_GPA == pytest.approx(genes(e3_4.SHAPE_GENES)["modulus"][1] / GPA)
    assert v.LENGTH_3_4_CM == pytest.approx(tuple(x / CM for x in genes(e3_4.SHAPE_GENES)["length"]))
    g5 = {g.name: g for g in e5_1.TABLE_5_1.genes}
    assert v.LENGTH_5_CM == pytest.approx((g5["length"].lower / CM, g5["length"].upper / CM))
    assert v.HEIGHT_5_CM == pytest.approx((g5["height"].lower / CM, g5["height"].upper / CM))
    assert v.SPRING_5_UN_M[:2] == pytest.approx((g5["spring"].lower * 1e6, g5["spring"].upper * 1e6))
    assert v.SPRING_5_UN_M[2] == g5["spring"].scale == "log"
    assert v.FREQUENCY_5_HZ == pytest.approx((g5["frequency"].lower, g5["frequency"].upper))
    lo, hi = np.asarray(e7_1.LOWER), np.asarray(e7_1.UPPER)
    assert v.LENGTH_7_CM == pytest.approx((lo[0] / CM, hi[0] / CM))
    assert v.DEPTH_7_CM == pytest.approx((lo[1] / CM, hi[1] / CM))
    assert v.MODULUS_7_GPA == pytest.approx((lo[2] / GPA, hi[2] / GPA))
    from fishjax.experiments.chapter5.e5_1 import P_MAX
    from fishjax.physics.model import Servo

    assert v.POWER_5_MW == pytest.approx((g5["pwr"].lower * P_MAX * 1e3, g5["pwr"].upper * P_MAX * 1e3))
    assert v.SERVO_STROKE_DEG == pytest.approx(np.degrees(Servo().angle_limit))
    assert v.SERVO_RATE_RAD_S == pytest.approx(Servo().rate_limit)


# ------------------------------------------------------------- comparisons: effect sizes


def test_a_significant_but_small_difference_is_partly_at_most():
    rng = np.random.default_rng(0)
    base = rng.normal(1.0, 0.01, 20)
    assert v.comparison(base * 1.02, base)[0].startswith(P)  # 6.5-like: 2 % worse, p tiny
    assert v.comparison(base * 1.10, base)[0] == R
    assert v.comparison(base, base * 1.10)[0] == N
    assert v.comparison(rng.normal(1.0, 0.3, 20), rng.normal(1.0, 0.3, 20))[0] == N  # no difference


def test_6_5_judge_scores_small_effects_partly_and_large_ones_reproduced():
    rng = np.random.default_rng(1)
    nine = list(rng.normal(0.42, 0.01, 20))
    for factor, expected, overall in ((1.02, P, N), (1.2, R, R)):
        s = dict(test_names=["default fin"], wide_test_mae_cm_s={"default fin": [x * factor for x in nine]},
                 nine_test_mae_cm_s={"default fin": nine})
        rows = v.judge("6.5", s)
        assert v.kind(_row(rows, "default fin")["verdict"]) == expected
        assert v.kind(_row(rows, "test cases")["verdict"]) == overall


def test_8_1_a_deterministic_arm_uses_the_exact_sign_test():
    def summary(n):
        case = dict(detected_at=[134.75] * n, mae_cm_s=dict(no_recovery=[1.108] * n, recovery=list(np.linspace(0.2, 0.4, n)),
                                                             oracle=[0.3] * n), self_model_rel_error=[[0.0, 0.0, 0.0]] * n)
        return dict(switch_time=120.0, cases={"softened": case, "none": dict(detected_at=[None] * n)})

    four = _row(v.judge("8.1", summary(4)), "softened: recovery")
    eight = _row(v.judge("8.1", summary(8)), "softened: recovery")
    assert v.kind(four["verdict"]) == N and "p 0.062" in four["fishjax"]  # 2^-4
    assert v.kind(eight["verdict"]) == R and "p 0.0039" in eight["fishjax"]  # 2^-8
    assert v.p_greater([1.108] * 8, np.linspace(0.2, 0.4, 8)) == pytest.approx(2.0 ** -8)


def test_6_2_repetition_is_judged_on_the_tracking_level():
    base = np.random.default_rng(2).normal(0.40, 0.02, 20)

    def verdict(second):
        halves = np.stack([base, second], 1)
        return v.kind(_row(v.judge("6.2", dict(fitness_cm_s=list(base), mae_halves_cm_s=halves.tolist(),
                                               table_6_2_mae_cm_s=[0.5])), "same controller")["verdict"])

    assert verdict(base + 2 * v.TRACKING_LEVEL_CM_S) == R  # loses tracking from 80 s
    assert verdict(base * 1.2) == N  # still tracking: a level claim has no partly, however large the rise


def test_7_7_is_judged_on_held_out_errors_whatever_the_zero_point():
    err = dict(known=[0.005, 0.004, 0.006, 0.03, 0.004], unknown=[0.58, 1.06, 0.18, 0.65, 0.27],
               inference=[0.2, 0.15, 0.25, 0.18, 0.22])
    for e0 in (1.0, 28.4):  # the scores change with the zero point, the verdicts must not
        s = dict(battery_error=err, intact_error=e0,
                 score_pct={t: [100 * (1 - x / e0) for x in xs] for t, xs in err.items()})
        rows = v.judge("7.7", s)
        assert v.kind(_row(rows, "inference / unknown")["verdict"]) == R  # 0.2 / 0.58 = 0.34
        assert v.kind(_row(rows, "known / unknown")["verdict"]) == R
    far = dict(s, battery_error=dict(err, inference=[0.04, 0.01, 0.02, 0.06, 0.03]))  # as published: 0.07
    assert v.kind(_row(v.judge("7.7", far), "inference / unknown")["verdict"]) == N


# ---------------------------------------------------- rows decided by construction, proved


def test_4_3_energy_per_metre_rises_along_any_speed_sorted_front():
    """J/m = P / U and P = drag(U) U / efficiency: with drag rising in U and efficiency falling
    along the front, J/m rises, so its lowest is always the slow end and its highest the fast
    end: neither 4.3 row can go the other way."""
    from fishjax.experiments.chapter4.e4_3 import energy_per_metre

    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(3, 40))
        u = np.sort(rng.uniform(0.02, 0.2, n))  # m/s
        eff = np.sort(rng.uniform(0.05, 1.0, n))[::-1]
        drag = rng.uniform(0.1, 2.0) * u ** rng.uniform(1.0, 2.5)  # N, any rising drag law
        jpm = np.asarray(energy_per_metre(u, drag * u / eff))
        assert np.argmin(jpm) == 0 and np.argmax(jpm) == n - 1


def test_5_1_nsga2_with_one_linear_constraint_ends_all_feasible():
    import jax

    from fishjax import search as fs

    def fn(x):  # two objectives, one linear constraint x0 + x1 >= 0.5 (g <= 0 feasible)
        return jax.numpy.stack([x[:, 0], 1 - x[:, 0] + x[:, 1]], -1), (0.5 - x[:, 0] - x[:, 1])[:, None]

    prob = fs.Problem("linear", 2, fn, num_objectives=2, num_constraints=1)
    res = fs.run(fs.NSGA2(16, 2), prob, jax.random.key(0), 15, 3, progress=False)
    assert np.all(res.feasible_fraction[-1] == 1.0)


def test_3_7_and_3_10_search_spaces_contain_their_baselines():
    from fishjax.experiments.chapter3 import SINUSOID_GENES, SPRING_GENES, e3_10
    from fishjax.units import DEG

    box = {g.name: (g.lower, g.upper) for g in SINUSOID_GENES.genes + SPRING_GENES.genes}
    # the control-only grid keeps the prototype's spring, the morphology-only grid its 0.9 Hz, 30 degree gait
    assert box["spring"][0] <= 1.8e-3 <= box["spring"][1]
    assert box["frequency"][0] <= 0.9 <= box["frequency"][1] and box["amplitude"][0] <= 30 * DEG <= box["amplitude"][1]
    base = {g.name: (g.lower, g.upper) for g in e3_10.GENES["baseline"].genes}
    flex = {g.name: (g.lower, g.upper) for g in e3_10.GENES["flexibility"].genes}
    for k, rng in base.items():  # each baseline gene is kept, or split per joint over the same range
        copies = [flex[n] for n in flex if n == k or (n.startswith(k) and n[len(k):].isdigit())]
        assert copies and all(c == rng for c in copies), k


# ------------------------------------------------------------------------ beyond, apart


def test_beyond_rows_are_counted_apart_from_the_dissertation():
    s = [dict(id="8.1", rows=[dict(verdict=R, dissertation="continues")]),
         dict(id="7.5", rows=[dict(verdict=N, dissertation="-"), dict(verdict=P, dissertation="2.76 / 2.60")])]
    assert v.counts(s) == {"7": {P: 1}}
    assert v.counts(s, "beyond") == {"8": {R: 1}, "7": {N: 1}}
    text = report.counts_table(s, "beyond")
    assert "| all | 1 | 0 | 1 |" in text


# ------------------------------------------------------------------ figures in the report


def test_dissertation_figure_from_file_name_or_description():
    assert report.dissertation_figure("fig4_6_front.png") == "Fig. 4.6"
    assert report.dissertation_figure("table_7_4.png") == "Table 7.4"
    assert report.dissertation_figure("fig_7_12.png") == "Fig. 7.12"
    assert report.dissertation_figure("sweep.png", "simultaneous sweep (Fig. 7.7)") == "Fig. 7.7"
    assert report.dissertation_figure("x.png", "evolved control (Figs 3.10, 3.11)") == "Figs 3.10, 3.11"
    assert report.dissertation_figure("paths.png", "beyond the dissertation") == "no dissertation figure"


def test_reproduction_links_every_published_figure_and_each_link_resolves():
    docs = PUBLISHED[0].parents[2]
    text = (docs / "REPRODUCTION.md").read_text()
    for path in PUBLISHED:
        s = json.loads(path.read_text())
        for f in (f for f in s.get("files", []) if f.endswith(".png")):
            assert f"](results/{path.parent.name}/{f})" in text, (s["id"], f)
            assert (path.parent / f).exists(), (s["id"], f)


def test_5_2_cluster_pwr_medians_are_bounded_by_the_cluster_definition():
    """Power is P_max x PWR (eq. 5.3) and the clusters split at 60 mW, so every speed-cluster
    member has PWR >= 60 mW / P_max and every energy-cluster one below it, whatever the speeds."""
    from fishjax.experiments.chapter5.e5_1 import P_MAX, clusters

    split = 0.060 / P_MAX
    rng = np.random.default_rng(4)
    for _ in range(50):
        pwr = rng.uniform(0.1, 1.0, 200)
        speed = np.sort(rng.uniform(0.01, 0.2, 200))[np.argsort(np.argsort(pwr))]  # faster with more power
        lab = clusters(speed * rng.uniform(0.9, 1.0, 200), P_MAX * pwr)
        assert np.all(pwr[lab == "speed"] >= split) and np.all(pwr[lab == "energy"] < split)
    assert split == pytest.approx(0.25)


def test_3_7_amplitude_gene_is_flat_where_the_runs_leave_it():
    """At 3.7's evolved 6.2 Hz the servo's rate limit turns every command of 20 degrees or more
    into the same triangle: the speed does not depend on the amplitude gene there (so its median
    is wherever the GA drifted), while a command below the triangle's amplitude does change it
    (the test can fail)."""
    import jax.numpy as jnp

    import fishjax as fj
    from fishjax.experiments.chapter3 import prototype, sinusoid
    from fishjax.units import DEG

    amps = jnp.asarray([1, 20, 100, 200], jnp.float32) * DEG
    params = dict(amplitude=amps, frequency=jnp.full(4, 6.23, jnp.float32), spring=jnp.full(4, 1.8e-2, jnp.float32))
    speed = np.asarray(fj.evaluate(prototype(params, 3), sinusoid(params), duration=4.0, dt=2e-3,
                                   window_start=2.0)["speed"])
    assert np.ptp(speed[1:]) < 0.01 * speed[1]  # flat at the rate limit
    assert abs(speed[0] - speed[1]) > 0.2 * speed[1]  # 1 deg is below the ~4 deg triangle: not flat


# -------------------------------------------------------------------------- provenance


def test_the_publisher_refuses_a_derived_run_on_another_source(tmp_path):
    published = tmp_path / "docs"
    source = dict(id="7.4", mode="full", overrides={}, config=dict(runs=40), commit="abc")
    (published / "7.4").mkdir(parents=True)
    (published / "7.4" / "summary.json").write_text(json.dumps(source))
    derived = dict(id="7.6", requires=["7.4"], sources={"7.4": report.source_record(source)})
    assert report.provenance_problems(derived, published) == []
    for change in (dict(config=dict(runs=4)), dict(commit="def")):  # other settings, or another run of them
        other = dict(derived, sources={"7.4": report.source_record(dict(source, **change))})
        assert "re-run 7.6 on it" in report.provenance_problems(other, published)[0]
    own = dict(id="7.6", requires=["7.4"])  # it evolved its own instead of reading 7.4
    assert "did not read the published output of 7.4" in report.provenance_problems(own, published)[0]
    assert report.fingerprint(dict(source, config=dict(runs=40, resume=True, from_7_3="/tmp/x"))) == \
        report.fingerprint(source)  # how a run was driven and where it read from are not settings


def test_5_2_speed_cluster_pwr_can_fail_only_above():
    s = json.loads((PUBLISHED[0].parents[1] / "5.2" / "summary.json").read_text())
    row = _row(v.judge("5.2", s), "speed cluster median PWR")
    assert v.kind(row["verdict"]) == R and row["fails_if"] == "above 0.8"  # PWR >= 0.25 by the cluster definition
    s["clusters"]["speed"]["median_pwr"] = 0.9  # a speed cluster that uses nearly all the power
    assert v.kind(_row(v.judge("5.2", s), "speed cluster median PWR")["verdict"]) == N
    # a claim no value in its domain can fail is not scored
    assert v.fails_outside(0.5, 0.3, (0.25, 0.8)) == "" and v.fails_outside(3.2, 0.1, (3.0, math.inf)) == "above 3.84"


# ------------------------------------------------------------ sensitivity: joint stiffness


def test_the_other_joint_stiffness_reading_is_ours_relabelled_by_n_minus_1():
    """docs/sensitivity.md re-judges 3.2, 3.3 and 3.5 without a simulation: the physics sees only
    the joint stiffness K, ours is K = (N - 1) s(E) per joint and eq. 3.3 is linear in E, so the
    reading K = s gives the same fin at (N - 1) E (and (N - 1) s)."""
    from fishjax import robots
    from fishjax.physics.fin import spring_coefficient
    from fishjax.units import CM

    for n in (3, 5):
        ours = np.asarray(robots.servo_prototype(n, modulus=1.05e9).fin.joint_stiffness)
        other = float(spring_coefficient((n - 1) * 1.05e9, 8.0 * CM, 2.5 * CM))  # K = s((N - 1) E)
        np.testing.assert_allclose(ours, other, rtol=1e-6)
    text = (PUBLISHED[0].parents[1].parent / "sensitivity.md").read_text()
    from fishjax.report import _fmt

    s32 = json.loads((PUBLISHED[0].parents[1] / "3.2" / "summary.json").read_text())
    ours = _row(v.judge("3.2", s32), "median final E")
    assert f"| 3.2 | median final E (GPa) | {_fmt(ours['fishjax'])} | {ours['verdict']} | {_fmt(2 * ours['fishjax'])} |" in text
    counts = v.counts([v.rejudge(json.loads(p.read_text())) for p in PUBLISHED])  # the primary scoring row
    scored = sum(c[k] for c in counts.values() for k in v.SCORED)
    assert f"| primary: partly within 2 rtol, bound tolerance 0.1 % | {sum(c[R] for c in counts.values())} |" in text
    assert f" | {scored} |" in text.split("| primary:")[1].split("\n")[0]


def test_the_report_marks_results_of_an_earlier_model_revision(tmp_path):
    """A summary without ``model_revision`` (run before it was recorded) is revision 1 and
    named as stale; one at the current revision is not."""
    from fishjax.report import stale_note
    from fishjax.revision import MODEL_REVISION

    old, new, aquatic = dict(id="3.2"), dict(id="3.1", model_revision=MODEL_REVISION), dict(id="7.7")
    note = stale_note([old, new, aquatic])
    assert "3.2" in note and "3.1" not in note and f"revision {MODEL_REVISION}" in note
    assert "7.7" not in note  # revision 2 leaves the aquatic robot unchanged
    assert stale_note([new]) == ""


def test_the_summary_across_choices_tells_kept_rows_from_moved_ones(tmp_path):
    """docs/sensitivity.md's summary: a row is "moved" only when another reading's re-judged
    verdict kind differs from the primary's, and every scored primary row is counted once."""
    from fishjax.reproduce import sensitivity

    primary = json.loads((PUBLISHED[0].parents[1] / "3.1" / "summary.json").read_text())
    moved = dict(primary, peak_modulus_gpa=3 * primary["peak_modulus_gpa"])  # E at the peak far off the text's
    for tag, summary in (("as-written", primary), ("servo-1.97", moved)):
        d = tmp_path / "sensitivity" / tag / "3.1"
        d.mkdir(parents=True)
        (d / "summary.json").write_text(json.dumps(summary))
    (tmp_path / "results" / "3.1").mkdir(parents=True)
    (tmp_path / "results" / "3.1" / "summary.json").write_text(json.dumps(primary))
    rows = v.rejudge(primary)["rows"]
    scored = [r for r in rows if v.kind(r["verdict"]) in v.SCORED and not v.beyond("3.1", r)]
    peak = _row(rows, "E at the peak")
    assert v.kind(_row(v.rejudge(moved)["rows"], "E at the peak")["verdict"]) != v.kind(peak["verdict"])
    text = "\n".join(sensitivity.robustness_rows(tmp_path))
    assert f"{len(scored) - 1} keep their verdict kind" in text and "1 change under at least one" in text
    line = next(ln for ln in text.splitlines() if ln.startswith(f"| 3.1 | {peak['quantity']} |"))
    assert "servo-1.97: " in line and line.endswith("| as-written |")


def test_a_queue_run_on_an_older_model_is_labelled_and_not_counted(tmp_path):
    """A collected run computed on an older model revision (3.1's physics changed since) is named
    as such in its choice's summary line and left out of the count across the choices."""
    from fishjax import revision
    from fishjax.reproduce import sensitivity

    primary = json.loads((PUBLISHED[0].parents[1] / "3.1" / "summary.json").read_text())
    assert revision.is_current(primary)
    old = dict(primary, model_revision=revision.MODEL_REVISION - 1, peak_modulus_gpa=3 * primary["peak_modulus_gpa"])
    d = tmp_path / "sensitivity" / "servo-1.97" / "3.1"
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps(old))
    (tmp_path / "results" / "3.1").mkdir(parents=True)
    (tmp_path / "results" / "3.1" / "summary.json").write_text(json.dumps(primary))
    across = "\n".join(sensitivity.robustness_rows(tmp_path))
    assert "0 change under at least one" in across and "Not counted: the runs of servo-1.97" in across
    line = next(ln for ln in sensitivity.choice_rows(tmp_path, ["servo-1.97"]) if ln.startswith("- **servo-1.97**"))
    assert f"run on model revision {revision.MODEL_REVISION - 1}" in line and line.endswith(": 3.1.")
