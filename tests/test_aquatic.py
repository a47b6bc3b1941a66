"""The aquatic robot of 7.4.1 (fishjax.physics.aquatic) and the EEA of 7.4.2-7.4.3
(fishjax.search.eea) at quick scale. The physics cases run as one batched simulation."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax.loops import aquatic as aquatic_loop
from fishjax.modes.aquatic import AQUATIC, AquaticPlant, decode_model, encode_model
from fishjax.physics import aquatic as aq
from fishjax.search import CheckpointError, eea, load_checkpoint

CLOCK = dict(duration=3.0, dt=0.05, n_samples=6)
FULL = aq.Morphology()
HALF = aq.Morphology(left_flipper_length=0.04)  # the damaged robot of Fig. 7.12
V0 = (0.15, 0.03, 0.8)  # m/s, m/s, rad/s
# name: (morphology, action (left, right, caudal amplitude, frequency), angles, velocity)
CASES = {
    "forward": (FULL, (6.0, 6.0, 0, 0), (0.3, 0.3), (0, 0, 0)),
    "backward": (FULL, (-6.0, -6.0, 0, 0), (0.3, 0.3), (0, 0, 0)),
    "left_only": (FULL, (5.0, 0.0, 0, 0), (0.4, 1.3), (0, 0, 0)),
    "right_only": (FULL, (0.0, 5.0, 0, 0), (1.3, 0.4), (0, 0, 0)),  # the mirror image of left_only
    "half_forward": (HALF, (6.0, 6.0, 0, 0), (0.3, 0.3), (0, 0, 0)),
    "rest": (FULL, (0.0, 0.0, 0, 0), (0.7, 2.0), (0, 0, 0)),
    "coast": (FULL, (0.0, 0.0, 0, 0), (0.7, 2.0), V0),
    "coast_caudal_still": (aq.Morphology(caudal_depth=0.08), (0.0, 0.0, 0, 0), (2.5, 5.0), V0),
    "spin_blowup": (FULL, (0.0, 0.0, 0, 0), (0.0, 0.0), (0.0, 0.0, 95.0)),  # RK4 unstable at this dt
}
GRID_MORPHS = (FULL, HALF)
GRID_ACTIONS = ((3.0, -2.0, 0.3, 1.0), (6.0, 6.0, 0.0, 0.0), (-1.0, 4.0, 0.6, 2.0))
for i, m in enumerate(GRID_MORPHS):
    for j, a in enumerate(GRID_ACTIONS):
        CASES[f"grid_{i}{j}"] = (m, a, (1.0, 2.0), (0, 0, 0))
NAMES = list(CASES)


def _stack(objs, cls):
    return cls(*(jnp.asarray([getattr(o, f) for o in objs], jnp.float32) for f in cls._limits))


@pytest.fixture(scope="module")
def runs():
    morphs = _stack([c[0] for c in CASES.values()], aq.Morphology)
    actions = aq.Action(*(jnp.asarray(v, jnp.float32) for v in zip(*(c[1] for c in CASES.values()))))
    angles = jnp.asarray([c[2] for c in CASES.values()], jnp.float32)
    vel = jnp.asarray([c[3] for c in CASES.values()], jnp.float32)
    out = aquatic_loop.simulate(morphs, actions, angles, velocity=vel, **CLOCK)
    return {k: np.asarray(v) for k, v in out.items()}


def _get(runs, name, key="observation"):
    return runs[key][NAMES.index(name)]


def test_both_flippers_forward_swim_forward_and_reverse_swims_back(runs):
    fwd, back = _get(runs, "forward"), _get(runs, "backward")
    assert fwd[-1, 0] > 0.1  # m in 3 s: a bit more than 3 cm/s
    assert back[-1, 0] < -0.1
    # equal commands and equal flipper angles: no side motion, no turn
    np.testing.assert_allclose(fwd[:, [1, 2, 4, 5]], 0.0, atol=1e-6)
    assert np.all(np.diff(fwd[:, 0]) > 0)


def test_one_flipper_turns_away_from_its_side_and_mirrors(runs):
    left, right = _get(runs, "left_only"), _get(runs, "right_only")
    assert left[-1, 2] < -0.3 and right[-1, 2] > 0.3  # rad: the left flipper turns the robot right
    mirror = np.array([1, -1, -1, 1, -1, -1])  # x, y, psi, u, v, r under y -> -y
    np.testing.assert_allclose(right, left * mirror, atol=1e-4)
    assert np.abs(left[:, 1]).max() > 0.01  # the mirror check is not of a trivial path


def test_half_length_flipper_gives_less_thrust_and_turns_towards_the_damage(runs):
    thrust = lambda length: float(aq.flipper_wrench(1.0, length, 0.02, 0.3, 6.0, 0.0, 0.0, 0.0)[0])
    assert 0 < thrust(0.04) < 0.5 * thrust(0.08)  # N: thrust ~ length^3 in still water
    half, full = _get(runs, "half_forward"), _get(runs, "forward")
    assert half[-1, 3] < full[-1, 3]  # slower
    assert half[-1, 2] > 0.1  # weaker left flipper: the robot yaws left (+psi), towards the damage


def test_no_command_no_motion_and_a_coasting_robot_loses_energy(runs):
    np.testing.assert_array_equal(_get(runs, "rest"), 0.0)
    for name in ("coast", "coast_caudal_still"):
        e = _get(runs, name, "energy")
        e0 = float(aq.kinetic_energy(*V0))
        assert np.all(np.diff(np.concatenate([[e0], e])) < 0), name
        assert e[-1] < 0.5 * e0
        obs = _get(runs, name)
        assert np.hypot(obs[-1, 3], obs[-1, 4]) < np.hypot(*V0[:2])
    # a bigger still caudal fin damps more
    assert _get(runs, "coast_caudal_still", "energy")[-1] < _get(runs, "coast", "energy")[-1]
    # still flippers stay where they were put
    np.testing.assert_allclose(_get(runs, "coast", "flipper"), np.broadcast_to([0.7, 2.0], (6, 2)), atol=1e-6)


def test_inertial_terms_do_no_work_and_still_fins_only_dissipate():
    """At random states: dE/dt from the equations of motion equals the power of the
    hydrodynamic wrench (Kirchhoff's terms conserve energy), and with the actuators idle
    that power is negative (drag only; lift does no work)."""
    u = np.random.default_rng(0).uniform(-1, 1, (32, 8)) * [0, 0, 3, 0.3, 0.2, 2.0, 6.3, 6.3]
    y = jnp.asarray(u, jnp.float32)
    idle = aq.Action()

    def rates(y):
        dy, _ = aq.rhs(HALF, idle, 0.0, y)
        X, Y, N = aq.wrench(HALF, idle, 0.0, y)
        m = aq.BODY
        e_dot = m["m11"] * y[3] * dy[3] + m["m22"] * y[4] * dy[4] + m["m33"] * y[5] * dy[5]
        return e_dot, X * y[3] + Y * y[4] + N * y[5]

    e_dot, power = (np.asarray(x) for x in jax.jit(jax.vmap(rates))(y))
    np.testing.assert_allclose(e_dot, power, rtol=1e-4, atol=1e-7)
    assert np.all(power < 0)


def test_divergence_is_flagged_not_returned(runs):
    assert runs["diverged"][NAMES.index("spin_blowup")]
    assert np.all(np.isnan(_get(runs, "spin_blowup")))
    others = [i for i, n in enumerate(NAMES) if n != "spin_blowup"]
    assert not runs["diverged"][others].any()
    assert np.isfinite(runs["observation"][others]).all()


def test_robots_by_actions_broadcast_equals_the_flat_batch(runs):
    morphs = _stack(GRID_MORPHS, aq.Morphology)
    morphs = jax.tree.map(lambda x: x[:, None], morphs)  # [2, 1]
    actions = aq.Action(*(jnp.asarray(v, jnp.float32)[None, :] for v in zip(*GRID_ACTIONS)))  # [1, 3]
    out = aquatic_loop.simulate(morphs, actions, jnp.asarray([1.0, 2.0]), **CLOCK)
    assert out["observation"].shape == (2, 3, 6, 6)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(out["observation"][i, j], _get(runs, f"grid_{i}{j}"), rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("build, name", [
    (lambda: aq.Morphology(left_flipper_length=-0.01), "Morphology.left_flipper_length"),
    (lambda: aq.Morphology(caudal_depth=float("nan")), "Morphology.caudal_depth"),
    (lambda: aq.Action(right_speed=float("nan")), "Action.right_speed"),
    (lambda: aq.Action(left_speed=100.0), "Action.left_speed"),
    (lambda: aq.Action(caudal_frequency=-1.0), "Action.caudal_frequency"),
    (lambda: aquatic_loop.simulate(FULL, aq.Action(), [0.0]), "flipper_angles"),
    (lambda: aquatic_loop.simulate(FULL, aq.Action(), [0.0, float("inf")]), "flipper_angles"),
    (lambda: aquatic_loop.simulate(FULL, aq.Action(), [0.0, 0.0], heading=float("nan")), "heading"),
    (lambda: aquatic_loop.simulate(FULL, aq.Action(), [0.0, 0.0], duration=0.0), "duration"),
    (lambda: aquatic_loop.simulate(FULL, aq.Action(), [0.0, 0.0], n_samples=0), "n_samples"),
    (lambda: aquatic_loop.simulate(FULL, aq.Action(), [0.0, 0.0], duration=1.0, dt=0.3), "duration"),
    (lambda: eea.EEA(plant=AQUATIC, model_population=1), "model_population"),
    (lambda: eea.EEA(plant=AQUATIC, model_generations=0), "model_generations"),
    (lambda: eea.EEA(plant=AQUATIC, positions="guess"), "positions"),
    (lambda: eea.EEA(plant=AQUATIC).run(jax.random.key(0), HALF, 0), "rounds"),
    (lambda: AquaticPlant(backend="gpu"), "backend"),
])
def test_bad_input_names_the_parameter(build, name):
    with pytest.raises(ValueError, match=name):
        build()


# ------------------------------------------------------------------------------ EEA

QUICK = eea.EEA(plant=AQUATIC, action_population=6, action_generations=3, model_population=10, model_generations=15,
                max_experiments=3, inference_population=4, inference_generations=4, duration=2.0, dt=0.025,
                n_samples=4)


@pytest.fixture(scope="module")
def known_run():
    return QUICK.run(jax.random.key(1), HALF, 3)


def test_eea_models_the_damaged_flipper_better_than_random_models(known_run):
    st = known_run
    best = QUICK.best(st)
    rnd = jax.random.uniform(jax.random.key(7), (200, 6))
    err_best = float(QUICK.model_errors(encode_model(best)[None], st)[0])
    err_rnd = np.asarray(QUICK.model_errors(rnd, st))
    err_rnd = np.where(np.isnan(err_rnd), np.inf, err_rnd)  # a diverged model is the worst
    assert err_best < np.quantile(err_rnd, 0.05)
    length_err = abs(float(best.left_flipper_length) - 0.04)
    rnd_length_err = np.abs(np.asarray(decode_model(rnd).left_flipper_length) - 0.04)
    assert length_err < np.median(rnd_length_err)
    assert float(best.left_flipper_length) < float(best.right_flipper_length)  # the damaged side found
    # the best error on the recorded experiments is recorded for every round
    assert np.isfinite(np.asarray(st.best_error)).all()


def test_both_plant_backends_predict_the_same_observations():
    """7.7's plant on the host path (the C kernel here) and the pure-JAX plant the EEA jits
    whole: the same observations of 12 random models doing 12 random actions to float32
    rounding (the kernel is the same loop lowered to C, tests/test_kernel.py)."""
    g = jax.random.uniform(jax.random.key(5), (12, 10))
    angles, headings = 6.0 * g[:, :2], g[:, 2] - 0.5
    obs = {b: np.asarray(AquaticPlant(backend=b).simulate(g[:, :6], g[:, 6:], angles, headings, duration=2.0,
                                                           dt=0.025, n_samples=4)) for b in ("jax", "auto")}
    assert np.isfinite(obs["jax"]).all()
    scale = np.abs(obs["jax"]).max(axis=(0, 1)) + 1e-6
    assert np.abs((obs["auto"] - obs["jax"]) / scale).max() < 1e-4


def test_eea_is_reproducible_and_resumes_bit_identically(known_run, tmp_path):
    path = str(tmp_path / "eea.npz")
    QUICK.run(jax.random.key(1), HALF, 2, checkpoint=path)
    resumed = QUICK.run(jax.random.key(1), HALF, 3, checkpoint=path)
    for a, b in zip(jax.tree.leaves(resumed), jax.tree.leaves(known_run)):
        a, b = (jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x for x in (a, b))
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(CheckpointError, match=r"eea\.npz belongs to another run \(target: saved 'Morphology\("):
        QUICK.run(jax.random.key(1), FULL, 3, checkpoint=path)
    with pytest.raises(CheckpointError, match="keys differ"):
        QUICK.run(jax.random.key(2), HALF, 3, checkpoint=path)
    other = QUICK.run(jax.random.key(2), HALF, 1)
    assert not np.array_equal(np.asarray(other.actions[0]), np.asarray(known_run.actions[0]))


def test_eea_refuses_a_checkpoint_of_another_model_or_an_older_format(tmp_path):
    """An EEA checkpoint records the run's identity (model revision, readings, settings) and
    its settings: a run of another is refused, naming the file and what differs; so is the
    format of an older fishjax, which recorded neither."""
    tiny = dataclasses.replace(QUICK, action_population=3, action_generations=1, model_population=3,
                               model_generations=1, max_experiments=2, duration=0.5, n_samples=2)
    path = str(tmp_path / "eea.npz")
    tiny.run(jax.random.key(1), HALF, 1, checkpoint=path, identity="model revision 3")
    with pytest.raises(CheckpointError, match=r"eea\.npz belongs to another run \(identity: saved 'model "
                                                  r"revision 3', this run 'model revision 4'\)"):
        tiny.run(jax.random.key(1), HALF, 2, checkpoint=path, identity="model revision 4")
    with pytest.raises(CheckpointError, match=r"eea\.npz belongs to another run \(settings: .*model_population=4"):
        dataclasses.replace(tiny, model_population=4).run(jax.random.key(1), HALF, 2, checkpoint=path,
                                                          identity="model revision 3")
    with np.load(path) as z:  # the format before: the state's leaves only
        np.savez(path, **{k: z[k] for k in z.files if k.startswith("leaf_") and k != "leaf_paths"})
    with pytest.raises(CheckpointError, match="eea.npz is not a fishjax.search checkpoint.*older fishjax"):
        tiny.run(jax.random.key(1), HALF, 2, checkpoint=path, identity="model revision 3")


def test_position_inference_improves_the_fit_of_the_true_model():
    """Unknown positions: inferring each experiment's initial angles for the target's own
    morphology must fit its experiments better than the assumed zeros."""
    cfg = dataclasses.replace(QUICK, positions="unknown", model_generations=2)
    st = cfg.round(cfg.round(cfg.init(jax.random.key(3), HALF)))  # two experiments, models assume angles 0
    true_model = encode_model(HALF)
    before = float(cfg.model_errors(true_model[None], st)[0])
    after_st = cfg.infer_positions(jax.random.key(4), st, model=true_model)
    after = float(cfg.model_errors(true_model[None], after_st)[0])
    assert after < 0.5 * before
    np.testing.assert_array_equal(np.asarray(after_st.assumed_angles[2:]), 0.0)  # unrecorded slots untouched


# ------------------------------------------------------------------------------ experiment 7.7


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_7_7_quick_experiment_end_to_end(tmp_path):
    """7.7 --quick through the CLI: outputs, one score per run and treatment, the scores
    re-derived from the saved battery errors, and each run's checkpoint holds its rounds."""
    from quick_runs import check_quick_outputs, run_quick

    from fishjax.experiments.chapter7 import e7_7

    run_quick(tmp_path, ["7.7"], "-quick")
    d = tmp_path / "7.7-quick"
    s = check_quick_outputs(d, "7.7")
    q = e7_7.QUICK
    assert set(s["score_pct"]) == set(e7_7.TREATMENTS)
    assert all(len(v) == q["runs"] and np.all(np.isfinite(v)) for v in s["score_pct"].values())
    assert s["intact_error"] > 0
    z = np.load(d / "data.npz")
    for t in e7_7.TREATMENTS:
        np.testing.assert_allclose(z[f"score_{t}"], 100 * (1 - z[f"battery_error_{t}"] / z["intact_error"]))
        assert z[f"in_run_error_{t}"].shape == (q["runs"], q["rounds"])
    assert np.median(s["score_pct"]["known"]) > 0  # the known-positions model beats the intact self-model
    assert z["paths"].shape == (4, 3, q["path_samples"], 2) and np.all(np.isfinite(z["paths"][0]))
    rows = {r["quantity"].split(":")[0] for r in s["rows"]}
    assert {"known beats unknown positions", "inference positions"} <= rows
    ee = e7_7.eea_settings(q, "inference")
    st = load_checkpoint(str(d / "checkpoint_inference_1.npz"), ee.init(jax.random.key(0), e7_7.TARGET))[0]
    assert int(st.round) == q["rounds"]
    np.testing.assert_allclose(np.asarray(st.models.population[np.argmin(st.models.fitness)]),
                               z["best_genes_inference"][1])
