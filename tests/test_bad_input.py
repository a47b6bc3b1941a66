"""No bad input becomes data: a corpus of bad inputs for every public constructor,
builder and controller, and for the command line.

Every case must end in one of two ways: an error naming the parameter (ValueError or
TypeError; the name is asserted in the message), or -- for a value that reaches the
simulator as a traced batch leaf -- a member flagged infeasible. None may come back as valid
numbers. Forms tried: Python float, NumPy scalar and array, JAX scalar and array, a batch
with one bad member, strings, complex, bool, None, objects, ragged and wrong-shaped arrays.
"""
import dataclasses
import math
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax import cli, experiments, robots, validate
from fishjax.control import mfac
from fishjax.control.mfac import RANGES, MFACParams
from fishjax.control.signals import Matsuoka, PWRSquareWave, Sinusoid
from fishjax.physics.fin import irregular_fin, rectangular_fin, segment_fin, spring_coefficient
from fishjax.physics.model import MAX_SEGMENTS, Body, ElectromagneticActuator, Fin, Fish, Servo

NAN, INF = float("nan"), float("inf")


# ------------------------------------------------------------------ parameter classes


def _fields(obj):
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def _fin_fields():
    fin = rectangular_fin(0.08, 0.025, 3, modulus=1.9e9)
    return {k: np.asarray(v) for k, v in _fields(fin).items()}


GOOD = {
    Body: lambda: _fields(robots.servo_prototype_body()),
    Fin: _fin_fields,
    Servo: lambda: _fields(Servo()),
    ElectromagneticActuator: lambda: _fields(ElectromagneticActuator()),
    Sinusoid: lambda: dict(amplitude=0.5, frequency=1.0, bias=0.1),
    Matsuoka: lambda: dict(a=2.5, b=2.5, c=1.0, tau=0.1, T=0.2, gain=0.3),
    PWRSquareWave: lambda: dict(frequency=2.0, pwr=0.5, voltage=3.3),
}
FIELDS = [(cls, name) for cls in GOOD for name in cls._limits]


def _bad_values(rng):
    """Values outside ``rng`` (with a label): non-finite, below, at an open bound, above."""
    out = [("nan", NAN), ("inf", INF), ("-inf", -INF)]
    if rng.low > -INF:
        below = rng.low if rng.low_open else rng.low - 1.0
        out.append(("zero" if below == 0 else "negative" if below == -1 else "below", below))
        if rng.low >= 0 and below != -1:
            out.append(("negative", -1.0))
    if rng.high < INF:
        out.append(("above", rng.high if rng.high_open else rng.high + 1.0))
    return out


def _forms(good, bad):
    """The bad value in each form a user may pass: scalar fields and (N,) fin arrays."""
    good = np.asarray(good, float)
    if good.ndim == 0:
        return {"python": bad, "numpy scalar": np.float64(bad), "numpy batch": np.array([float(good), bad]),
                "jax scalar": jnp.asarray(bad), "jax batch": jnp.array([float(good), bad]),
                "jax float32 batch": jnp.array([float(good), bad], jnp.float32), "list": [float(good), bad]}
    arr = good.copy()
    arr[..., -1] = bad
    batch = np.stack([good, arr])
    return {"numpy": arr, "jax": jnp.asarray(arr), "list": arr.tolist(), "jax batch": jnp.asarray(batch)}


