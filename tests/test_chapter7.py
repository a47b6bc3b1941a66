"""Chapter 7, mode discovery: the feasibility test on hand-built fins, the step it swims at,
boundary and volume selection against brute force, the algorithm's reproducibility and
resume, modes as data, bad scenarios, the judges, and the quick experiments end to end."""
import json

import jax
import numpy as np
import pytest
from quick_runs import check_quick_outputs, run_quick

from fishjax import modes
from fishjax import verdicts as v
from fishjax.modes import open_loop_speed
from fishjax.search import CheckpointError
from fishjax.units import CM, GPA

pytestmark = pytest.mark.slow  # quick experiments: the fast tier (-m 'not slow') leaves them out

R, P, N, C, D = v.REPRODUCED, v.PARTLY, v.NOT, v.CALIBRATED, v.DEFINITION
BASE = np.asarray(modes.CHAPTER7.base, float)


def test_feasibility_classifies_hand_built_fins():
    # base fin (stiff, direct acting); a very soft deep fin that switches (faster at 1.5 than
    # 2.5 Hz: 7.2 vs 7.0 cm/s at 55 deg); a short fin that never reaches 15 cm/s; a fin outside
    # length >= 3 x depth
    L = np.asarray([8.0, 9.0, 2.0, 8.0]) * CM
    Dp = np.asarray([2.6, 3.0, 0.5, 2.7]) * CM
    E = np.asarray([3.0, 0.1, 3.0, 3.0]) * GPA
    r = modes.fin_feasibility(L, Dp, E)
    assert r["feasible"].tolist() == [True, False, False, False]
    assert r["acting"].tolist()[:3] == [1, 0, 1]
    assert r["reaches"].tolist() == [True, False, False, False]
    assert r["aspect_ok"].tolist() == [True, True, True, False] and np.all(np.isnan(r["speed"][3]))
    assert not r["diverged"].any()
    s = r["speed"][:3] / CM
    assert s[0, 2] >= 15.0 and s[1, 1] > s[1, 2] and s[2].max() < 15.0


def test_each_fin_swims_at_a_converged_step():
    """The step stable_dt picks gives the speed of a 4x finer step (1 %) on fins across Table 7.3,
    including the short stiff fins whose 2 ms swim is a bounded artefact."""
    rng = np.random.default_rng(3)
    fins = modes.CHAPTER7.sample(rng, 10)[:, :3]
    fins[:, 1] = np.minimum(fins[:, 1], fins[:, 0] / 3)
    fins = np.concatenate([fins, [[2 * CM, 0.5 * CM, 0.825 * GPA], [3 * CM, 0.5 * CM, 3 * GPA]]])
    kw = dict(duration=6.0, window=2.0)
    coarse = open_loop_speed(*fins.T, np.radians(20), 2.5, dt=2e-3, **kw)
    fine = open_loop_speed(*fins.T, np.radians(20), 2.5, dt=5e-4, **kw)
    assert np.all(np.isfinite(coarse))
    np.testing.assert_allclose(coarse, fine, rtol=0.01, atol=2e-4)
    assert coarse[-2] < 0.5 * CM  # the 2 cm x 0.5 cm, 0.825 GPa fin: not the 4.9 cm/s artefact


def _synthetic_feasible(rows):
    """Length 5.5-9.3 cm with an island at 15-16 cm, depth >= 1.2 cm and <= length / 3,
    modulus >= 2.2 GPa + 0.1 GPa per cm below 8 cm of length."""
    x = np.atleast_2d(rows)
    L, d, E = x[:, 0] / CM, x[:, 1] / CM, x[:, 2] / GPA
    length_ok = ((L >= 5.5) & (L <= 9.3)) | ((L >= 15) & (L <= 16))
    return length_ok & (d >= 1.2) & (d <= L / 3 + 1e-9) & (E >= 2.2 + 0.1 * np.maximum(0, 8 - L))


