"""The verdict kinds, the one rule per kind of claim, :class:`Claim` and the judges' registry,
:func:`judge` and the counts.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .stats import effect, p_greater

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not"
CALIBRATED, DEFINITION = "calibrated", "definition"
#: A row that re-measures the fact of another, scored row (the MNO that found the sinusoid's
#: stroke, the second slope of one monotone front): shown as "same fact as: <that row>", not
#: counted, so each independent fact is counted once (:func:`same_fact`).
SAME = "same fact as"
INFO, STALE = "-", "stale: needs re-run"
SCORED = (REPRODUCED, PARTLY, NOT)
KINDS = SCORED + (CALIBRATED, DEFINITION, SAME)
ALPHA = 0.05  # one-sided significance level of every statistical verdict

#: A significant difference is a reproduced "better" / "worse" only when the medians differ by
#: at least this share of the compared (baseline) median; a smaller one is "partly" at most.
EFFECT_MIN = 0.05

#: An evolved value within this share of its gene's range from a bound sits on the bound
#: (the bound, not the simulation, put it there): "definition". The searches clip genomes to
#: [0, 1], so a gene pressed on its bound ends on it to float precision (every such case in
#: the published runs lies within 0.05 % of the range); an optimum merely near a bound
#: (3.5's 0.3 Hz spring: 0.44 % of the range, the dissertation's own 2 %) is measured.
BOUND_TOL = 0.001

#: Experiments that test our own designs: the dissertation has no experiment or number for
#: them; their rows are counted apart ("beyond the dissertation").
BEYOND = ("8.1", "X.1")

#: Chapter 6 gives no MAE numbers (figures only) and no tolerance rule. The same author's
#: Table 7.4 reports MFAC MAE of 2.6-9.3 % for every scenario inside a controller's mode;
#: we read the percentages as of the reference's top speed (our tuned 6.3 controller: 3.2 %
#: on the default fin, near Table 7.4's 2.6-2.8 % base case) and call a controller
#: *tracking* while its MAE <= 10 % of the chapter-6 reference's 13 cm/s peak.
CH6_REFERENCE_PEAK_CM_S = 13.0  # cm/s, fishjax.control.references.CH6_V_CM.max()
TRACKING_LEVEL_CM_S = 0.10 * CH6_REFERENCE_PEAK_CM_S
TABLE_5_1_FREQUENCY_MAX_HZ = 5.0  # Hz, upper bound of the chapter-5 frequency gene (Table 5.1)


def kind(verdict) -> str:
    """The kind of a verdict string: "partly: slightly worse" -> "partly"."""
    return str(verdict).split(":")[0].strip()


#: The value rule's partly band: "2 rtol" (primary: symmetric, twice the row's tolerance) or
#: "factor 2" (the rule before fishjax 0.4, shown beside it in docs/sensitivity.md).
PARTLY_BAND = "2 rtol"


def _partly_band(d, rtol, slack):
    """The value rule's partly band [lo, hi] around ``d`` (:data:`PARTLY_BAND`), widened by ``slack``."""
    if PARTLY_BAND == "factor 2":
        lo, hi = sorted((0.5 * d, 2.0 * d))
    else:
        lo, hi = d - 2 * rtol * abs(d), d + 2 * rtol * abs(d)
    return lo - slack, hi + slack


def compare(value, target, rtol=0.3, slack=0.0) -> str:
    """reproduced within ``rtol`` (relative) of ``target``, partly within ``2 rtol`` (or a factor
    of two, :data:`PARTLY_BAND`), else not (also for non-finite values). ``slack`` (absolute)
    widens both bands: the resolution of a value read off a grid, half its step, so that a grid
    point on a band's edge is not decided by float rounding."""
    v, d = float(value), float(target)
    if not (math.isfinite(v) and math.isfinite(d)):
        return NOT
    if abs(v - d) <= rtol * abs(d) + slack:
        return REPRODUCED
    if PARTLY_BAND == "factor 2" and d == 0:
        return NOT
    lo, hi = _partly_band(d, rtol, slack)
    return PARTLY if lo <= v <= hi else NOT


