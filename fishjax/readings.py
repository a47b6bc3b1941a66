"""The model's open choices: where the dissertation leaves a modelling choice open, the reading
fishjax uses (argued from the text in docs/, before its verdicts were seen) and the others
docs/sensitivity.md re-judges beside it.

Each choice is read where a robot is built (``robots``, ``physics.fin``, ``modes``), never
inside the compiled step, so a run's model is fixed when it starts. The primary readings are
the defaults; ``FISHJAX_READINGS="servo_rate_limit=1.97,energy_consistent=0"`` (or
``with readings.use(servo_rate_limit=1.97):``) selects others for a sensitivity run, and every
run records the readings it used that differ from the primary ones (``summary["readings"]``),
so a sensitivity run never passes for a primary one. Free of JAX.

| choice | primary | others | argued in |
|---|---|---|---|
| ``energy_consistent`` | 1 (passive reactive forces) | 0 (eqs. 3.1-3.2 as written) | docs/model.md, "Passivity" |
| ``servo_rate_limit`` (rad/s) | 2.47 (midpoint of the text's bracket) | 1.97, 2.96 (its ends) | docs/model.md, "Servo" |
| ``chapter7_amplitude_deg`` | 55 (7.1's base system, C_D 0.171) | 20 (chapter 6's NCO, C_D re-fitted there) | docs/chapter7.md |

Chapter 4's MAX_POWER (``max_power_mw``) and chapter 6's T_s floor (``t_s_min``) are run
settings, overridden like any other (``--set``).
"""
from __future__ import annotations

import contextlib
import os

PRIMARY = dict(energy_consistent=1.0, servo_rate_limit=2.47, chapter7_amplitude_deg=55.0)
#: The other readings docs/sensitivity.md re-judges.
ALTERNATIVES = dict(energy_consistent=(0.0,), servo_rate_limit=(1.97, 2.96), chapter7_amplitude_deg=(20.0,))
#: Valid values of each choice (closed ranges).
LIMITS = dict(energy_consistent=(0.0, 1.0), servo_rate_limit=(0.1, 1e3), chapter7_amplitude_deg=(1.0, 55.0))
#: Chapter 7's drag coefficient for each loop amplitude (scripts/calibrate.py: the base fin's
#: best gait at that amplitude and below reaches section 7.1's 22 cm/s).
CHAPTER7_DRAG = {55.0: 0.171, 20.0: 0.0397}


def chapter7_drag() -> float:
    """Chapter 7's drag coefficient for the current loop amplitude (``CHAPTER7_DRAG``)."""
    amplitude = get("chapter7_amplitude_deg")
    if amplitude not in CHAPTER7_DRAG:
        raise ValueError(f"chapter7_amplitude_deg has a fitted drag coefficient only at {sorted(CHAPTER7_DRAG)} deg, "
                         f"got {amplitude:g}: run scripts/calibrate.py for it")
    return CHAPTER7_DRAG[amplitude]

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
        if name not in PRIMARY:
            raise ValueError(f"unknown model reading {name!r}; the open choices are {sorted(PRIMARY)}")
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
    """Every choice's reading now: the primary ones, then ``$FISHJAX_READINGS``, then ``use``."""
    return {**PRIMARY, **_checked(_parse(os.environ.get("FISHJAX_READINGS", ""))), **_override}


def get(name: str) -> float:
    """The current reading of one choice (``PRIMARY`` unless overridden)."""
    return current()[name]


def differing() -> dict:
    """The readings that differ from the primary ones (what a run records)."""
    return {k: v for k, v in current().items() if v != PRIMARY[k]}


@contextlib.contextmanager
def use(**values):
    """Select other readings inside a ``with`` block (robots built inside it use them)."""
    global _override
    before = _override
    _override = {**_override, **_checked(values)}
    try:
        yield
    finally:
        _override = before