def test_boundary_selection_matches_a_brute_force_walk():
    steps = {"length": 1e-3, "depth": 1e-3, "modulus": 20e6}
    b = modes.boundary_scenarios(modes.CHAPTER7, _synthetic_feasible, steps)
    for name, step in steps.items():
        j = modes.CHAPTER7.index(name)
        rows = modes.CHAPTER7.axis(name, step)
        if name == "length":
            rows[:, 1] = np.minimum(rows[:, 1], rows[:, 0] / 3)
        ok = np.asarray([bool(_synthetic_feasible(r)[0]) for r in rows])  # one fin at a time
        i0 = int(np.argmin(np.abs(rows[:, j] - BASE[j])))
        inside = [i for i in range(len(rows)) if all(ok[min(i, i0):max(i, i0) + 1])]
        assert b["limits"][name] == pytest.approx((rows[min(inside), j], rows[max(inside), j]))
    assert b["limits"]["length"] == pytest.approx((5.5 * CM, 9.3 * CM))  # the island at 15 cm is not reached
    assert b["limits"]["depth"] == pytest.approx((1.2 * CM, 2.6 * CM))
    assert b["names"][0] == "base" and "modulus_max" not in b["names"]  # base on the 3 GPa bound
    lmin = b["scenarios"][b["names"].index("length_min")]
    assert lmin[1] == pytest.approx(5.5 * CM / 3)  # the depth follows length / 3 (Table 7.2's 6.0 x 2.0)


def test_volume_selection_adds_the_worst_feasible_candidate():
    sel = modes.VolumeSelection(candidates=40)
    cost = lambda genes, rows: rows[:, 3] * (1 + genes[:, 0])
    feasible = lambda rows: rows[:, 0] > 8 * CM
    rng = np.random.default_rng(0)
    new, tested, ok = sel.select(rng, modes.CHAPTER7, BASE[None], np.full(9, 0.5), cost, feasible)
    cand = modes.CHAPTER7.sample(np.random.default_rng(0), 40)
    np.testing.assert_array_equal(tested, cand)
    np.testing.assert_array_equal(ok, cand[:, 0] > 8 * CM)
    worst = cand[ok][np.argmax([cost(np.full((1, 9), 0.5), c[None])[0] for c in cand[ok]])]  # brute force
    np.testing.assert_array_equal(new, worst)
    none, _, _ = sel.select(rng, modes.CHAPTER7, BASE[None], np.full(9, 0.5), cost, lambda r: np.zeros(len(r), bool))
    assert none is None


def test_discovery_is_reproducible_across_runs_and_resumes(tmp_path):
    kw = dict(space=modes.CHAPTER7, selection=modes.VolumeSelection(4), cost=modes.Chapter7Tracking(duration=2.0),
              feasible=lambda rows: rows[:, 0] >= 3 * rows[:, 1], population=5, generations=1, max_scenarios=2)
    key = jax.random.key(5)
    two = modes.discover(key, iterations=3, runs=2, **kw)
    one = modes.discover(key, iterations=3, runs=1, **kw)
    np.testing.assert_array_equal(one.best_genes[0], two.best_genes[0])
    np.testing.assert_array_equal(one.scenario_sets[0], two.scenario_sets[0])
    assert [len(s) for s in two.scenario_sets] == [3, 3] and [len(t) for t in two.tested] == [8, 8]
    ck = str(tmp_path / "ck.npz")
    modes.discover(key, iterations=2, runs=2, checkpoint=ck, **kw)  # "killed" after 2 iterations
    resumed = modes.discover(key, iterations=3, runs=2, checkpoint=ck, **kw)
    np.testing.assert_array_equal(resumed.best_genes, two.best_genes)
    np.testing.assert_array_equal(resumed.best_per_generation, two.best_per_generation)
    for a, b in zip(resumed.tested, two.tested):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(CheckpointError, match=r"ck\.npz belongs to another run \(population: saved '5', this run '7'"):
        modes.discover(key, iterations=3, runs=2, checkpoint=ck, **(kw | dict(population=7)))
    (tmp_path / "bad.npz").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="bad.npz is corrupt"):
        modes.discover(key, iterations=1, runs=1, checkpoint=str(tmp_path / "bad.npz"), **kw)