def _pct(x) -> str:
    """A signed percentage, two significant digits ("+0.04 %", "-12 %", "+150 %")."""
    if not math.isfinite(x):
        return ""
    x += 0.0  # no "-0"
    return f"{x:+.0f} %" if abs(x) >= 100 else f"{x:+.2g} %"


def _signed(x, unit="") -> str:
    """A signed number, three significant digits, with its unit."""
    if not math.isfinite(x):
        return ""
    return f"{x + 0.0:+.3g}" + (f" {unit}" if unit else "")


def value_margin(value, target, rtol=0.3, slack=0.0) -> str:
    """The margin of :func:`compare`: the signed distance from the value to the nearest edge at
    which its verdict would change, in % of the dissertation's value (the scale the row's
    tolerance is in; absolute for a target of 0) -- "+" when crossing it would lose the verdict
    (a reproduced row inside its band), "-" when crossing it would gain a better one (a not row
    outside the partly band); a partly row shows the nearer of its two edges."""
    v, d = float(value), float(target)
    if not (math.isfinite(v) and math.isfinite(d)):
        return ""
    err = abs(v - d)
    lo, hi = _partly_band(d, rtol, slack)
    inside_partly = min(v - lo, hi - v)  # < 0 outside
    verdict = compare(v, d, rtol, slack)
    if verdict == REPRODUCED:
        m = rtol * abs(d) + slack - err
    elif verdict == NOT:
        m = inside_partly if inside_partly < 0 else -0.0
    else:
        up = err - (rtol * abs(d) + slack)
        m = -up if up < inside_partly else inside_partly
    return _pct(100 * m / abs(d)) if d else _signed(m)


def past(x, threshold, unit="", below=False, strict=False) -> tuple[str, str]:
    """(verdict, margin) of the level claim "``x`` above ``threshold``" (``below``: under it;
    ``strict``: > / <, else >= / <=): reproduced or not (:func:`holds`); the margin is the
    signed distance to the threshold, + on the passing side, in ``unit``."""
    x, t = float(x), float(threshold)
    d = (t - x) if below else (x - t)
    ok = math.isfinite(d) and (d > 0 if strict else d >= 0)
    m = _signed(d, unit)
    if m and not ok and d == 0:
        m = "-" + m[1:]  # on the threshold of a strict claim: just failing
    return holds(ok), m


def count_margin(m: int, what: str = "case") -> str:
    """A signed count of cases with its noun: "+1 case", "-3 cases"."""
    return f"{int(m):+d} {what}" + ("" if abs(int(m)) == 1 else "s")


def share_margin(k: int, n: int) -> str:
    """The margin of :func:`share`: how many cases would change the verdict, + losing them
    (worse), - gaining them (better); a partly row shows the nearer."""
    if not n:
        return ""
    need = n // 2 + 1  # the fewest cases that make it partly (2 k > n)
    verdict = share(k, n)
    if verdict == REPRODUCED:
        m = 1
    elif verdict == NOT:
        m = -(need - k)
    else:
        lose, gain = k - need + 1, n - k
        m = lose if lose <= gain else -gain
    return count_margin(m)


def fails_outside(target, rtol=0.3, domain=(-math.inf, math.inf), slack=0.0) -> str:
    """The "would fail if" phrase of :func:`compare` for a value that can only lie in
    ``domain``: the side of the partly band the value cannot reach is left out; "" when
    neither side can be reached (then no outcome fails the claim)."""
    d = float(target)
    lo, hi = _partly_band(d, rtol, slack)
    below, above = lo > domain[0], hi < domain[1]
    if below and above:
        return f"outside {lo:.3g} to {hi:.3g}"
    return f"below {lo:.3g}" if below else (f"above {hi:.3g}" if above else "")


