"""The pectoral-flipper aquatic robot (``fishjax.physics.aquatic``, section 7.4) as a plant of the
estimation-exploration algorithm (``fishjax.search.eea``): models are ``Morphology`` genes,
actions ``Action`` genes, observations the IMU's 6 channels; the two initial flipper angles are
the hidden values. The fish's own fin is the other plant (``modes.selfmodel.FIN``).
"""
from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp

from .. import engine
from ..loops import aquatic as aquatic_loop
from ..physics import aquatic
from ..search.eea import Plant

#: (low, high) in m of each ``aquatic.Morphology`` field, the models' search space
MODEL_BOUNDS = dict(
    left_flipper_length=(0.02, 0.12), left_flipper_width=(0.01, 0.04),
    right_flipper_length=(0.02, 0.12), right_flipper_width=(0.01, 0.04),
    caudal_length=(0.02, 0.08), caudal_depth=(0.01, 0.06),
)
#: (low, high) of each ``aquatic.Action`` field (rad/s, rad/s, rad, Hz): its full range
ACTION_BOUNDS = dict(
    left_speed=(-aquatic.MAX_FLIPPER_SPEED, aquatic.MAX_FLIPPER_SPEED),
    right_speed=(-aquatic.MAX_FLIPPER_SPEED, aquatic.MAX_FLIPPER_SPEED),
    caudal_amplitude=(0.0, aquatic.MAX_CAUDAL_AMPLITUDE),
    caudal_frequency=(0.0, aquatic.MAX_CAUDAL_FREQUENCY),
)


def _decode(cls, bounds, genes):
    genes = jnp.asarray(genes)
    return cls(*(lo + (hi - lo) * genes[..., j] for j, (lo, hi) in enumerate(bounds.values())))


@dataclass(frozen=True)
class AquaticPlant(Plant):
    """The pectoral-flipper robot (``fishjax.physics.aquatic``): models are ``Morphology``
    (``MODEL_BOUNDS``), actions ``Action`` (``ACTION_BOUNDS``), observations the IMU's 6
    channels; the two initial flipper angles are the hidden values.

    ``backend`` (``loops.aquatic.simulate``'s): "auto" (default) runs every batch through
    ``fishjax.engine.run`` -- the C kernel on a CPU, or the workers of
    ``fishjax.distributed`` -- so the EEA loops on the host; "jax" keeps the plant pure JAX
    and lets the EEA jit each simulation whole (``jittable``)."""

    backend: str | None = "auto"

    model_bounds = MODEL_BOUNDS
    action_bounds = ACTION_BOUNDS
    observation_scale = aquatic.OBSERVATION_SCALE
    n_hidden = 2

    def __post_init__(self):
        if self.backend is not None and self.backend not in engine.BACKENDS:
            raise ValueError(f"backend must be one of {engine.BACKENDS} (or None: $FISHJAX_BACKEND), "
                             f"got {self.backend!r}")

    @property
    def jittable(self) -> bool:
        return self.backend == "jax"

    def decode_model(self, genes) -> aquatic.Morphology:
        return _decode(aquatic.Morphology, MODEL_BOUNDS, genes)

    def encode_model(self, morph: aquatic.Morphology):
        return jnp.stack([(jnp.asarray(getattr(morph, k)) - lo) / (hi - lo) for k, (lo, hi) in MODEL_BOUNDS.items()],
                         -1)

    def decode_action(self, genes) -> aquatic.Action:
        return _decode(aquatic.Action, ACTION_BOUNDS, genes)

    def simulate(self, model_genes, action_genes, hidden, headings, *, duration, dt, n_samples):
        return aquatic_loop.simulate(self.decode_model(model_genes), self.decode_action(action_genes), hidden,
                                heading=headings, duration=duration, dt=dt, n_samples=n_samples,
                                backend=self.backend)["observation"]

    def check_clock(self, duration, dt, n_samples):
        aquatic_loop.check_clock(duration, dt, n_samples)


AQUATIC = AquaticPlant()


def decode_model(genes) -> aquatic.Morphology:
    """Model genes [..., 6] in [0, 1] -> ``Morphology`` (m) via ``MODEL_BOUNDS``."""
    return AQUATIC.decode_model(genes)


def encode_model(morph: aquatic.Morphology):
    """``Morphology`` -> genes [..., 6] (inverse of :func:`decode_model`; may leave [0, 1])."""
    return AQUATIC.encode_model(morph)


def decode_action(genes) -> aquatic.Action:
    """Action genes [..., 4] in [0, 1] -> ``Action`` via ``ACTION_BOUNDS``."""
    return AQUATIC.decode_action(genes)