def test_discovery_refuses_a_checkpoint_of_another_model_or_an_older_format(tmp_path):
    """A checkpoint records the run's identity (model revision, readings, settings): another
    one is refused, naming the file and what differs; so is the format of an older fishjax,
    which recorded none."""
    kw = dict(space=modes.CHAPTER7, selection=modes.VolumeSelection(4), cost=modes.Chapter7Tracking(duration=2.0),
              feasible=lambda rows: rows[:, 0] >= 3 * rows[:, 1], population=5, generations=1, iterations=1)
    key, ck = jax.random.key(5), str(tmp_path / "ck.npz")
    modes.discover(key, checkpoint=ck, identity="model revision 3", **kw)
    with pytest.raises(CheckpointError, match=r"ck\.npz belongs to another run \(identity: saved 'model revision 3', "
                                              r"this run 'model revision 4'\)"):
        modes.discover(key, checkpoint=ck, identity="model revision 4", **kw)
    with pytest.raises(CheckpointError, match="keys differ"):
        modes.discover(jax.random.key(6), checkpoint=ck, identity="model revision 3", **kw)
    np.savez(ck, meta=np.asarray(json.dumps(dict(it=1, gen=0))), state_0=np.zeros((1, 5, 9)))
    with pytest.raises(CheckpointError, match="ck.npz is not a fishjax.search checkpoint.*older fishjax"):
        modes.discover(key, checkpoint=ck, identity="model revision 3", **kw)


def test_discovery_checkpoint_survives_a_cost_field_added_at_its_default(tmp_path):
    """A checkpoint written before a dataclass field was appended (at its default) resumes; one
    whose settings differ in a value does not."""
    cost = modes.Chapter7Tracking(duration=2.0)
    kw = dict(space=modes.CHAPTER7, selection=modes.VolumeSelection(4), cost=cost, runs=1,
              feasible=lambda rows: rows[:, 0] >= 3 * rows[:, 1], population=5, generations=1, max_scenarios=2)
    key = jax.random.key(5)
    ck = tmp_path / "ck.npz"
    modes.discover(key, iterations=1, checkpoint=str(ck), **kw)

    def rewrite_cost(text):
        with np.load(ck) as z:
            d = {k: z[k] for k in z.files}
        parts = json.loads(str(d["fingerprint_parts"])) | dict(cost=text)
        np.savez(ck, **(d | dict(fingerprint_parts=np.asarray(json.dumps(parts)))))

    assert repr(cost).endswith(", amplitude_range=None)")
    rewrite_cost(repr(cost).replace(", amplitude_range=None)", ")"))  # as written before the field existed
    resumed = modes.discover(key, iterations=2, checkpoint=str(ck), **kw)
    np.testing.assert_array_equal(resumed.best_genes, modes.discover(key, iterations=2, **kw).best_genes)
    rewrite_cost(repr(cost).replace("duration=2.0", "duration=3.0").replace(", amplitude_range=None)", ")"))
    with pytest.raises(CheckpointError, match=r"another run \(cost: saved 'Chapter7Tracking\(.*duration=3\.0"):
        modes.discover(key, iterations=3, checkpoint=str(ck), **kw)


