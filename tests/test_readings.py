"""The model's open choices (``fishjax.readings``): selected explicitly, checked, recorded."""
import pytest

from fishjax import readings, robots
from fishjax.modes.feasibility import loop_amplitude


def test_primary_readings_are_the_defaults():
    assert readings.differing() == {}
    assert robots.servo_prototype().actuator.rate_limit == pytest.approx(1.79)
    assert float(robots.servo_prototype().fin.energy_consistent) == 1.0
    assert robots.chapter7_fish().body.drag_coefficient == pytest.approx(readings.CALIBRATED["chapter7_drag"])
    assert robots.electromagnetic_fish().actuator.rotor_inertia == readings.CALIBRATED["rotor_inertia"]


def test_other_readings_reach_the_robots_and_are_restored(monkeypatch):
    with readings.use(servo_rate_limit=1.97, energy_consistent=0.0, chapter7_amplitude_deg=20.0, chapter7_drag=0.04):
        assert robots.servo_prototype().actuator.rate_limit == pytest.approx(1.97)
        assert float(robots.servo_prototype().fin.energy_consistent) == 0.0
        assert robots.chapter7_fish().body.drag_coefficient == pytest.approx(0.04)
        assert loop_amplitude() == pytest.approx(0.349, abs=1e-3)
        assert set(readings.differing()) == {"servo_rate_limit", "energy_consistent", "chapter7_amplitude_deg",
                                             "chapter7_drag"}
    assert readings.differing() == {}
    monkeypatch.setenv("FISHJAX_READINGS", "servo_rate_limit=2.96")
    assert readings.get("servo_rate_limit") == 2.96 and readings.differing() == {"servo_rate_limit": 2.96}
    # eq. 3.3's s per joint instead of (N - 1) s: the 3-segment prototype fin's joints halve
    k = robots.servo_prototype().fin.joint_stiffness
    with readings.use(joints_in_series=0.0):
        assert float(robots.servo_prototype().fin.joint_stiffness[0]) == pytest.approx(0.5 * float(k[0]))
    # the Simulink robots have no rate limit under any reading
    assert robots.mfac_fish().actuator.rate_limit == robots.chapter7_fish().actuator.rate_limit == 1e3


@pytest.mark.parametrize("bad, match", [(dict(servo_rate=2.0), "unknown model reading 'servo_rate'"),
                                        (dict(energy_consistent=2.0), r"energy_consistent must be in \[0, 1\]"),
                                        (dict(servo_rate_limit="fast"), "must be a number")])
def test_bad_readings_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        with readings.use(**bad):
            pass


def test_a_run_records_the_readings_it_used_and_they_change_its_fingerprint(tmp_path):
    from fishjax.experiments import run_experiment
    from fishjax.report import fingerprint

    primary = run_experiment("3.1", tmp_path / "a", quick=True, progress=False)
    with readings.use(energy_consistent=0.0):
        other = run_experiment("3.1", tmp_path / "b", quick=True, progress=False)
    assert "readings" not in primary and other["readings"] == {"energy_consistent": 0.0}
    assert fingerprint(primary) != fingerprint(other)


def test_a_search_checkpoint_is_resumed_only_on_its_own_model(tmp_path, monkeypatch):
    """An unfinished search's checkpoint carries the model revision, readings and settings: a
    run on another of them (a sensitivity reading, a newer revision, a --set) starts afresh
    or refuses, never continues the old model's population."""
    from fishjax import revision
    from fishjax.experiments.common import checkpoint

    cfg = dict(runs=2, generations=5, resume=True, progress=False)
    ident = lambda **kw: checkpoint({**cfg, **kw}, tmp_path, "x")["identity"]
    base = ident()
    assert ident(resume=False, progress=True, checkpoint_every=3, generations=9) == base  # driven, extended: same run
    assert ident(max_power_mw=0.03) != base
    with readings.use(servo_rate_limit=2.15):
        assert ident() != base
    monkeypatch.setattr(revision, "MODEL_REVISION", revision.MODEL_REVISION + 1)
    assert ident() != base
