"""Speed and heading control toward waypoints (control.mimo, waypoints; experiment X.1)."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax.control import closed_loop, mimo
from fishjax.loops import waypoints as wp
from fishjax.loops.speed import DEFAULT_AMPLITUDE

FISH = fj.robots.chapter7_fish(0.08, 0.026, 3e9, 3)


def test_mimo_mfac_learns_a_coupled_linear_plant_and_tracks_it():
    """y(k+1) = 0.6 y(k) + 0.4 B u(k) in normalised units (a coupled first-order plant,
    steady-state gain B): the output settles on the reference of both channels."""
    B = np.asarray([[0.8, 0.3], [-0.2, 0.6]])
    p = mimo.MIMOMFACParams.create(eta=0.5, rho=(0.6, 0.6), lam=0.5, t_s=0.0, u_min=(-10, -10), u_max=(10, 10),
                                   y_scale=(1.0, 1.0), u_scale=(1.0, 1.0))
    s = mimo.mimo_mfac_init(p)
    y, r = np.zeros(2), np.asarray([1.0, -0.5])
    step = jax.jit(mimo.mimo_mfac_step)
    for _ in range(300):
        s, u = step(p, s, jnp.asarray(y), jnp.asarray(r))
        y = 0.6 * y + 0.4 * B @ np.asarray(u)
    np.testing.assert_allclose(y, r, atol=0.02)
    with pytest.raises(ValueError, match="eta"):
        mimo.MIMOMFACParams.create(eta=0.0)
    with pytest.raises(ValueError, match=r"phi0\[1\]\[1\]"):
        mimo.MIMOMFACParams.create(phi0=((0.5, 0.0), (0.0, -0.5)))


def _follow(course, kind="mfac", duration=25.0, **kw):
    p = mimo.MIMOMFACParams.create() if kind == "mfac" else mimo.pid_pair()
    return wp.follow(FISH, p, closed_loop.mimo_init(kind, p), course, duration, kind=kind, **kw)


# mfac at model revision 2: max 17, mean 5.0 deg
@pytest.mark.parametrize("kind, max_deg, mean_deg", [("pid", 5.0, 2.5), ("mfac", 20.0, 6.0)])
def test_a_straight_course_keeps_the_heading_and_reaches_its_waypoints(kind, max_deg, mean_deg):
    """Open loop the same fish drifts 6 deg in 25 s; the default MIMO MFAC (not evolved)
    oscillates about the line, within the bounds below; both stay within 1.5 cm of it."""
    out = _follow([[1.0, 0.0], [2.0, 0.0]], kind=kind)
    assert bool(out["reached"])
    psi = np.abs(np.asarray(out["record"]["psi"]))
    assert np.max(psi) < math.radians(max_deg) and np.mean(psi) < math.radians(mean_deg)
    assert float(out["cross_track"]) < 0.015  # m (mfac at model revision 2: 1.04 cm)


def test_a_mirrored_course_gives_the_mirrored_path():
    course = np.asarray([[0.8, 0.3], [1.6, -0.2]])
    a = _follow(course)
    b = _follow(course * (1, -1), amplitude=-DEFAULT_AMPLITUDE)  # the tail's phase mirrored too
    np.testing.assert_allclose(np.asarray(b["record"]["y"]), -np.asarray(a["record"]["y"]), atol=1e-4)
    np.testing.assert_allclose(np.asarray(b["record"]["x"]), np.asarray(a["record"]["x"]), atol=1e-4)
    assert abs(float(np.max(a["record"]["y"]))) > 0.1  # it did turn


def test_the_pid_pair_reaches_every_waypoint_of_a_turning_course_on_both_backends():
    course = [[1.0, 0.0], [1.4, 0.5]]  # (one duration and W: the tests share two compiled kernels)
    k = _follow(course, kind="pid", backend="cpu-kernel")
    j = _follow(course, kind="pid", backend="jax")
    assert bool(k["reached"])
    arrival = np.asarray(k["arrival"])
    assert np.all(np.diff(arrival) > 0)  # in order
    np.testing.assert_allclose(arrival, np.asarray(j["arrival"]), rtol=1e-3)
    np.testing.assert_allclose(float(k["energy"]), float(j["energy"]), rtol=1e-3)


@pytest.mark.parametrize("course, match", [([], "waypoints"), ([[1.0, np.nan]], "waypoints"),
                                           ([[1.0, 0.0, 0.0]], "waypoints"), ([1.0, 0.0], "waypoints")])
def test_bad_waypoints_are_refused(course, match):
    with pytest.raises(ValueError, match=match):
        _follow(course)


def test_bad_guidance_settings_are_refused():
    with pytest.raises(ValueError, match="radius"):
        _follow([[1.0, 0.0]], radius=-0.1)
    with pytest.raises(ValueError, match="kind"):
        wp.follow(FISH, None, None, [[1.0, 0.0]], kind="lqr")
    with pytest.raises(ValueError, match="genes"):
        mimo.decode_mimo(np.zeros((2, 5)))


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_x1_quick_experiment_writes_its_outputs(tmp_path):
    from fishjax.experiments import run_experiment

    s = run_experiment("X.1", tmp_path, quick=True, population=5, generations=1)
    for f in ("summary.json", "data.npz", "paths.png", "signals.png"):
        assert (tmp_path / f).exists()
    mfac = s["test"]["MIMO MFAC"]
    assert mfac["mirror_error_cm"] < 0.1  # the mirrored slalom is the mirror image
    assert set(mfac["cost_s"]) == {"slalom", "slalom, damaged", "mirrored slalom"}
    assert len(s["rows"]) == 6 and all(r["verdict"] == "-" for r in s["rows"])  # beyond the text: shown, not scored
