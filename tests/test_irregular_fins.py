"""Irregular fins (section 3.4): constructor, validation, batching, gene spaces, experiment 3.10.

Every swim here uses the 3.10 quick settings (2 s, dt 2 ms, batch 12 = 2 runs x 6) so the
simulator compiles once for the whole file."""
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax import cli, evaluate
from fishjax.control.signals import Sinusoid
from fishjax.experiments import run_experiment
from fishjax.experiments.chapter3 import e3_10
from fishjax.physics.fin import aspect_margin, irregular_fin, joint_spans, rectangular_fin
from fishjax.physics.model import Fish, Servo
from fishjax.robots import servo_prototype_body
from fishjax.units import CM, GPA

QUICK = e3_10.IRREGULAR_QUICK
BATCH = QUICK["runs"] * QUICK["population"]  # the quick search's batch: one compiled shape
FIELDS = ("segment_length", "segment_depth", "joint_stiffness", "joint_damping", "thickness", "density")


def swim(fins, amplitude=0.35, frequency=2.0):
    """Mean speeds (m/s) of a batch of BATCH fins on the servo prototype, quick settings."""
    fish = Fish(servo_prototype_body(), fins, Servo())
    ctrl = Sinusoid(jnp.full(BATCH, amplitude, jnp.float32), jnp.full(BATCH, frequency, jnp.float32))
    m = evaluate(fish, ctrl, QUICK["duration"], window_start=QUICK["window_start"], dt=QUICK["dt"])
    assert np.all(np.asarray(m["feasible"]))
    return np.asarray(m["speed"])


def cat(*fins):
    """Concatenate fin batches (shared scalar leaves, thickness and density, stay shared)."""
    return jax.tree.map(lambda *x: x[0] if np.ndim(x[0]) == 0 else jnp.concatenate(x), *fins)


def assert_same_fin(a, b, rtol=2e-6):
    for f in FIELDS:
        np.testing.assert_allclose(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), rtol=rtol, err_msg=f)


RECT = [(8.0 * CM, 2.5 * CM, 1.9 * GPA), (5.0 * CM, 1.2 * CM, 3.0 * GPA), (12.0 * CM, 4.0 * CM, 0.4 * GPA)]


def random_irregular(n, seed=0):
    """n random fins of the irregular gene space (elongation not enforced here)."""
    g = np.random.default_rng(seed).random((n, e3_10.IRREGULAR_GENES.size)).astype(np.float32)
    l, d, e = e3_10.morphology(e3_10.IRREGULAR_GENES.decode(g))
    return np.asarray(l), np.asarray(d), np.asarray(e)


def test_equal_segments_reproduce_rectangular_fin_arrays():
    for L, d, E in RECT:
        rect = rectangular_fin(L, d, 5, modulus=E)
        assert_same_fin(irregular_fin(jnp.full(5, L / 5), jnp.full(5, d), moduli=jnp.full(4, E)), rect)
        assert_same_fin(irregular_fin(jnp.full(5, L / 5), d, moduli=E), rect)  # shared scalars
        s = 1.5e-3
        assert_same_fin(irregular_fin(jnp.full(5, L / 5), d, stiffnesses=s), rectangular_fin(L, d, 5, stiffness=s))
    # the joint spans add up to the fin length (tip compliance of a uniform beam) and are local
    l = jnp.array([0.6, 3.0, 1.0, 2.0, 0.8]) * CM
    span = np.asarray(joint_spans(l))
    np.testing.assert_allclose(span.sum(), float(l.sum()), rtol=1e-6)
    assert span[1] > span[0] > span[2] > span[3]  # pair sums 4.0 > 3.6 > 3.0 > 2.8 cm
    # stiffness of joint k follows its own modulus and the depths it joins only
    base = irregular_fin(l, 2 * CM, moduli=1 * GPA, min_aspect=0)
    stiff = irregular_fin(l, 2 * CM, moduli=jnp.array([1.0, 2.0, 1.0, 1.0]) * GPA, min_aspect=0)
    ratio = np.asarray(stiff.joint_stiffness) / np.asarray(base.joint_stiffness)
    np.testing.assert_allclose(ratio, [1, 2, 1, 1], rtol=1e-6)


