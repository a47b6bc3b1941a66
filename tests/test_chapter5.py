"""Chapter 5: the electromagnetic actuator, the PWR drive and experiments 5.1-5.3 (quick).

Every swim here uses 5.1's quick settings on one device (``e5_1.NSGA_QUICK``), so the
simulator compiles once for the whole file (and for the quick experiment runs)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from quick_runs import check_quick_outputs, run_quick

import fishjax as fj
from fishjax.control.signals import PWRSquareWave
from fishjax.experiments.chapter5 import e5_1
from fishjax.physics.model import ElectromagneticActuator, Fish, Servo

pytestmark = pytest.mark.slow  # quick experiments: the fast tier (-m 'not slow') leaves them out

CFG = e5_1.NSGA_QUICK
LIMIT_DEG = 38.0
# (frequency Hz, PWR, length cm, height cm, spring N m/rad); 16 members = one compiled shape
CASES = [
    (3.8, 0.0, 3.8, 1.0, 5e-5),  # 0: PWR 0, best-speed fin
    (3.8, 0.1, 3.8, 1.0, 5e-5),  # 1-5: Table 5.2 best speed, PWR swept
    (3.8, 0.3, 3.8, 1.0, 5e-5),
    (3.8, 0.5, 3.8, 1.0, 5e-5),
    (3.8, 0.75, 3.8, 1.0, 5e-5),
    (3.8, 1.0, 3.8, 1.0, 5e-5),
    (0.5, 0.4, 3.4, 1.0, 5e-5),  # 6: Fig 5.5's drive (one long pulse, then coil off)
    (5.0, 1.0, 4.0, 1.3, 5e-5),  # 7: largest fin, fastest full drive
    (5.0, 1.0, 1.2, 0.4, 1e-1),  # 8: small stiff fin
    (2.0, 1.0, 3.0, 1.0, 1e-3),  # 9
    (1.1, 0.12, 3.0, 1.0, 94e-6),  # 10: Table 5.2 best energy
    (4.0, 0.2, 3.4, 1.0, 5e-5),  # 11-15: duty checks
    (2.5, 0.6, 3.4, 1.0, 5e-5),
    (1.0, 0.9, 3.4, 1.0, 5e-5),
    (5.0, 0.4, 3.4, 1.0, 5e-5),  # 14: section 5.2's 40 ms activation (5 Hz, PWR 0.4)
    (3.0, 0.8, 3.4, 1.0, 5e-5),
]


@pytest.fixture(scope="module")
def swims():
    c = np.array(CASES, np.float32).T
    fish = fj.robots.electromagnetic_fish(c[2] / 100, c[3] / 100, c[4])
    ctrl = PWRSquareWave(jnp.asarray(c[0]), jnp.asarray(c[1]))
    m = fj.evaluate(fish, ctrl, CFG["duration"], window_start=CFG["window_start"], dt=CFG["dt"],
                    record_dt=CFG["record_dt"])
    return jax.tree.map(np.asarray, m)


def test_fish_accepts_either_actuator_and_the_older_keyword():
    proto = fj.robots.servo_prototype()
    em = ElectromagneticActuator()
    assert isinstance(proto.actuator, Servo) and proto.servo is proto.actuator
    assert proto.replace(servo=em).actuator is em and proto.replace(actuator=em).actuator is em
    assert Fish(proto.body, proto.fin, servo=em).actuator is em
    with pytest.raises(TypeError, match="actuator"):
        Fish(proto.body, proto.fin)
    with pytest.raises(ValueError, match=r"pwr \(-\) must be finite and in \[0, 1\]"):
        PWRSquareWave(2.0, 1.5)
    with pytest.raises(ValueError, match="amplitude_limit"):
        ElectromagneticActuator(amplitude_limit=3.0)


def test_pwr_zero_gives_no_motion(swims):
    rec = swims["record"]
    for k in ("hinge", "tip", "x", "y", "psi"):
        assert np.max(np.abs(rec[k][0])) < 1e-9, k
    assert swims["speed"][0] < 1e-9
    assert np.max(np.abs(rec["hinge"][1])) > np.radians(5)  # the same fin moves with PWR 0.1


def test_amplitude_never_exceeds_the_stop(swims):
    hinge = np.degrees(np.abs(swims["record"]["hinge"]))
    assert np.all(swims["feasible"]), swims["feasible"]
    # the stop is a stiff contact: chapter-5-sized fins overshoot 38 degrees by < 2 degrees,
    # the light 1.2 x 0.4 cm fin (member 8) hits it fastest and by a little more
    assert np.delete(hinge, 8, 0).max() <= LIMIT_DEG + 2.0, hinge.max(1)
    assert hinge[8].max() <= LIMIT_DEG + 5.0, hinge.max(1)
    full = [5, 7, 8, 9]  # full drive: the coil really pushes the fin to the stop
    assert np.all(hinge[full].max(1) >= LIMIT_DEG - 1.0), hinge[full].max(1)


def test_rise_faster_than_fall(swims):
    """Fig 5.5's drive: the coil torque lifts the fin, only the centering magnet returns it."""
    t, h = swims["record"]["t"][6], np.degrees(swims["record"]["hinge"][6])
    pulse_end = 0.4 / (2 * 0.5)  # PWR 0.4 at 0.5 Hz: +3.3 V for 0.4 s
    on, off = t < pulse_end, (t >= pulse_end) & (t < 1.0)
    peak = h[on].max()
    assert peak > LIMIT_DEG - 1.0
    rise = t[on][np.argmax(h[on] >= 0.9 * peak)] - t[on][np.argmax(h[on] >= 0.1 * peak)]
    fall = t[off][np.argmax(h[off] <= 0.1 * peak)] - t[off][np.argmax(h[off] <= 0.9 * peak)]
    assert 0 < rise < fall, (rise, fall)