def test_mode_round_trips_and_classifies_held_out_fins(tmp_path):
    rng = np.random.default_rng(1)
    truth = lambda f: (((f[:, 0] / CM - 9) / 4) ** 2 + ((f[:, 1] / CM - 2) / 1.2) ** 2 + ((f[:, 2] / GPA - 2.2) / 1.0) ** 2 < 1) \
        & (f[:, 0] >= 3 * f[:, 1])
    tested = modes.CHAPTER7.sample(rng, 4000)
    mode = modes.Mode(modes.CHAPTER7, tested, truth(tested[:, :3]), np.linspace(0, 1, 9), 7, info=dict(a=1))
    held = modes.CHAPTER7.sample(rng, 800)[:, :3]
    agree = np.mean(mode.contains(held) == truth(held))
    assert agree > 0.93
    mode.save(tmp_path / "m")
    back = modes.Mode.load(tmp_path / "m")
    np.testing.assert_array_equal(back.tested, mode.tested)
    np.testing.assert_array_equal(back.contains(held), mode.contains(held))
    np.testing.assert_array_equal(back.controller_genes, mode.controller_genes)
    assert back.weight_seed == 7 and back.info == dict(a=1) and back.box() == mode.box()
    assert json.loads((tmp_path / "m.json").read_text())["n_tested"] == 4000
    with pytest.raises(ValueError, match="nothing"):
        modes.Mode.load(tmp_path / "nothing")


def test_bad_scenarios_name_the_parameter():
    with pytest.raises(ValueError, match=r"length must lie in \[0.02, 0.2\] m"):
        modes.chapter7_scenario(25 * CM, 2 * CM, 3 * GPA, 0.1, 0.05, 10, 20, 30)
    with pytest.raises(ValueError, match="s1 must lie in"):
        modes.chapter7_scenario(8 * CM, 2 * CM, 3 * GPA, 0.3, 0.05, 10, 20, 30)
    with pytest.raises(ValueError, match="t3 must exceed"):
        modes.chapter7_scenario(8 * CM, 2 * CM, 3 * GPA, 0.1, 0.05, 10, 20, 18)
    with pytest.raises(ValueError, match="r3 must lie in"):  # t3 - t2 = 30 s > 25 s
        modes.chapter7_scenario(8 * CM, 2 * CM, 3 * GPA, 0.1, 0.05, 10, 20, 50)
    with pytest.raises(ValueError, match="modulus must lie in"):
        modes.CHAPTER7.check([8 * CM, 2 * CM, np.nan, 0.1, 0.05, 10, 10, 10])
    with pytest.raises(ValueError, match="shape"):
        modes.CHAPTER7.check(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="modulus must be positive"):
        modes.fin_feasibility(8 * CM, 2 * CM, -1.0)
    row = modes.chapter7_scenario(8 * CM, 2 * CM, 3 * GPA, 0.1, 0.05, 10, 20, 30)
    np.testing.assert_allclose(modes.reference_args(row[None])[0], [0.1, 0.05, 10, 20, 30])


# ------------------------------------------------------------------ judges can fail