def holds(condition) -> str:
    """reproduced when a qualitative claim holds, else not."""
    return REPRODUCED if bool(condition) else NOT


def at_most(value, good, fair=None) -> str:
    """reproduced for ``value <= good``, partly for ``<= fair``, else not (NaN: not)."""
    v = float(value)
    if not math.isfinite(v):
        return NOT
    return REPRODUCED if v <= good else (PARTLY if fair is not None and v <= fair else NOT)


def at_least(value, good, fair=None) -> str:
    """reproduced for ``value >= good``, partly for ``>= fair``, else not (NaN: not)."""
    v = float(value)
    if not math.isfinite(v):
        return NOT
    return REPRODUCED if v >= good else (PARTLY if fair is not None and v >= fair else NOT)


def range_verdict(lo, hi, ref_lo, ref_hi, tol=0.1, slack=None) -> str:
    """A measured range [lo, hi] against the dissertation's: reproduced when both ends lie
    within ``tol`` (relative) -- or ``slack`` (absolute) -- of the reference ends; partly when
    the ranges' overlap is at least half their union; else not."""
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return NOT
    near = (lambda a, b: abs(a - b) <= slack) if slack is not None else (lambda a, b: abs(a - b) <= tol * abs(b))
    if near(lo, ref_lo) and near(hi, ref_hi):
        return REPRODUCED
    overlap = min(hi, ref_hi) - max(lo, ref_lo)
    union = max(hi, ref_hi) - min(lo, ref_lo)
    return PARTLY if union > 0 and overlap >= 0.5 * union else NOT


def range_margin(lo, hi, ref_lo, ref_hi, tol=0.1, slack=None) -> str:
    """The margin of :func:`range_verdict`: a reproduced range shows how far its worse end lies
    inside its allowance (in the range's unit); a partly or not range shows its overlap with the
    reference, in % of the union, against the half that partly needs."""
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    allow = (lambda b: slack) if slack is not None else (lambda b: tol * abs(b))
    if range_verdict(lo, hi, ref_lo, ref_hi, tol, slack) == REPRODUCED:
        return "ends " + _signed(min(allow(ref_lo) - abs(lo - ref_lo), allow(ref_hi) - abs(hi - ref_hi)))
    union = max(hi, ref_hi) - min(lo, ref_lo)
    overlap = min(hi, ref_hi) - max(lo, ref_lo)
    return "overlap " + _pct(100 * (overlap / union - 0.5)) + " of the union" if union > 0 else ""


def share(k: int, n: int) -> str:
    """A claim about every case, met in ``k`` of ``n``: reproduced in all, partly in more than
    half, else not."""
    return REPRODUCED if n and k == n else (PARTLY if 2 * k > n else NOT)


def on_bound(value, lower, upper, scale="linear", tol=None) -> bool:
    """Is ``value`` within ``tol`` (default :data:`BOUND_TOL`) of its gene's range (in the
    gene's own scale) from a bound?"""
    tol = BOUND_TOL if tol is None else tol
    v = float(value)
    if not math.isfinite(v):
        return False
    f = (lambda x: math.log(x)) if scale == "log" else (lambda x: x)
    if scale == "log" and v <= 0:
        return True
    span = f(upper) - f(lower)
    return min(abs(f(v) - f(lower)), abs(f(v) - f(upper))) <= tol * span


def comparison(x, y, paired=False) -> tuple[str, float, float]:
    """(verdict, p, effect) of the claim "the runs ``x`` exceed ``y``" (the comparison rule:
    significant and at least EFFECT_MIN: reproduced; significant only: partly; else not)."""
    p, e = p_greater(x, y, paired), effect(x, y)
    if not (p < ALPHA):
        return NOT, p, e
    return (REPRODUCED if e >= EFFECT_MIN else f"{PARTLY}: significant but {100 * e:.1f} % < "
            f"{100 * EFFECT_MIN:g} %"), p, e


