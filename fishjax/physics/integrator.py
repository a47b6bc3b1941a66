"""The integrator: classical RK4 and the choice of its step from the fin's joint rates.

The fixed step a fin can be integrated with depends on its stiffest joint: ``default_dt``
(by segment count), ``stable_dt`` / ``default_step`` (halved from a base until the fastest
joint rate x dt <= ``STABLE_RATE_DT``) and ``warn_if_unstable`` for an explicit step
(docs/model.md). The loops that use them live in ``fishjax.loops``.
"""
from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .. import validate
from .fin import joint_rates

DEFAULT_DT = 1e-3  # s; chosen by the convergence study in docs/model.md (N <= 9)
#: (most segments, dt s): the default step for finer fins. Measured on the prototype fin,
#: 0.1-10 GPa, 30 deg at 0.9 Hz: at 1 ms 2 of 16 moduli diverge at N = 10 and
#: 7 at N = 15; at 0.5 ms all swim up to N = 12; 0.25 ms for N = 13-15.
STABLE_DT = ((9, 1e-3), (12, 5e-4), (15, 2.5e-4))


def default_dt(n_segments: int) -> float:
    """The default RK4 step (s) for a fin of ``n_segments`` (see ``STABLE_DT``)."""
    for most, dt in STABLE_DT:
        if n_segments <= most:
            return dt
    return STABLE_DT[-1][1]
#: RK4 step bound: fastest joint rate (``fin.joint_rates``) x dt <= this. Measured on the
#: chapter-7 3-segment fins: at 2 ms a 3 cm x 0.5 cm, 3 GPa fin (rate x dt 1.03)
#: swims as at 0.25 ms, while a 2 cm x 0.5 cm, 0.825 GPa fin (1.21) swims a spurious, bounded
#: 4.9 cm/s at every frequency (0.02-0.43 cm/s at 1 ms and below) that no divergence test
#: catches; 0.5 keeps a factor 2 from that edge.
STABLE_RATE_DT = 0.5


def stable_dt(fin, dt_max: float, limit: float = STABLE_RATE_DT):
    """Per member, the largest ``dt_max / 2**k`` (k >= 0) with fastest joint rate x dt <=
    ``limit``: an array over the fin's batch shape (s)."""
    k = np.maximum(0, np.ceil(np.log2(np.maximum(fastest_rate(fin) * dt_max / limit, 1e-300))))
    return dt_max / 2.0 ** k


def fastest_rate(fin):
    """Per member, the fastest joint rate (rad/s, ``fin.joint_rates``; 0 without joints)."""
    return np.asarray(np.max(joint_rates(fin), axis=-1, initial=0.0), float)


#: The default step halves at most this often (a fin that needs a step 2**8 = 256 times finer
#: than the default is an error that names the step, not a silent 256-fold slower swim).
MAX_HALVINGS = 8


def default_step(fin, base: float):
    """The default RK4 step (s) of each member of ``fin`` (leaves batch-first, (..., N)):
    ``base`` where its fastest joint rate x ``base`` <= ``STABLE_RATE_DT``, else halved to
    that bound (``stable_dt``).

    Chosen, not refused: fins in the documented ranges (N = 1..15, moduli up to 1e12 Pa on
    the prototype fin, commands up to 720 deg at 20 Hz) diverge at any fixed table step once
    stiff enough (the chain's fastest mode is ~4 x the joint rate at N >= 9, and RK4
    diverges at rate x dt 0.70-0.75; measured, docs/model.md), so a step from the fin lets
    them swim where an error would only move the same computation to the caller; a fin fine
    at ``base`` keeps exactly ``base`` (bit-identical results). 0.5 is chapter 7's bound
    (accurate there, a factor 1.4 inside the divergence edge). A member whose parameters are
    out of range (``validate.within``: flagged infeasible anyway) keeps ``base``. Raises
    ``ParameterError`` naming the ``dt`` to pass when a fin would need more than
    ``MAX_HALVINGS`` halvings. Returns an array over the fin's batch shape."""
    steps = np.where(np.asarray(validate.within(fin, batch_last=False)), stable_dt(fin, base), base)
    if np.any(steps < base / 2.0 ** MAX_HALVINGS):
        i = np.unravel_index(int(np.argmin(steps)), steps.shape)
        member = f"member {[int(j) for j in i]}" if steps.ndim else "the fin"
        raise validate.ParameterError(
            f"dt: {member} is too stiff for a default step: its fastest joint rate "
            f"{fastest_rate(fin)[i]:.3g} rad/s needs dt <= {steps[i]:.3g} s (rate x dt <= {STABLE_RATE_DT}), "
            f"1/{base / steps[i]:.0f} of the default {base:g} s; pass dt={float(steps[i])!r} explicitly "
            "(or a softer fin)")
    return steps


def warn_if_unstable(fin, dt: float) -> None:
    """Warn (once per message) when a member of ``fin`` (leaves batch-first) has fastest
    joint rate x ``dt`` above ``STABLE_RATE_DT`` (an explicit step the fin is too stiff for)."""
    product = fastest_rate(fin) * dt
    bad = int(np.sum(np.asarray(validate.within(fin, batch_last=False)) & (product > STABLE_RATE_DT)))
    if bad:
        warnings.warn(f"dt={dt:g} s is too coarse for {bad} member(s) (fastest joint rate x dt up to "
                   f"{float(np.max(product)):.2f} > {STABLE_RATE_DT}): their swims can be spurious; pass "
                   "max_dt instead of dt for a step chosen per member", RuntimeWarning, stacklevel=3)


_RK4_NODES = (0.0, 0.5, 0.5, 1.0)
_RK4_WEIGHTS = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def rk4_step(rhs, t, y, dt):
    """One classical RK4 step of ``y' = rhs(t, y)[0]`` (``rhs`` returns ``(dy, aux)``; y any
    pytree). Returns ``(y(t + dt), aux of the first stage)``. The four stages run as a
    4-iteration ``lax.scan`` over one traced ``rhs``, so XLA compiles the right-hand side
    once instead of four times (compile time drops about 3x; run time is unchanged within
    noise, see docs/model.md)."""
    zeros = jax.tree.map(jnp.zeros_like, y)

    def stage(carry, node_weight):
        acc, k_prev = carry
        node, weight = node_weight
        k, aux = rhs(t + node * dt, jax.tree.map(lambda a, b: a + (node * dt) * b, y, k_prev))
        return (jax.tree.map(lambda a, b: a + weight * b, acc, k), k), aux

    nodes = jnp.asarray(_RK4_NODES, jnp.result_type(dt))
    weights = jnp.asarray(_RK4_WEIGHTS, jnp.result_type(dt))
    (incr, _), aux = jax.lax.scan(stage, (zeros, zeros), (nodes, weights))
    return jax.tree.map(lambda a, b: a + dt * b, y, incr), jax.tree.map(lambda x: x[0], aux)
