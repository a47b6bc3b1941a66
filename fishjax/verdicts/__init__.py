"""Reproduction verdicts: each one a small pure function of an experiment's measured numbers.

A *judge* (one per experiment id, ``@judges("3.7")``) reads a summary -- the dict an
experiment returns, or a published ``summary.json`` -- and yields its claims as
:class:`Claim` s (or ``(quantity, dissertation, thunk)`` for information rows); ``thunk()``
returns ``(fishjax value, verdict)``. :func:`judge` evaluates them; a claim whose numbers
the summary lacks becomes :data:`STALE` ("stale: needs re-run") instead of a guess. So
changing a judge re-judges the published results without re-running them
(``scripts/publish_results.py --rejudge``).

Verdict kinds (the text before any ``:`` of a verdict):

- scored: ``reproduced``, ``partly``, ``not``; every scored row carries ``fails_if``, the
  outcome of the simulation that would have made it "not" (a claim without one is no test);
- shown, never counted: ``calibrated`` (the quantity was used to fit a model constant, e.g.
  a body's C_D, or is that fitted number times a factor near 1) and ``definition`` (it
  follows from our own definitions, gene bounds or search spaces, so no simulation could
  have contradicted it): :attr:`Claim.construction`, and :func:`evolved` for any evolved
  value within :data:`BOUND_TOL` of its gene's bound;
- shown, never counted: ``same fact as`` (:data:`SAME`, :func:`same_fact`): the row re-measures
  the fact of another, scored row (the MNO that drives the sinusoid's stroke, the second slope
  of one monotone front), so each independent fact is scored once;
- ``-`` (information only) and :data:`STALE`.

Every scored row carries its *margin*: the signed distance from its number to the nearest
edge at which its verdict would change, computed by the rule from the same numbers
(:func:`value_margin`, :func:`past`, :func:`share_margin`, :func:`range_margin`,
:func:`comparison_margin`, :func:`bound_margin`); "+" when crossing it would lose the verdict,
"-" when it would gain a better one.

One partly rule per kind of claim (the method section of docs/REPRODUCTION.md):

- a value (:func:`compare`): reproduced within the row's relative tolerance ``rtol``
  (30 % unless stated), partly within ``2 rtol``, else not;
- a range (:func:`range_verdict`): reproduced when both ends are near the dissertation's,
  partly when the two ranges' overlap is at least half their union, else not;
- a comparison ("better", "worse", :func:`comparison`): reproduced when significant at
  :data:`ALPHA` (one-sided Mann-Whitney U over replicate runs; the exact sign test against
  one fixed value or a deterministic arm; the paired sign test for two measurements of the
  same runs) *and* the medians differ by at least :data:`EFFECT_MIN` of the compared one;
  partly when significant but smaller; else not;
- a count of cases ("in every case", :func:`share`): reproduced in all, partly in more
  than half, else not;
- a level or a qualitative claim (:func:`holds`; e.g. a controller tracks while its MAE
  <= :data:`TRACKING_LEVEL_CM_S`): reproduced or not, no partly.

The package: :mod:`.stats` (the tests), :mod:`.rules` (kinds, one rule per claim kind,
:class:`Claim`, the registry), one module of judges per chapter (importing it registers
them). Free of jax: the publisher and the report run without it.
"""
from . import chapter3, chapter4, chapter5, chapter6, chapter7, chapter8, chapterx  # importing registers the judges
from .chapter3 import (
    AMPLITUDE_DEG,
    CALIBRATION_3_1_HZ,
    E_MAX_3_3_GPA,
    E_MAX_3_4_GPA,
    FIT_3_1,
    FREQUENCY_HZ,
    LENGTH_3_4_CM,
    LENGTH_MAX_3_4_CM,
    SERVO_RATE_RAD_S,
    SERVO_STROKE_DEG,
    SPRING_MAX_3_7,
    SPRING_N_M,
    TABLE_3_1,
    TABLE_3_2,
)
from .chapter4 import JPM_IDENTITY
from .chapter5 import (
    CALIBRATION_5_3,
    FREQUENCY_5_HZ,
    HEIGHT_5_CM,
    LENGTH_5_CM,
    P_MAX_5_MW,
    POWER_5_MW,
    SPRING_5_UN_M,
    TABLE_5_3,
)
from .chapter6 import FAILS_LOSES, FAILS_TRACKS
from .chapter7 import (
    DEPTH_7_CM,
    EEA_INFERENCE_RATIO,
    EEA_KNOWN_RATIO,
    EEA_PCT,
    FAILS_VOLUME,
    LENGTH_7_CM,
    MODULUS_7_GPA,
    MUCH_LARGER,
    RECOVERY_FACTOR,
    TABLE_7_2_LIMITS,
    TABLE_7_4,
)
from .chapter8 import QUIET_CASE, RIDDEN_CASE
from .rules import (
    ALPHA,
    BEYOND,
    BOUND_TOL,
    CALIBRATED,
    CH6_REFERENCE_PEAK_CM_S,
    DEFINITION,
    EFFECT_MIN,
    FAILS_BETTER,
    FAILS_RANGE,
    INFO,
    JUDGES,
    KINDS,
    LEVEL,
    NOT,
    PARTLY,
    REPRODUCED,
    SAME,
    SCORED,
    STALE,
    TABLE_5_1_FREQUENCY_MAX_HZ,
    TRACKING_LEVEL_CM_S,
    Claim,
    at_least,
    at_most,
    beyond,
    bound_margin,
    chapter,
    compare,
    compared,
    comparison,
    comparison_margin,
    count_margin,
    counts,
    fails_outside,
    has_judge,
    holds,
    id_order,
    judge,
    judges,
    kind,
    measured,
    on_bound,
    past,
    range_margin,
    range_verdict,
    rejudge,
    same_fact,
    scored,
    share,
    share_margin,
    significantly_greater,
    tracks,
    value,
    value_margin,
)
from .stats import effect, mann_whitney_u, median_of, one_value, p_greater, sign_test, spearman