def test_bad_input_names_the_parameter_and_range():
    l5, l = jnp.full(5, 1.6 * CM), np.full(5, 1.6 * CM)
    cases = [
        (dict(segment_lengths=np.r_[l[:4], -0.01], segment_depths=0.02, moduli=1e9), r"segment_lengths \(m\).*\(0, inf\)"),
        (dict(segment_lengths=l, segment_depths=np.r_[0.02, np.nan, 0.02, 0.02, 0.02], moduli=1e9), r"segment_depths \(m\)"),
        (dict(segment_lengths=l, segment_depths=0.02, moduli=np.array([1e9, -1.0, 1e9, 1e9])), r"moduli \(Pa\).*\[0, inf\)"),
        (dict(segment_lengths=l, segment_depths=0.02, stiffnesses=-1e-3), r"stiffnesses \(N m/rad\)"),
        (dict(segment_lengths=l5, segment_depths=0.02, moduli=jnp.ones(5) * 1e9), r"moduli \(Pa\) needs a trailing axis of 4"),
        (dict(segment_lengths=l5, segment_depths=jnp.ones(4) * 0.02, moduli=1e9), r"segment_depths \(m\) needs .* 5"),
        (dict(segment_lengths=l5, segment_depths=0.02, moduli=1e9, stiffnesses=1e-3), "exactly one of moduli"),
        (dict(segment_lengths=l5, segment_depths=0.02), "exactly one of moduli"),
        (dict(segment_lengths=jnp.full(1, 0.05), segment_depths=0.01, moduli=1e9), r"segment_lengths \(m\) needs .* >= 2"),
        (dict(segment_lengths=l5, segment_depths=0.04, moduli=1e9), r"must be >= 3 x height"),  # 8 cm < 3 x 4 cm
    ]
    for kwargs, msg in cases:
        with pytest.raises(ValueError, match=msg):
            irregular_fin(kwargs.pop("segment_lengths"), kwargs.pop("segment_depths"), **kwargs)
    with pytest.raises(ValueError, match="treatments must be among"):
        run_experiment("3.10", "/nonexistent-never-written", quick=True, progress=False, treatments=["wavy"])


def test_batch_of_irregular_fins_in_one_call_equals_members():
    """One evaluate of BATCH fins: 3 rectangular, the same 3 as equal-segment irregular fins,
    then random irregular ones; members re-swum on their own (tiled) match the batch."""
    L, d, E = (jnp.array(c) for c in zip(*RECT))
    rect = rectangular_fin(L, d, 5, modulus=E)  # a batch of 3
    equal = irregular_fin(jnp.array([[L / 5] * 5 for L, _, _ in RECT]), jnp.array([[d] * 5 for _, d, _ in RECT]),
                          moduli=jnp.array([[E] * 4 for _, _, E in RECT]))
    l, d, e = random_irregular(BATCH - 6)
    rand = irregular_fin(l, d, moduli=e, min_aspect=0)  # one batched construction
    assert rand.segment_length.shape == (BATCH - 6, 5) and rand.joint_stiffness.shape == (BATCH - 6, 4)
    fins = cat(rect, equal, rand)
    v = swim(fins)
    assert np.all(v > 0.002)  # every fin swims (> 2 mm/s in 1 s)
    np.testing.assert_allclose(v[3:6], v[:3], rtol=1e-4)  # equal segments = rectangular fin
    assert np.ptp(v[6:]) > 0.1 * np.median(v[6:])  # irregular shapes matter
    for i in (0, 2):  # member built alone, swum alone (tiled to the compiled batch shape)
        alone = irregular_fin(l[i], d[i], moduli=e[i], min_aspect=0)
        assert_same_fin(alone, jax.tree.map(lambda x, i=i: x[i] if np.ndim(x) else x, rand), rtol=0)
        vi = swim(jax.tree.map(lambda x: jnp.broadcast_to(x, (BATCH,) + x.shape), alone))
        np.testing.assert_allclose(vi, v[6 + i], rtol=1e-5)