def test_a_40_ms_pulse_does_not_complete_a_stroke(swims):
    """Section 5.2: a 40 ms activation (5 Hz, PWR 0.4) "is not enough time to rotate the caudal
    fin" (driven steadily: the record after the start's transient, in which the first pulse
    coasts the fin from rest almost to the stop); on the same fin, 133 ms pulses (3 Hz, PWR 0.8)
    reach the stop."""
    steady = swims["record"]["t"][0] >= CFG["window_start"]
    hinge = np.degrees(np.abs(swims["record"]["hinge"][:, steady]))
    assert hinge[14].max() < 0.75 * LIMIT_DEG, hinge[14].max()  # ~23 deg
    assert hinge[15].max() >= LIMIT_DEG - 1.0, hinge[15].max()


def test_power_proportional_to_pwr(swims):
    """The simulated coil is driven for the fraction PWR of the time, so mean power P_max x PWR."""
    c = np.array(CASES)
    cmd = swims["record"]["command"]
    duty = np.mean(np.abs(cmd) > 0.5 * 3.3, axis=1)
    np.testing.assert_allclose(duty, c[:, 1], atol=0.03)
    act = ElectromagneticActuator()
    np.testing.assert_allclose(act.mean_power(c[:, 1]), act.max_power * duty, atol=0.03 * act.max_power)
    assert act.mean_power(0.5) == pytest.approx(0.120)  # 120 mW at PWR 0.5 (section 5.2)


def test_best_speed_design_swims_faster_with_longer_pulses(swims):
    """PWR 0.1 -> 1.0 on the Best Speed design: a longer drive never slows it, and the full
    drive beats the shortest pulse clearly (a 13 ms pulse cannot swing the fin: the coil
    needs ~50 ms, docs/chapter5.md)."""
    v = swims["speed"][1:6]
    assert np.all(np.isfinite(v))
    assert np.all(np.diff(v) > -0.02 * v.max()), v
    assert v[-1] > 1.1 * v[0], v


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run_quick(tmp_path_factory.mktemp("ch5"), ("5.1", "5.2", "5.3"))


@pytest.mark.parametrize("eid", ["5.1", "5.2", "5.3"])
def test_quick_runs_write_their_outputs(results, eid):
    d = results / eid
    s = check_quick_outputs(d, eid)
    assert len(list(d.glob("*.png"))) >= 2
    with np.load(d / "data.npz") as z:
        assert len(z.files) > 0
    if eid == "5.1":
        with np.load(d / "data.npz") as z:
            q = e5_1.NSGA_QUICK
            assert z["genes"].shape == (q["generations"], q["runs"], q["population"], 5)
            ok = z["constraints"][..., 0] <= 0
            assert np.all(np.isclose(z["objectives"][..., 1], e5_1.P_MAX * e5_1.TABLE_5_1.decode(z["genes"])["pwr"]))
            assert np.all(z["objectives"][..., 0][ok] >= 0)
    if eid in ("5.2", "5.3"):
        assert s["source"].startswith("5.1")  # read 5.1's output instead of re-running, and record which
        assert s["sources"]["5.1"]["mode"] == "quick"
    if eid == "5.3":  # the morphology-optimum claim is judged around our own evolved fastest design
        assert set(s["morphology_slows_evolved_fastest"]) == {"length", "height", "spring"}
        assert set(s["evolved_fastest_design"]) == set(e5_1.TABLE_5_1.names)