CASES = {
    "7.1": (dict(best_speed_cm_s=[22.0], mean_best_per_generation_cm_s=[20, 21.5] + [22.0] * 20,
                 median_design=dict(length_cm=8.2, depth_cm=2.6, modulus_gpa=3.0)),
            dict(best_speed_cm_s=[22.0], mean_best_per_generation_cm_s=list(np.linspace(5, 22, 30)),
                 median_design=dict(length_cm=18.0, depth_cm=4.0, modulus_gpa=1.0)),
            [("best speed", C, C), ("converged within 10", R, N), ("evolved fin length", R, N),
             ("evolved modulus", R, N)]),
    "7.2": (dict(limits=dict(length=[6.0, 8.4], depth=[1.0, 2.7], modulus=[2.5, 3.0]), best_cost_pct=[3.0]),
            dict(limits=dict(length=[7.9, 11.5], depth=[2.5, 2.6], modulus=[0.5, 3.0]), best_cost_pct=[3.0]),
            [("length lower", R, N), ("length upper", R, N), ("depth lower", R, N), ("modulus lower", R, N),
             ("modulus upper", D, D)]),
    "7.3": (dict(feasible=5000, feasible_in_box=500, damaged_fin_feasible=True, simulated_fins=1, sweep_wall_s=1),
            dict(feasible=500, feasible_in_box=480, damaged_fin_feasible=False, simulated_fins=1, sweep_wall_s=1),
            [("feasible fins in the sweep", R, N), ("fin 6.4", R, N)]),
    "7.4": (dict(agreement_with_sweep=dict(balanced_accuracy=0.95), n_tested=9000),
            dict(agreement_with_sweep=dict(balanced_accuracy=0.6), n_tested=9000),
            [("same boundaries", R, N)]),
    "7.5": (dict(mae_pct=dict(base=dict(boundary=list(np.linspace(3, 4, 20)), volume=list(np.linspace(2.5, 3.5, 20))))),
            dict(mae_pct=dict(base=dict(boundary=list(np.linspace(2, 3, 20)), volume=list(np.linspace(3, 4, 20))))),
            [("base:", R, N), ("volume equal or better", R, N)]),
    "7.6": (dict(mae_cm_s=dict(adaptive=[0.5, 0.6], frozen=[0.5, 2.0])),
            dict(mae_cm_s=dict(adaptive=[0.5, 2.0], frozen=[0.5, 2.0])), [("adaptive", R, N)]),
    # 7.7 on held-out errors (of an intact-robot error of 5): the text's ~100 / ~70 / ~90 % are
    # errors 0 / 1.5 / 0.5, i.e. ratios 0 and 1/3 to the unknown-position error
    "7.7": (dict(battery_error=dict(known=list(np.linspace(0.0, 0.2, 12)), unknown=list(np.linspace(1.0, 2.0, 12)),
                                    inference=list(np.linspace(0.2, 0.8, 12))), intact_error=5.0,
                 score_pct=dict(known=[99.0], unknown=[70.0], inference=[90.0])),
            dict(battery_error=dict(known=list(np.linspace(1.0, 2.0, 12)), unknown=list(np.linspace(0.5, 1.5, 12)),
                                    inference=list(np.linspace(1.2, 2.5, 12))), intact_error=5.0,
                 score_pct=dict(known=[70.0], unknown=[80.0], inference=[60.0])),
            [("known beats unknown", v.SAME, v.SAME), ("inference beats unknown", R, N), ("known / unknown", R, N),
             ("inference / unknown", R, N), ("known positions: median", v.INFO, v.INFO)]),
}


def test_every_chapter_7_judge_has_a_can_fail_case():
    assert {e for e in v.JUDGES if v.chapter(e) == "7"} == set(CASES)


@pytest.mark.parametrize("eid", sorted(CASES))
def test_chapter_7_judge_reproduces_the_claim_and_fails_the_opposite(eid):
    good, bad, checks = CASES[eid]
    for summary, col in ((good, 1), (bad, 2)):
        rows = v.judge(eid, summary)
        assert all(r["verdict"] != v.STALE for r in rows), rows
        for check in checks:
            match = [r for r in rows if r["quantity"].startswith(check[0])]
            assert match, (eid, check[0], [r["quantity"] for r in rows])
            assert v.kind(match[0]["verdict"]) == check[col], (eid, col, match[0])


# ------------------------------------------------------------------ the experiments, quick


def test_chapter_7_quick_experiments(tmp_path):
    """7.3 -> 7.2 -> 7.4 -> 7.5 -> 7.6 (each reads its predecessors) and 7.1, through the CLI."""
    ids = ["7.1", "7.3", "7.2", "7.4", "7.5", "7.6"]
    run_quick(tmp_path, ids, "-quick")
    s = {e: check_quick_outputs(tmp_path / f"{e}-quick", e, verdicts=v.KINDS + (v.INFO,)) for e in ids}
    limits = s["7.2"]["limits"]
    assert limits["length"][0] < 8.0 < limits["length"][1] and limits["modulus"][1] == pytest.approx(3.0)
    mode = modes.Mode.load(tmp_path / "7.4-quick" / "mode")
    assert mode.controller_genes.shape == (9,) and len(mode.tested) == s["7.4"]["n_tested"] + sum(
        np.load(tmp_path / "7.4-quick" / "data.npz")["scenario_set_sizes"])
    assert set(s["7.5"]["mae_pct"]) >= {"base", "rand_boundary", "rand_volume"}
    assert np.all(np.isfinite(s["7.6"]["mae_cm_s"]["adaptive"]))