def test_gene_spaces_nest_the_baseline():
    sizes = {name: space.size for name, space in e3_10.GENES.items()}
    assert sizes == dict(baseline=5, depth=9, length=9, flexibility=8, irregular=16)
    lo, hi = (e3_10.IRREGULAR_GENES.decode(jnp.full(16, x)) for x in (0.0, 1.0))
    for name, (a, b) in [("L3", e3_10.RANGES["length"]), ("D5", e3_10.RANGES["depth"]), ("E2", e3_10.RANGES["modulus"]),
                         ("amplitude", e3_10.RANGES["amplitude"]), ("frequency", e3_10.RANGES["frequency"])]:
        np.testing.assert_allclose([lo[name], hi[name]], [a, b], rtol=1e-6)
    # a baseline genome written in every other space (per-part genes equal) is the same robot
    g = np.random.default_rng(1).random((4, 5)).astype(np.float32)
    base = e3_10.BASELINE_GENES.decode(g)
    ref_fish, ref_ctrl = e3_10.design(base)
    for space in e3_10.GENES.values():
        values = {k: base[k.rstrip("0123456789")] if k[-1].isdigit() else base[k] for k in space.names}
        fish, ctrl = e3_10.design(space.decode(space.encode(values)))
        assert_same_fin(fish.fin, ref_fish.fin, rtol=1e-5)
        np.testing.assert_allclose(ctrl.frequency, ref_ctrl.frequency, rtol=1e-6)
    # the constraint is the elongation margin in cm, g <= 0 feasible
    g_fn = e3_10.elongation_constraint(e3_10.BASELINE_GENES)
    margin = np.asarray(aspect_margin(ref_fish.fin.segment_length, ref_fish.fin.segment_depth))
    np.testing.assert_allclose(np.asarray(g_fn(jnp.asarray(g)))[:, 0], -margin / CM, rtol=1e-5, atol=1e-5)


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_quick_experiment_end_to_end(tmp_path):
    s = run_experiment("3.10", tmp_path, quick=True, progress=False, treatments=["baseline", "irregular"])
    for f in s["files"]:
        assert (tmp_path / f).stat().st_size > 0, f
    assert json.loads((tmp_path / "summary.json").read_text())["id"] == "3.10"
    assert {r["verdict"].split(":")[0] for r in s["rows"]} <= {"reproduced", "partly", "not", "calibrated"}  # no stale row
    assert [t["treatment"] for t in s["table"]] == ["baseline", "irregular"]
    with np.load(tmp_path / "data.npz") as z:
        for name, space in (("baseline", e3_10.BASELINE_GENES), ("irregular", e3_10.IRREGULAR_GENES)):
            genomes, speed = z[f"{name}_genomes"], z[f"{name}_best_speed_cm_s"]
            assert genomes.shape == (QUICK["runs"], space.size) and np.all((genomes >= 0) & (genomes <= 1))
            ok = np.isfinite(speed)
            assert ok.any() and np.all(speed[ok] > 0)
            margin = np.asarray(aspect_margin(z[f"{name}_lengths_m"], z[f"{name}_depths_m"]))
            assert np.all(margin[ok] >= -1e-7)  # best fins are elongated (feasible)
            # DE's greedy selection: the population best never falls once a member is feasible
            per_gen, feas = z[f"{name}_best_per_generation_cm_s"], z[f"{name}_feasible_fraction"]
            for r in range(QUICK["runs"]):
                g0 = np.argmax(feas[:, r] > 0) if np.any(feas[:, r] > 0) else per_gen.shape[0]
                assert np.all(np.diff(per_gen[g0:, r]) >= -1e-6)
        lengths = z["baseline_lengths_m"]
        np.testing.assert_allclose(lengths, lengths[:, :1].repeat(5, 1))  # baseline: equal segments
    # the figures are drawn from data.npz: `fishjax plot` redraws them byte for byte, no simulation
    redrawn = tmp_path / "redrawn"
    assert cli.main(["plot", "3.10", "--from", str(tmp_path), "--out", str(redrawn)]) == 0
    pngs = sorted(f for f in s["files"] if f.endswith(".png"))
    assert pngs and sorted(p.name for p in redrawn.iterdir()) == pngs
    for f in pngs:
        assert (redrawn / f).read_bytes() == (tmp_path / f).read_bytes(), f
