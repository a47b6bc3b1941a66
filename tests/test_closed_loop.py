"""Closed speed loop (fishjax.closed_loop): PID tracking, batching, zero reference, fin damage.

One batched configuration (6 members) and one single-member configuration, so only two
compilations: 3-segment mfac_fish, dt = 2 ms, 15 s horizon.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax.control.pid import PIDParams, pid_init
from fishjax.loops.speed import track
from fishjax.robots import mfac_fish
from fishjax.units import CM, GPA

DT, DURATION, WINDOW = 2e-3, 15.0, 10.0
REF = 10 * CM  # m/s
SWITCH = 5.0  # s, fin damage time of the damaged member

FIN_A = mfac_fish(n_segments=3, min_aspect=0)  # 7.6 cm, 3.0 GPa
FIN_B = mfac_fish(n_segments=3, length=5.2 * CM, modulus=2.1 * GPA, min_aspect=0)  # damaged
PID_A = PIDParams.create(k_p=10.0, k_i=10.0, t_s=0.1)  # tuned by a small grid (k_p 5-40, k_i 2-20)
PID_B = PIDParams.create(k_p=40.0, k_i=20.0, t_s=0.1)

# members: 0-3 = {PID_A, PID_B} x {FIN_A, FIN_B} at REF; 4 = zero reference; 5 = damage at SWITCH
FISH = [FIN_A, FIN_B, FIN_A, FIN_B, FIN_A, FIN_A]
AFTER = [FIN_A, FIN_B, FIN_A, FIN_B, FIN_A, FIN_B]
PIDS = [PID_A, PID_A, PID_B, PID_B, PID_A, PID_A]
REFS = [REF, REF, REF, REF, 0.0, REF]
SWITCHES = [np.inf] * 5 + [SWITCH]

stack = lambda trees: jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *trees)


def run_one(i, switch_time=None):
    return track(FISH[i], PIDS[i], pid_init(PIDS[i]), None, DURATION, kind="pid",
                 reference_args=REFS[i], fish_after=AFTER[i],
                 switch_time=SWITCHES[i] if switch_time is None else switch_time,
                 dt=DT, window_start=WINDOW)


@pytest.fixture(scope="module")
def batched():
    return _batched()


def _batched():
    params = stack(PIDS)
    return track(stack(FISH), params, jax.vmap(pid_init)(params), None, DURATION, kind="pid",
                 reference_args=jnp.array(REFS), fish_after=stack(AFTER),
                 switch_time=jnp.array(SWITCHES), dt=DT, window_start=WINDOW)


def test_pid_tracks_constant_reference(batched):
    assert bool(np.all(np.asarray(batched["feasible"])))
    for i in range(4):
        # mean |e| over the last third; measured ~0.19 cm/s (2 %) for PID_A on FIN_A
        assert float(batched["mae"][i]) < 0.06 * REF, (i, float(batched["mae"][i]))
    rec = batched["record"]
    late = np.asarray(rec["t"][0]) >= WINDOW
    y = np.asarray(rec["y"][0])[late]
    assert abs(y.mean() - REF) < 0.03 * REF
    u = np.asarray(rec["u"][:4])
    assert np.all((u >= 0.0) & (u <= 3.5))
    assert np.all(u[:, late].mean(axis=1) > 0.5)  # it actually beats the tail


def test_batch_equals_members(batched):
    for i in range(4):
        one = run_one(i)
        np.testing.assert_allclose(np.asarray(one["mae"]), np.asarray(batched["mae"][i]), rtol=1e-4)
        for k in ("y", "u"):
            np.testing.assert_allclose(np.asarray(one["record"][k]), np.asarray(batched["record"][k][i]),
                                       rtol=1e-4, atol=1e-6)


def test_zero_reference_stays_at_rest(batched):
    rec = batched["record"]
    assert np.max(np.abs(np.asarray(rec["u"][4]))) < 1e-3  # Hz
    assert np.max(np.abs(np.asarray(rec["y"][4]))) < 1e-3  # m/s
    assert float(batched["mae"][4]) < 1e-3


def test_damage_switch_time(batched):
    never = run_one(5, switch_time=1e6)  # beyond the horizon: the undamaged run
    undamaged = run_one(0)
    for k in ("y", "u"):
        np.testing.assert_array_equal(np.asarray(never["record"][k]), np.asarray(undamaged["record"][k]))
    t = np.asarray(batched["record"]["t"][5])
    y_dam, y_ok = np.asarray(batched["record"]["y"][5]), np.asarray(batched["record"]["y"][0])
    before = t <= SWITCH
    np.testing.assert_allclose(y_dam[before], y_ok[before], rtol=1e-4, atol=1e-6)
    assert np.max(np.abs(y_dam[~before] - y_ok[~before])) > 1e-3  # the fin changed after SWITCH
    u = np.asarray(batched["record"]["u"])
    assert u[5, t >= WINDOW].mean() > u[0, t >= WINDOW].mean()  # the smaller fin beats faster
