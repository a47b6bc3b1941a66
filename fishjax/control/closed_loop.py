"""Closed-loop controllers as init / step pairs (the optax pattern), and the one registry of
the ``kind=`` names the loops accept.

A controller is a hashable object (a frozen dataclass without fields is enough) with

    init(params, *args) -> state
    step(params, state, measurement, reference, dt) -> (command, state)

for one member (the loops vmap ``step`` over the batch); ``dt`` (s) is the physics step, so
a sampled controller holds its command between samples. ``fishjax.track`` passes the speed
(m/s) and its reference and applies the command as the NCO frequency (Hz);
``fishjax.follow`` passes (surge m/s, heading rad) and applies (frequency Hz, turn rad).
A new controller is its own module with such an object, passed as ``controller=`` (or
registered here by name with ``register``).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import jax.numpy as jnp

from . import mimo
from .mfac import is_sampling_instant, mfac_control, mfac_init
from .pid import pid_control, pid_init


class ClosedLoopController(Protocol):
    """What the closed loops call: ``init`` a state, ``step`` it once per physics step."""

    def init(self, params, *args) -> Any: ...

    def step(self, params, state, measurement, reference, dt) -> tuple[Any, Any]: ...


@dataclasses.dataclass(frozen=True)
class MFAC:
    """The SISO MFAC (``mfac.mfac_control``) on the error ``reference - measurement``."""

    def init(self, params, key, **kwargs):
        return mfac_init(key, params, **kwargs)

    def step(self, params, state, measurement, reference, dt):
        state, u = mfac_control(params, state, reference - measurement, dt)
        return u, state


@dataclasses.dataclass(frozen=True)
class PID:
    """The SISO PID (``pid.pid_control``) on the error ``reference - measurement``."""

    def init(self, params):
        return pid_init(params)

    def step(self, params, state, measurement, reference, dt):
        state, u = pid_control(params, state, reference - measurement, dt)
        return u, state


@dataclasses.dataclass(frozen=True)
class MIMOMFAC:
    """The two-channel MFAC (``mimo.mimo_mfac_step``, sampled every ``params.t_s``)."""

    def init(self, params, u0=(0.0, 0.0)):
        return mimo.mimo_mfac_init(params, u0)

    def step(self, params, state, measurement, reference, dt):
        do = is_sampling_instant(state.step, params.t_s, dt)
        new, u = mimo.mimo_mfac_step(params, state, measurement, reference, do_output=do)
        return u, new.replace(step=state.step + 1)


@dataclasses.dataclass(frozen=True)
class PIDPair:
    """Two PIDs (``mimo.PIDPair``): speed error -> frequency, wrapped heading error -> turn."""

    def init(self, params):
        return mimo.pid_pair_init(params)

    def step(self, params, state, measurement, reference, dt):
        y, r = measurement, reference
        s1, u1 = pid_control(params.speed, state.speed, r[0] - y[0], dt)
        s2, u2 = pid_control(params.heading, state.heading, mimo.wrap(r[1] - y[1]), dt)
        return jnp.stack([u1, u2]), mimo.PIDPair(s1, s2)


#: ``kind`` name -> controller, per number of channels (1: ``track``, 2: ``follow``)
CONTROLLERS: dict[int, dict[str, ClosedLoopController]] = {1: {"mfac": MFAC(), "pid": PID()},
                                                          2: {"mfac": MIMOMFAC(), "pid": PIDPair()}}


def register(kind: str, controller: ClosedLoopController, channels: int = 1) -> None:
    """Make ``kind=`` name ``controller`` in the loops of ``channels`` channels."""
    CONTROLLERS[channels][kind] = controller


def controller(kind, channels: int = 1) -> ClosedLoopController:
    """The controller ``kind`` names (a controller object passes through); raises naming it."""
    if not isinstance(kind, str):
        if not (callable(getattr(kind, "init", None)) and callable(getattr(kind, "step", None))):
            raise ValueError(f"a controller needs init and step methods, got {kind!r}")
        return kind
    known = CONTROLLERS[channels]
    if kind not in known:
        raise ValueError(f"kind must be {' or '.join(repr(k) for k in known)}, got {kind!r}")
    return known[kind]


def mimo_init(kind, params):
    """Initial state of a two-channel (speed, heading) ``kind`` controller ("mfac", "pid" or a
    controller object) for :func:`fishjax.follow`."""
    return controller(kind, 2).init(params)