__all__ = ["chapter3", "chapter4", "chapter5", "chapter6", "chapter7", "chapter8", "chapterx",
           "ALPHA", "AMPLITUDE_DEG", "at_least", "at_most", "BEYOND", "beyond", "bound_margin", "BOUND_TOL",
           "CALIBRATED", "comparison_margin", "count_margin", "past", "range_margin", "SAME", "same_fact",
           "share_margin", "value_margin",
           "CALIBRATION_3_1_HZ", "CALIBRATION_5_3", "CH6_REFERENCE_PEAK_CM_S", "chapter", "Claim", "compare",
           "compared", "comparison", "counts", "DEFINITION", "DEPTH_7_CM", "E_MAX_3_3_GPA", "E_MAX_3_4_GPA",
           "EEA_INFERENCE_RATIO", "EEA_KNOWN_RATIO", "EEA_PCT", "effect", "EFFECT_MIN", "FAILS_BETTER",
           "FAILS_LOSES", "fails_outside", "FAILS_RANGE", "FAILS_TRACKS", "FAILS_VOLUME", "FIT_3_1",
           "FREQUENCY_5_HZ", "FREQUENCY_HZ", "has_judge", "id_order", "HEIGHT_5_CM", "holds", "INFO", "JPM_IDENTITY",
           "judge", "JUDGES", "judges", "kind", "KINDS", "LENGTH_3_4_CM", "LENGTH_5_CM", "LENGTH_7_CM",
           "LENGTH_MAX_3_4_CM", "LEVEL", "mann_whitney_u", "measured", "median_of", "MODULUS_7_GPA",
           "MUCH_LARGER", "NOT", "on_bound", "one_value", "p_greater", "P_MAX_5_MW", "PARTLY", "POWER_5_MW",
           "QUIET_CASE", "range_verdict", "RECOVERY_FACTOR", "rejudge", "REPRODUCED", "RIDDEN_CASE", "SCORED",
           "scored", "SERVO_RATE_RAD_S", "SERVO_STROKE_DEG", "share", "sign_test", "significantly_greater",
           "spearman", "SPRING_5_UN_M", "SPRING_MAX_3_7", "SPRING_N_M", "STALE", "TABLE_3_1", "TABLE_3_2",
           "TABLE_5_1_FREQUENCY_MAX_HZ", "TABLE_5_3", "TABLE_7_2_LIMITS", "TABLE_7_4", "TRACKING_LEVEL_CM_S",
           "tracks", "value"]