@pytest.mark.parametrize("cls, name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
def test_out_of_range_value_is_a_named_error_in_every_form(cls, name):
    rng = cls._limits[name]
    good = GOOD[cls]()
    for label, bad in _bad_values(rng):
        for form, value in _forms(good[name], bad).items():
            with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name} \(") as err:
                cls(**{**good, name: value})
            assert rng.text() in str(err.value), (label, form, str(err.value))


WRONG_TYPES = {
    "str": "abc", "numeric str": "1.0", "bytes": b"1", "complex": 1 + 2j, "jax complex": jnp.asarray(1 + 1j),
    "numpy complex": np.complex128(2.0), "bool": True, "jax bool": jnp.asarray(True), "None": None,
    "object": object(), "dict": {"value": 1.0}, "ragged": [[1.0], [1.0, 2.0]], "fish": robots.servo_prototype_body(),
}


@pytest.mark.parametrize("cls, name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
@pytest.mark.parametrize("kind", list(WRONG_TYPES))
def test_wrong_type_is_a_named_type_error(cls, name, kind):
    with pytest.raises(TypeError, match=rf"{cls.__name__}\.{name} \(") as err:
        cls(**{**GOOD[cls](), name: WRONG_TYPES[kind]})
    assert isinstance(err.value, ValueError)  # ParameterTypeError: both, for either except
    if "complex" in kind:
        assert "imaginary" in str(err.value)


@pytest.mark.parametrize("cls", list(GOOD), ids=lambda c: c.__name__)
def test_good_values_build_in_every_form_and_survive_jax_transformations(cls):
    good = GOOD[cls]()
    cls(**good)
    cls(**{k: jnp.asarray(v) for k, v in good.items()})
    batch = cls(**{k: jnp.stack([jnp.asarray(v, jnp.float32)] * 2) for k, v in good.items()})
    # JAX rebuilds the objects with whatever the leaves are: never validated
    jax.tree.map(lambda x: -x, batch)
    jax.tree.map(jnp.zeros_like, batch)
    jax.tree.map(jnp.shape, batch)
    jax.tree.map(lambda x: object(), batch)
    jax.eval_shape(lambda t: t, batch)
    jax.jit(lambda t: t)(batch)
    jax.vmap(lambda t: jax.tree.map(lambda x: -x, t))(batch)
    grads = jax.grad(lambda t: sum(jnp.sum(-x) for x in jax.tree.leaves(t)))(cls(**{k: jnp.asarray(v, float) for k, v in good.items()}))
    assert all(np.all(np.asarray(g) == -1) for g in jax.tree.leaves(grads))
    # a traced bad value under jit/vmap is not an error (validate.within flags it instead)
    jax.jit(jax.vmap(lambda t: cls(**{k: -jnp.abs(v) - 1 for k, v in _fields(t).items()})))(batch)


def test_issue_examples():
    for kwargs, name in [(dict(stall_torque=jnp.asarray(-5e-4)), "stall_torque"), (dict(max_power=-0.1), "max_power"),
                         (dict(stop_frequency=0.0), "stop_frequency"), (dict(stop_frequency=jnp.asarray(0.0)), "stop_frequency")]:
        with pytest.raises(ValueError, match=name):
            ElectromagneticActuator(**kwargs)
    with pytest.raises(ValueError, match="pwr"):
        PWRSquareWave(2.0, jnp.asarray(1.5))
    with pytest.raises(ValueError, match="frequency"):
        PWRSquareWave(jnp.asarray(-2.0), 0.5)
    with pytest.raises(ValueError, match="water_density"):
        robots.servo_prototype_body().replace(water_density=0.0)
    with pytest.raises(ValueError, match="gain"):
        Matsuoka(a=2.5, b=2.5, c=1.0, tau=0.1, T=0.2, gain=INF)
    with pytest.raises(TypeError, match="modulus"):
        rectangular_fin(0.08, 0.025, 3, modulus=1.9e9 + 1e6j)


def test_fin_shapes_and_segment_count():
    good = _fin_fields()
    for name, value in [("segment_depth", np.full(4, 0.025)), ("joint_stiffness", np.ones(3)),
                        ("joint_damping", np.ones(1)), ("segment_length", np.float64(0.02))]:
        with pytest.raises(ValueError, match=f"Fin.{name}"):
            Fin(**{**good, name: value})
    n = MAX_SEGMENTS + 1
    with pytest.raises(ValueError, match=r"1\.\.15"):
        Fin(segment_length=np.full(n, 0.01), segment_depth=np.full(n, 0.01), thickness=1e-3, density=1e3,
            joint_stiffness=np.ones(n - 1), joint_damping=np.ones(n - 1))


def test_fish_components_are_type_checked():
    proto = robots.servo_prototype()
    for kwargs, name in [(dict(body="abc"), "body"), (dict(fin=proto.body), "fin"),
                         (dict(actuator=Sinusoid(0.5, 1.0)), "actuator"), (dict(actuator=1.0), "actuator")]:
        parts = dict(body=proto.body, fin=proto.fin, actuator=proto.actuator, **{})
        parts.update(kwargs)
        with pytest.raises(TypeError, match=f"Fish.{name}"):
            Fish(**parts)


# ------------------------------------------------------------------ builders


BAD_NUMBERS = [("nan", NAN), ("inf", INF), ("negative", -1.0), ("str", "abc"), ("complex", 1 + 1j),
               ("None", None), ("bool", True)]
BUILDERS = {  # (builder, good keyword arguments, [(parameter, its bad values or None = BAD_NUMBERS)])
    "rectangular_fin": (rectangular_fin, dict(length=0.08, depth=0.025, n_segments=3, modulus=1.9e9),
                        ["length", "depth", "modulus", "bending_thickness", "thickness", "density",
                         "damping_ratio", "water_density", "min_aspect", "damping"]),
    "rectangular_fin(stiffness)": (rectangular_fin, dict(length=0.08, depth=0.025, n_segments=3, stiffness=1e-3),
                                   ["stiffness"]),
    "segment_fin": (segment_fin, dict(segment_length=[0.03, 0.03, 0.02], segment_depth=[0.02, 0.02, 0.01],
                                      joint_stiffness=[1e-3, 1e-3]),
                    ["segment_length", "segment_depth", "joint_stiffness", "thickness", "density"]),
    "irregular_fin": (irregular_fin, dict(segment_lengths=[0.03, 0.03, 0.02], segment_depths=0.02, moduli=1e9),
                      ["segment_lengths", "segment_depths", "moduli", "bending_thickness"]),
    "irregular_fin(stiffnesses)": (irregular_fin, dict(segment_lengths=[0.03, 0.03, 0.02], segment_depths=0.02,
                                                       stiffnesses=1e-3), ["stiffnesses"]),
    "spring_coefficient": (spring_coefficient, dict(modulus=1e9, length=0.08, depth=0.025),
                           ["modulus", "length", "depth", "bending_thickness"]),
    "servo_prototype": (robots.servo_prototype, dict(n_segments=3), ["modulus"]),
    "mfac_fish": (robots.mfac_fish, dict(n_segments=3), ["length", "depth", "modulus"]),
    "electromagnetic_fish": (robots.electromagnetic_fish, dict(n_segments=3),
                             ["length", "height", "spring", "max_joint_hz"]),
}
BUILDER_CASES = [(b, p, label) for b, (_, _, params) in BUILDERS.items() for p in params
                 for label, _ in BAD_NUMBERS]
ZERO_OK = {"modulus", "stiffness", "moduli", "stiffnesses", "density", "damping_ratio", "water_density",
           "min_aspect", "damping", "joint_stiffness"}


@pytest.mark.parametrize("builder, param, label", BUILDER_CASES, ids=[f"{b}-{p}-{lab}" for b, p, lab in BUILDER_CASES])
def test_builder_bad_value_is_a_named_error(builder, param, label):
    fn, good, _ = BUILDERS[builder]
    value = dict(BAD_NUMBERS)[label]
    forms = [value]
    if isinstance(value, float):
        forms += [jnp.asarray(value), np.array([0.5, value]) if param != "max_joint_hz" else np.float64(value)]
    for v in forms:
        if label == "None" and param in ("damping", "modulus", "stiffness", "moduli", "stiffnesses"):
            continue  # None means "not given" for these keywords
        with pytest.raises((ValueError, TypeError), match=param):
            fn(**{**good, param: v})
    if label == "negative" and param not in ZERO_OK:  # zero is invalid too for lengths, depths, thicknesses
        with pytest.raises(ValueError, match=param):
            fn(**{**good, param: 0.0})


BAD_COUNTS = [0, -1, MAX_SEGMENTS + 1, 100, 3.5, "3", True, np.int64(16), None]


@pytest.mark.parametrize("count", BAD_COUNTS, ids=repr)
@pytest.mark.parametrize("builder", [
    lambda n: rectangular_fin(0.08, 0.025, n, modulus=1e9), lambda n: robots.servo_prototype(n_segments=n),
    lambda n: robots.mfac_fish(n_segments=n), lambda n: robots.electromagnetic_fish(n_segments=n),
], ids=["rectangular_fin", "servo_prototype", "mfac_fish", "electromagnetic_fish"])
def test_segment_count_outside_1_to_15_is_rejected_at_once(builder, count):
    with pytest.raises((ValueError, TypeError), match=r"n_segments.*\[1, 15\]"):
        builder(count)


def test_segment_arrays_outside_1_to_15_are_rejected():
    n = MAX_SEGMENTS + 1
    with pytest.raises(ValueError, match=r"1\.\.15"):
        segment_fin(np.full(n, 0.01), np.full(n, 0.005), np.full(n - 1, 1e-3))
    with pytest.raises(ValueError, match=r"1\.\.15"):
        irregular_fin(np.full(n, 0.01), 0.005, moduli=1e9)
    assert robots.servo_prototype(MAX_SEGMENTS).n_segments == MAX_SEGMENTS  # the largest supported N builds


def test_negative_bending_thickness_is_reported_as_bending_thickness():
    for fn in (lambda: rectangular_fin(0.08, 0.025, 3, modulus=1.9e9, bending_thickness=-3e-4),
               lambda: irregular_fin([0.03, 0.03, 0.02], 0.02, moduli=1e9, bending_thickness=-3e-4),
               lambda: spring_coefficient(1e9, 0.08, 0.025, bending_thickness=-3e-4)):
        with pytest.raises(ValueError, match=r"bending_thickness \(m\)") as err:
            fn()
        assert "joint_stiffness" not in str(err.value)


# ------------------------------------------------------------------ MFAC


MFAC_NAMES = list(RANGES) + ["f_max", "f_min"]
MFAC_BAD = [("nan", NAN), ("inf", INF), ("str", "abc"), ("complex", 1 + 1j), ("jax complex", jnp.asarray(1j)),
            ("array", np.array([0.1, 0.2])), ("None", None), ("bool", True), ("jax nan", jnp.asarray(NAN)),
            ("too low", -1e3), ("too high", 1e3 + 1)]


@pytest.mark.parametrize("name", MFAC_NAMES)
@pytest.mark.parametrize("label", [lab for lab, _ in MFAC_BAD])
def test_mfac_create_bad_value_is_a_named_error(name, label):
    value = dict(MFAC_BAD)[label]
    if label == "None" and name in ("n_hidden", "t_wt"):
        return  # None means "same as n_inputs / t_out"
    with pytest.raises(ValueError, match=name):
        MFACParams.create(**{name: value})


def test_mfac_create_checks_integers_and_flags():
    with pytest.raises(ValueError, match="n_inputs"):
        MFACParams.create(n_inputs=2.5)
    with pytest.raises(ValueError, match="anti_windup"):
        MFACParams.create(anti_windup="yes")
    p = MFACParams.create(n_inputs=jnp.asarray(4), k_c=np.float32(2.0), anti_windup=True)
    assert int(p.n_inputs) == 4 and float(p.k_c) == 2.0


@pytest.mark.parametrize("genes", ["abc", 1j * np.ones(5), np.full(5, NAN), np.full(4, 0.5), jnp.full(5, 1.5),
                                   None, jnp.full(5, -INF)], ids=repr)
@pytest.mark.parametrize("decode, d", [(mfac.decode_ch6, 5), (mfac.decode_ch7, 9)], ids=["ch6", "ch7"])
def test_mfac_decode_bad_genes_is_a_named_error(decode, d, genes):
    if isinstance(genes, (np.ndarray, jax.Array)) and genes.shape == (5,) and d == 9:
        genes = jnp.concatenate([jnp.asarray(genes), jnp.asarray(genes)[:4]])
    with pytest.raises(ValueError, match="genes"):
        decode(genes)


# ------------------------------------------------------------------ the traced path


def _bad_batch(obj, name, bad):
    """``obj`` as a batch of 2 whose member 1 has ``bad`` in field ``name`` (its last entry
    for a fin array), built past the constructor as a traced leaf would be."""
    def leaf(path, x):
        x = np.stack([np.asarray(x, np.float32)] * 2)
        if jax.tree_util.keystr(path) == f".{name}":
            if x.ndim == 1:
                x[1] = bad
            else:
                x[1, -1] = bad
        return jnp.asarray(x)
    return jax.tree_util.tree_map_with_path(leaf, obj)


TRACED = [(cls, name, label, bad) for cls, name in FIELDS for label, bad in _bad_values(cls._limits[name])]


@pytest.mark.parametrize("cls, name, label, bad", TRACED, ids=[f"{c.__name__}.{n}-{lab}" for c, n, lab, _ in TRACED])
def test_within_flags_a_traced_bad_member_under_jit_and_vmap(cls, name, label, bad):
    batch = _bad_batch(cls(**GOOD[cls]()), name, bad)
    ok = jax.jit(lambda t: validate.within(t, batch_last=False))(batch)
    assert ok.tolist() == [True, False]
    per_member = jax.jit(jax.vmap(lambda t: validate.within(t, batch_last=False)))(batch)
    assert per_member.tolist() == [True, False]


def _swims():
    servo, em = robots.servo_prototype(3), robots.electromagnetic_fish()
    mno = Matsuoka(a=2.5, b=2.5, c=1.0, tau=0.1, T=0.2, gain=0.3)
    return {"servo+sinusoid": (servo, Sinusoid(0.5, 1.0)), "em+pwr": (em, PWRSquareWave(2.0, 0.5)),
            "servo+matsuoka": (servo, mno)}


def _traced_cases():
    cases = []
    for swim, (fish, ctrl) in _swims().items():
        for part, obj in (("body", fish.body), ("fin", fish.fin), ("actuator", fish.actuator), ("controller", ctrl)):
            for name, rng in type(obj)._limits.items():
                for label, bad in _bad_values(rng):
                    cases.append((swim, part, name, label, bad))
    return cases


TRACED_SWIMS = _traced_cases()


_SWIM_CACHE = {}


def _traced_swim(swim):
    """One evaluate per swim kind: member 0 good, every other member one bad leaf (0.5 s)."""
    if swim not in _SWIM_CACHE:
        fish, ctrl = _swims()[swim]
        cases = [c for c in TRACED_SWIMS if c[0] == swim]
        B = len(cases) + 1
        leaves, treedef = jax.tree_util.tree_flatten_with_path((fish, ctrl))
        arrays = [np.broadcast_to(np.asarray(x, np.float32), (B,) + np.shape(x)).copy() for _, x in leaves]
        paths = [jax.tree_util.keystr(p) for p, _ in leaves]
        prefix = {"body": "[0].body.", "fin": "[0].fin.", "actuator": "[0].actuator.", "controller": "[1]."}
        for m, (_, part, name, _, bad) in enumerate(cases, 1):
            a = arrays[paths.index(prefix[part] + name)]
            if a.ndim == 1:
                a[m] = bad
            else:
                a[m, -1] = bad
        # rebuilt past the constructors, as a traced leaf reaches the simulator
        fish_b, ctrl_b = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(a) for a in arrays])
        m = fj.evaluate(fish_b, ctrl_b, 0.5, window_start=0.25, record_dt=0.05)
        within = np.asarray(validate.within((fish_b, ctrl_b), batch_last=False))
        _SWIM_CACHE[swim] = (jax.tree.map(np.asarray, m), within, {c[:4]: i for i, c in enumerate(cases, 1)})
    return _SWIM_CACHE[swim]


