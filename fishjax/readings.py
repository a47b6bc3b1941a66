"""The model's open choices and its calibrated constants, in one place.

Where the dissertation leaves a modelling choice open, ``PRIMARY`` holds the reading fishjax
uses (argued from the text in docs/, before its verdicts were seen) and ``ALTERNATIVES`` the
others docs/sensitivity.md re-judges beside it:

| choice | primary | others | argued in |
|---|---|---|---|
| ``energy_consistent`` | 1 (passive reactive forces) | 0 (eqs. 3.1-3.2 as written) | docs/model.md, "Passivity" |
| ``servo_rate_limit`` (rad/s) | 1.79 (midpoint of the text's bracket for our position servo, 1.43-2.15) | 1.43, 2.15 (its ends); 1.57 (the midpoint of a mis-computed bracket, revision 3's first); 1.97, 2.47, 2.96 (the bracket of a rate-clip law, its ends and midpoint) | docs/model.md, "Servo" |
| ``chapter7_amplitude_deg`` | 55 (7.1's base system) | 20 (chapter 6's NCO) | docs/chapter7.md |
| ``joints_in_series`` | 1 (eq. 3.3's s is the whole fin's: each of the N - 1 joints gets (N - 1) s) | 0 (each joint gets s) | docs/model.md, docs/sensitivity.md |

``CALIBRATED`` holds the constants fitted on one number of the text each (the drag
coefficients, the coil's rotor inertia, chapter 4's MAX_POWER rule), under the primary
readings (scripts/calibrate.py; docs/model.md). Another reading is judged with its own fits
(scripts/sensitivity.py refits them under it) and passes them the same way.

Each value is read where a robot is built (``robots``, ``physics.fin``, ``modes``), never
inside the compiled step, so a run's model is fixed when it starts. The defaults hold unless
``FISHJAX_READINGS="servo_rate_limit=1.97,prototype_drag=1.1"`` or ``with readings.use(...):``
selects others; every run records what differs from the defaults (``summary["readings"]``,
part of its settings fingerprint), so a sensitivity run never passes for a primary one.
Chapter 6's T_s floor (``t_s_min``) is a run setting, overridden with ``--set``. Free of JAX.
"""
from __future__ import annotations

import contextlib
import os

PRIMARY = dict(energy_consistent=1.0, servo_rate_limit=1.79, chapter7_amplitude_deg=55.0, joints_in_series=1.0)
#: The other readings docs/sensitivity.md re-judges.
ALTERNATIVES = dict(energy_consistent=(0.0,), servo_rate_limit=(1.43, 2.15, 1.57, 1.97, 2.47, 2.96), chapter7_amplitude_deg=(20.0,),
                    joints_in_series=(0.0,))
#: Fitted under the primary readings by scripts/calibrate.py (model revision 2; the prototype's
#: and the chapter-5 fish's C_D, the rotor and MAX_POWER again for revision 3), rounded.
CALIBRATED = dict(
    prototype_drag=0.922,  # C_D of the servo prototype: Table 3.1's 0.9 Hz speed, 3.02 cm/s
    mfac_drag=0.14,  # C_D of the chapter-6 fish: its 15 cm/s top speed at 20 deg
    chapter7_drag=0.171,  # C_D of the chapter-7 fish: 7.1's ~22 cm/s best gait (<= the loop amplitude)
    electromagnetic_drag=0.0632,  # C_D of the chapter-5 fish: Table 5.2 Best Speed's 8.6 cm/s
    rotor_inertia=2.27e-6,  # kg m^2, the coil's rotor: section 5.2's 50 ms shortest stroke at 5 Hz
    max_power_mw=0.0509,  # chapter 4's MAX_POWER by the rule of docs/chapter4.md
)
DEFAULTS = {**PRIMARY, **CALIBRATED}
#: Valid values (closed ranges).
LIMITS = dict(energy_consistent=(0.0, 1.0), servo_rate_limit=(0.1, 1e3), chapter7_amplitude_deg=(1.0, 55.0),
              joints_in_series=(0.0, 1.0),
              prototype_drag=(1e-4, 1e2), mfac_drag=(1e-4, 1e2), chapter7_drag=(1e-4, 1e2),
              electromagnetic_drag=(1e-4, 1e2), rotor_inertia=(0.0, 1e-3), max_power_mw=(1e-6, 1e6))

_override: dict = {}


def _parse(text: str) -> dict:
    out = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        name, _, value = item.partition("=")
        out[name.strip()] = value
    return out


def _checked(values: dict) -> dict:
    out = {}
    for name, value in values.items():
        if name not in DEFAULTS:
            raise ValueError(f"unknown model reading {name!r}; the open choices are {sorted(PRIMARY)} and the "
                             f"calibrated constants {sorted(CALIBRATED)}")
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"model reading {name} must be a number, got {value!r}") from None
        lo, hi = LIMITS[name]
        if not lo <= x <= hi:
            raise ValueError(f"model reading {name} must be in [{lo:g}, {hi:g}], got {x:g}")
        out[name] = x
    return out


def current() -> dict:
    """Every choice and constant now: the defaults, then ``$FISHJAX_READINGS``, then ``use``."""
    return {**DEFAULTS, **_checked(_parse(os.environ.get("FISHJAX_READINGS", ""))), **_override}


def get(name: str) -> float:
    """The current value of one choice or calibrated constant."""
    return current()[name]


def differing() -> dict:
    """What differs from the defaults (what a run records)."""
    return {k: v for k, v in current().items() if v != DEFAULTS[k]}


def as_text(values: dict) -> str:
    """``values`` in the ``$FISHJAX_READINGS`` form (``name=value,...``)."""
    return ",".join(f"{k}={v:.6g}" for k, v in sorted(values.items()))


@contextlib.contextmanager
def use(**values):
    """Select other readings or constants inside a ``with`` block (robots built inside use them)."""
    global _override
    before = _override
    _override = {**_override, **_checked(values)}
    try:
        yield
    finally:
        _override = before
