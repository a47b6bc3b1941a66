"""Judges beyond the dissertation, chapter "X" (X.1): information rows only."""
from __future__ import annotations

from .rules import INFO, judges


@judges("X.1")
def _jx_1(s):
    """Beyond the dissertation: no claim to test; the measured comparison, information only."""
    for swim in ("slalom", "slalom, damaged", "mirrored slalom"):
        yield (f"{swim}: cost, MIMO MFAC / PID (s; finish time + 20 s per m of cross-track)", "-",
               lambda swim=swim: (" / ".join(f"{s['test'][c]['cost_s'][swim]:.1f}" for c in ("MIMO MFAC", "PID")),
                                  INFO))
    yield ("slalom: mean cross-track, MIMO MFAC / PID (cm)", "-",
           lambda: (" / ".join(f"{s['test'][c]['cross_track_cm']['slalom']:.1f}" for c in ("MIMO MFAC", "PID")),
                    INFO))
    yield ("slalom: actuator energy, MIMO MFAC / PID (J)", "-",
           lambda: (" / ".join(f"{s['test'][c]['energy_j']['slalom']:.2f}" for c in ("MIMO MFAC", "PID")), INFO))
    yield ("mirrored slalom: largest deviation from the mirror image, MIMO MFAC / PID (cm)", "-",
           lambda: (" / ".join(f"{s['test'][c]['mirror_error_cm']:.2g}" for c in ("MIMO MFAC", "PID")), INFO))