@pytest.mark.parametrize("case", TRACED_SWIMS, ids=[f"{s}-{p}.{n}-{lab}" for s, p, n, lab, _ in TRACED_SWIMS])
def test_traced_bad_member_is_flagged_infeasible_by_evaluate(case):
    m, within, index = _traced_swim(case[0])
    i = index[case[:4]]
    assert m["feasible"][0] and np.isfinite(m["speed"][0])  # the good member
    assert not within[i], "validate.within must flag it"
    assert not m["feasible"][i], f"a traced bad {case[1]}.{case[2]} = {case[4]} swims with speed {m['speed'][i]:.3g}"
    assert np.isnan(m["speed"][i]) and np.isnan(m["efficiency"][i])  # flagged: no numbers


def test_wrong_batch_shape_is_a_named_error():
    proto = robots.servo_prototype(3)
    with pytest.raises(ValueError, match="surge_mass"):
        fj.evaluate(proto.replace(body=proto.body.replace(surge_mass=np.full((2, 2), 0.25))), Sinusoid(0.5, 1.0), 0.5)
    with pytest.raises(ValueError, match="amplitude"):
        fj.evaluate(proto, Sinusoid(np.full((2, 2), 0.5), 1.0), 0.5)


# ------------------------------------------------------------------ settings and the CLI