def comparison_margin(p, e) -> str:
    """The margin of :func:`comparison`: when significant, the effect over (+) or under (-)
    :data:`EFFECT_MIN`, in percentage points; when not, the p value against :data:`ALPHA`."""
    if not (float(p) < ALPHA):
        return f"p {float(p):.2g}, needs < {ALPHA:g}"
    return "effect " + _signed(100 * (float(e) - EFFECT_MIN), "% pts")


def significantly_greater(x, y, alpha=ALPHA):
    """(verdict, p): reproduced when the runs ``x`` exceed ``y`` at ``alpha``: a one-sided
    Mann-Whitney U test against the runs ``y``, or the sign test when ``y`` is one fixed value
    (no effect size: :func:`comparison` is the scored rule)."""
    p = p_greater(x, y)
    return holds(p < alpha), p


JUDGES: dict = {}


@dataclass(frozen=True)
class Claim:
    """One claim of a judge: ``thunk() -> (fishjax value, verdict)``. ``fails_if``: the outcome
    of the simulation that would have made it "not" (every scored claim has one).
    ``construction``: "definition: why" or "calibrated: why" when the outcome was fixed before
    the simulation ran (gene box, identity, fit): the row is shown, not scored."""

    quantity: str
    dissertation: object
    thunk: Callable
    fails_if: str = ""
    construction: str = ""


def value(quantity, target, get, rtol=0.3, bound=None, construction="", domain=None, slack=0.0) -> Claim:
    """A value claim: ``get()`` against ``target`` within ``rtol`` (:func:`compare`; ``slack``:
    the half grid step of a value read off a grid). An evolved value passes
    ``bound=(lower, upper[, scale])`` of its gene: on a bound it is "definition".
    ``domain`` (default: the bound, else any number) is where the value can lie at all (a
    constraint, a fraction); a claim no value in its domain can fail is "definition"."""
    domain = domain or (bound[:2] if bound is not None else (-math.inf, math.inf))
    fails = fails_outside(target, rtol, domain, slack)
    construction = construction or ("" if fails else DEFINITION + f": every value in {domain[0]:g}-{domain[1]:g} passes")

    def thunk():
        v = float(get())
        if bound is not None and on_bound(v, *bound):
            return v, (DEFINITION + f": on its gene's bound ({bound[0]:.3g}-{bound[1]:.3g}, tolerance "
                                    f"{100 * BOUND_TOL:g} % of the range)")
        return v, compare(v, target, rtol, slack), value_margin(v, target, rtol, slack)

    return Claim(quantity, target, thunk, fails_if=fails, construction=construction)


def same_fact(quantity: str, why: str = "") -> str:
    """The verdict of a row that re-measures the fact of the scored row ``quantity``."""
    return f"{SAME}: {quantity}" + (f" ({why})" if why else "")


def bound_margin(value, lower, upper, end, unit="") -> str:
    """The margin of "the evolved value is on its gene's ``end`` bound" (:func:`on_bound`): the
    bound's tolerance band less the value's distance from the bound (+ on it), in ``unit``."""
    v = float(value)
    edge = upper if end == "upper" else lower
    return _signed(BOUND_TOL * (upper - lower) - abs(v - edge), unit)


def judges(eid: str):
    """Register ``fn(summary) -> iterable of Claim (or (quantity, dissertation, thunk) for an
    information row)`` for ``eid``."""

    def deco(fn):
        JUDGES[eid] = fn
        return fn

    return deco


def has_judge(eid: str) -> bool:
    return eid in JUDGES


