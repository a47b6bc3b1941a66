"""Judges of chapter 4 (4.1-4.3): the speed-efficiency front, its fins, energy per metre."""
from __future__ import annotations

import math

from .rules import (
    DEFINITION,
    FAILS_RANGE,
    NOT,
    REPRODUCED,
    Claim,
    holds,
    judges,
    past,
    range_margin,
    range_verdict,
    same_fact,
    value,
)


@judges("4.1")
def _j4_1(s):
    def span(k, ref):
        lo, hi = (float(x) for x in s[k])
        return f"{lo:.3g}-{hi:.3g}", range_verdict(lo, hi, *ref), range_margin(lo, hi, *ref)

    def trade_off():
        # On any two-objective front, sorted by speed, efficiency falls: the claim's content is
        # how much of each objective the front trades, here >= 10 % of its best on both.
        (vlo, vhi), (elo, ehi) = s["front_speed_cm_s"], s["front_efficiency_pct"]
        rel = [(hi - lo) / hi if hi > 0 else float("nan") for lo, hi in ((vlo, vhi), (elo, ehi))]
        return (f"{rel[0]:.0%} of speed, {rel[1]:.0%} of efficiency", holds(int(s["front_size"]) > 1 and min(rel) >= 0.1),
                past(100 * min(rel), 10.0, "% pts")[1])

    yield Claim("front speed min-max (cm/s)", "4.8-5.8", lambda: span("front_speed_cm_s", (4.8, 5.8)), FAILS_RANGE)
    yield Claim("front efficiency min-max (%)", "35-42", lambda: span("front_efficiency_pct", (35.0, 42.0)),
                FAILS_RANGE)
    yield Claim("trade-off: the front spans >= 10 % of both objectives", "17 % and 17 %", trade_off,
                "a front spanning less than 10 % of either objective")


@judges("4.2")
def _j4_2(s):
    def length_range():
        lo, hi = (float(x) for x in s["front_length_cm"])
        return f"{lo:.3g}-{hi:.3g}", range_verdict(lo, hi, 6.0, 12.0), range_margin(lo, hi, 6.0, 12.0)

    sign = lambda k, positive, unit: (float(s[k]), *past(float(s[k]), 0.0, unit, below=not positive, strict=True))
    sc = lambda k: float(s["scaled_median"][k])
    q_speed = "d speed / d length (cm/s per cm)"

    def efficiency_slope():
        # on a two-objective front efficiency falls where speed rises: slopes of opposite signs
        # are one monotone front, one fact (the speed row's); the same sign would be another
        v, e = float(s["slope_speed_per_length"]), float(s["slope_efficiency_per_length"])
        if v * e < 0:
            return e, same_fact(q_speed, "one monotone front: efficiency falls where speed rises")
        return sign("slope_efficiency_per_length", False, "% per cm")

    yield Claim("front fin length min-max (cm)", "6-12", length_range, FAILS_RANGE)
    yield Claim(q_speed, "> 0", lambda: sign("slope_speed_per_length", True, "cm/s per cm"), "a slope <= 0")
    yield Claim("d efficiency / d length (% per cm)", "< 0", efficiency_slope, "a slope >= 0")
    yield value("median length:height (eq. 4.1 keeps it >= 3)", 3.2, lambda: s["median_ratio"], rtol=0.1,
                domain=(3.0, math.inf))
    # which end of its range the front's modulus takes is a direction the simulation chose
    # (scored), not a value compared with a number
    yield Claim("median scaled modulus (0 = most flexible)", "near 0",
                lambda: (sc("modulus"), *past(sc("modulus"), 0.1, below=True)), "a median scaled modulus above 0.1")
    yield Claim("median scaled amplitude - frequency", "> 0",
                lambda: (sc("amplitude") - sc("frequency"), *past(sc("amplitude") - sc("frequency"), 0.0, strict=True)),
                "the median scaled amplitude at or below the frequency's")
    yield value("median power / MAX_POWER", 1.0, lambda: s["median_power_fraction"], rtol=0.05, domain=(0.0, 1.0))


#: J/m = P / U = drag(U) / efficiency: along a speed-efficiency front sorted by speed, drag rises
#: and efficiency falls, so J/m rises monotonically (tests/test_scoring.py proves it).
JPM_IDENTITY = DEFINITION + ": J/m = drag(U) / efficiency rises along any front sorted by speed"


@judges("4.3")
def _j4_3(s):
    yield Claim("front position of the lowest J/m (0-1; middle third)", "middle",
                lambda: (float(s["best_position"]), NOT), construction=JPM_IDENTITY)
    yield Claim("front position of the highest J/m (0-1)", "fast tail (1)",
                lambda: (float(s["worst_position"]), REPRODUCED), construction=JPM_IDENTITY)