@pytest.mark.parametrize("text, message", [
    ("generations=2.5", "is an integer, got 2.5"), ("generations=abc", "is an integer, got 'abc'"),
    ("generations=-2", "integer >= 0"), ("generations=true", "is an integer"),
    ("duration=NaN", "finite number"), ("duration=[1]", "finite number"), ("frequencies=3", "is a list"),
    ("frequencies=[0.3,\"x\"]", "list of finite numbers"), ("nosuch=1", "not a setting of 3.5"),
    ("generations", "KEY=VALUE"),
])
def test_cli_bad_setting_is_one_line_exit_2(capsys, text, message):
    assert cli.main(["run", "3.5", "--quick", "--set", text, "--out", "/nonexistent-never-written"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fishjax run: error: ") and message in err
    key = text.partition("=")[0]
    assert key in err


def test_cli_integer_setting_given_non_integer_is_an_error_from_the_shell():
    p = subprocess.run([sys.executable, "-m", "fishjax.cli", "run", "3.5", "--quick", "--set", "generations=2.5",
                        "--out", "/nonexistent-never-written"], capture_output=True, text=True)
    assert p.returncode == 2 and "generations" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert "Traceback" not in p.stderr


def test_cli_unknown_experiment_and_replicates(capsys):
    assert cli.main(["run", "9.9"]) == 2
    assert "unknown experiment '9.9'" in capsys.readouterr().err
    assert cli.main(["run", "3.5", "--quick", "--replicates", "0"]) == 2
    assert "--replicates" in capsys.readouterr().err


def test_cli_error_while_running_is_one_line_and_debug_shows_the_traceback(capsys, monkeypatch):
    def boom(*args, **kwargs):
        raise validate.ParameterError("n_segments must be an integer in [1, 15], got 100")

    monkeypatch.setattr(experiments, "run_experiment", boom)
    assert cli.main(["run", "3.5", "--quick", "--out", "/nonexistent-never-written"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ParameterError: n_segments must be an integer in [1, 15]" in err
    with pytest.raises(validate.ParameterError):
        cli.main(["run", "3.5", "--quick", "--debug", "--out", "/nonexistent-never-written"])
    with pytest.raises(validate.ParameterError):
        cli.main(["--debug", "run", "3.5", "--quick", "--out", "/nonexistent-never-written"])

    def wrapped(*args, **kwargs):  # how an error inside the search's pure_callback arrives
        raise RuntimeError("INTERNAL: CpuCallback error calling callback: Traceback (most recent call last):\n"
                           '  File "fin.py", line 1, in rectangular_fin\n'
                           "ParameterError: n_segments must be an integer in [1, 15], got 100")

    monkeypatch.setattr(experiments, "run_experiment", wrapped)
    assert cli.main(["run", "3.5", "--quick"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error: ParameterError: n_segments" in err and "CpuCallback" not in err


def test_run_experiment_checks_overrides_from_python():
    with pytest.raises(ValueError, match="generations"):
        experiments.run_experiment("3.5", "/nonexistent-never-written", quick=True, generations=2.5)
    e = experiments.get("3.5")
    assert e.check_setting("generations", 3.0) == 3 and isinstance(e.check_setting("duration", 4), float)
    assert e.parse_setting("frequencies", "[0.3, 1]") == [0.3, 1]
    assert math.isclose(e.parse_setting("duration", "2"), 2.0)