def judge(eid: str, summary: dict) -> list[dict]:
    """The rows of experiment ``eid`` judged from ``summary``: dicts with quantity, fishjax,
    dissertation, verdict, fails_if. Claims whose numbers are missing are STALE. A scored
    claim without ``fails_if`` is a judge error (ValueError)."""
    rows = []
    for c in JUDGES[eid](summary):
        c = c if isinstance(c, Claim) else Claim(*c)
        try:
            val, verdict, *margin = c.thunk()  # (value, verdict[, margin])
        except (KeyError, IndexError, TypeError, ValueError):
            val, verdict, margin = "-", STALE, []
        if c.construction and verdict != STALE:
            verdict = c.construction
        if isinstance(val, (np.floating, np.integer)):
            val = val.item()
        if kind(verdict) in SCORED and not c.fails_if:
            raise ValueError(f"judge {eid}: the scored claim {c.quantity!r} says no outcome that would fail it")
        rows.append(dict(quantity=c.quantity, fishjax=val, dissertation=c.dissertation, verdict=verdict,
                         margin=(margin[0] if margin else "") if kind(verdict) in SCORED else "",
                         fails_if=c.fails_if if kind(verdict) in SCORED else ""))
    return rows


def rejudge(summary: dict) -> dict:
    """A copy of ``summary`` with its rows re-derived by the current judge (if any)."""
    eid = summary.get("id")
    if not has_judge(eid):
        return dict(summary)
    return dict(summary, rows=judge(eid, summary))


def id_order(eid: str):
    """Sort key of experiment ids: numeric parts in numeric order ("3.10" after "3.9"), a part
    that is not a number ("X" of X.1) after them."""
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in str(eid).split("."))


def chapter(eid: str) -> str:
    return str(eid).split(".")[0]


def beyond(eid: str, row: dict) -> bool:
    """Is this row beyond the dissertation: one of our own experiments (BEYOND), or a scored
    row with no dissertation number to test? (An information row of a dissertation
    experiment stays with it.)"""
    empty = str(row.get("dissertation", "-")).strip() in ("-", "", "None")
    return eid in BEYOND or (empty and kind(row.get("verdict", INFO)) in SCORED)


def counts(summaries, part="dissertation") -> dict:
    """{chapter: Counter of verdict kinds} over the rows of ``summaries`` (KINDS and stale);
    ``part`` "dissertation" counts the dissertation's claims, "beyond" the rest (:func:`beyond`).
    The scored kinds count independent facts: a row that repeats a scored one is :data:`SAME`."""
    out: dict = {}
    for s in summaries:
        eid = s.get("id", "?")
        for r in s.get("rows", []):
            if beyond(eid, r) != (part == "beyond"):
                continue
            c = out.setdefault(chapter(eid), Counter())
            k = kind(r.get("verdict", INFO))
            if k in KINDS or r.get("verdict") == STALE:
                c["stale" if r.get("verdict") == STALE else k] += 1
    return out


def measured(s: dict, key: str, quantity: str | None = None):
    """Number ``key`` of a summary; for summaries published before the key existed, the
    fishjax value of the row named ``quantity`` (a measured number, not a verdict)."""
    if key in s:
        return s[key]
    for r in s.get("rows", []):  # a re-judged row keeps the old name as its prefix
        if quantity is not None and str(r.get("quantity", "")).startswith(quantity) \
                and isinstance(r.get("fishjax"), (int, float)):
            return r["fishjax"]
    raise KeyError(key)


def scored(val, target, **kw):
    """``(val, compare(val, target), margin)`` for a thunk."""
    return float(val), compare(val, target, **kw), value_margin(val, target, **kw)


def compared(x, y, paired=False):
    """(value text, verdict, margin) of the comparison rule for a thunk."""
    verdict, p, e = comparison(x, y, paired)
    return f"p = {p:.2g}, effect {100 * e:+.1f} %", verdict, comparison_margin(p, e)


FAILS_BETTER = f"p >= {ALPHA:g} (one-sided; significant but under {100 * EFFECT_MIN:g} %: partly)"
FAILS_RANGE = "a range overlapping less than half the union of the two"


def tracks(mae_cm_s) -> bool:
    """A controller tracks while its MAE <= TRACKING_LEVEL_CM_S."""
    return math.isfinite(float(mae_cm_s)) and float(mae_cm_s) <= TRACKING_LEVEL_CM_S


LEVEL = f"MAE <= {TRACKING_LEVEL_CM_S:.2g} cm/s"
