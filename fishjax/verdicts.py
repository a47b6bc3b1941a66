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
- ``-`` (information only) and :data:`STALE`.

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
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Callable

import numpy as np

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not"
CALIBRATED, DEFINITION = "calibrated", "definition"
INFO, STALE = "-", "stale: needs re-run"
SCORED = (REPRODUCED, PARTLY, NOT)
KINDS = SCORED + (CALIBRATED, DEFINITION)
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


# ------------------------------------------------------------------------------ primitives


def compare(value, target, rtol=0.3) -> str:
    """reproduced within ``rtol`` (relative) of ``target``, partly within ``2 rtol``, else not
    (also for non-finite values)."""
    v, d = float(value), float(target)
    if not (math.isfinite(v) and math.isfinite(d)):
        return NOT
    err = abs(v - d)
    return REPRODUCED if err <= rtol * abs(d) else (PARTLY if err <= 2 * rtol * abs(d) else NOT)


def fails_outside(target, rtol=0.3, domain=(-math.inf, math.inf)) -> str:
    """The "would fail if" phrase of :func:`compare` for a value that can only lie in
    ``domain``: the side of the partly band the value cannot reach is left out; "" when
    neither side can be reached (then no outcome fails the claim)."""
    d = float(target)
    lo, hi = sorted((d * (1 - 2 * rtol), d * (1 + 2 * rtol)))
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


def share(k: int, n: int) -> str:
    """A claim about every case, met in ``k`` of ``n``: reproduced in all, partly in more than
    half, else not."""
    return REPRODUCED if n and k == n else (PARTLY if 2 * k > n else NOT)


def on_bound(value, lower, upper, scale="linear", tol=BOUND_TOL) -> bool:
    """Is ``value`` within ``tol`` of its gene's range (in the gene's own scale) from a bound?"""
    v = float(value)
    if not math.isfinite(v):
        return False
    f = (lambda x: math.log(x)) if scale == "log" else (lambda x: x)
    if scale == "log" and v <= 0:
        return True
    span = f(upper) - f(lower)
    return min(abs(f(v) - f(lower)), abs(f(v) - f(upper))) <= tol * span


def _norm_sf(z):
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def _ranks(a):
    """Average ranks (1-based) of ``a``, ties sharing their mean rank."""
    a = np.asarray(a, float)
    order = np.argsort(a, kind="mergesort")
    ranks = np.empty(len(a))
    s = a[order]
    i = 0
    while i < len(a):
        j = i
        while j + 1 < len(a) and s[j + 1] == s[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def _exact_sf(u, n1, n2):
    """P(U >= u) under H0 (no ties): counts of rank sums by dynamic programming."""
    # c[k][s]: number of k-subsets of {1..n} with U-contribution s; U = rank sum - n1(n1+1)/2
    top = n1 * n2
    c = np.zeros((n1 + 1, top + 1))
    c[0, 0] = 1.0
    for item in range(1, n1 + n2 + 1):  # items in increasing order; choose n1 of n1 + n2
        for k in range(min(item, n1), 0, -1):
            shift = item - k  # this item's U-contribution when it is the k-th chosen
            if shift <= top:
                c[k, shift:] += c[k - 1, : top + 1 - shift]
    dist = c[n1] / c[n1].sum()
    return float(dist[int(math.ceil(u - 1e-9)):].sum())


def mann_whitney_u(x, y, alternative="greater", method="auto"):
    """Mann-Whitney U test of samples ``x``, ``y`` (NaNs dropped): (U of x, p-value).

    ``alternative`` "greater": x tends to exceed y; "less"; "two-sided". ``method``:
    "exact" (no ties; the null distribution by counting), "asymptotic" (normal
    approximation with tie correction and continuity correction, as scipy's), or "auto"
    (exact when there are no ties and n1 x n2 <= 2500, else asymptotic)."""
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    n1, n2 = len(x), len(y)
    if n1 == 0 or n2 == 0:
        return float("nan"), float("nan")
    r = _ranks(np.concatenate([x, y]))
    u1 = float(r[:n1].sum() - n1 * (n1 + 1) / 2)
    ties = len(np.unique(r)) < len(r)
    if method == "auto":
        method = "exact" if not ties and n1 * n2 <= 2500 else "asymptotic"
    if method == "exact":
        if ties:
            raise ValueError("the exact Mann-Whitney test needs samples without ties")
        greater = _exact_sf(u1, n1, n2)
        less = _exact_sf(n1 * n2 - u1, n1, n2)
        p = {"greater": greater, "less": less, "two-sided": min(1.0, 2 * min(greater, less))}[alternative]
        return u1, float(p)
    n = n1 + n2
    _, t = np.unique(r, return_counts=True)
    var = n1 * n2 / 12.0 * ((n + 1) - float((t ** 3 - t).sum()) / (n * (n - 1)))
    mu = n1 * n2 / 2.0
    if var <= 0:
        return u1, 1.0
    sd = math.sqrt(var)
    if alternative == "greater":
        p = _norm_sf((u1 - mu - 0.5) / sd)
    elif alternative == "less":
        p = _norm_sf((mu - u1 - 0.5) / sd)
    else:
        p = min(1.0, 2 * _norm_sf((abs(u1 - mu) - 0.5) / sd))
    return u1, float(p)


def sign_test(x, value, alternative="greater"):
    """Exact one-sided sign test of the runs ``x`` against one fixed ``value`` (a grid-search
    optimum): p = P(Binomial(n, 1/2) >= k), k the runs above (``"greater"``) or below
    (``"less"``) it, n the runs not equal to it (NaNs dropped). Unlike a Mann-Whitney test
    with one value as the second sample, whose p cannot fall below 1 / (n + 1) and with tied
    runs stays above it, 30 runs all beating the value give p = 2^-30."""
    x = np.asarray(x, float).ravel()
    x = x[np.isfinite(x)]
    d = (x - float(value)) * (1.0 if alternative == "greater" else -1.0)
    n, k = int(np.count_nonzero(d)), int(np.count_nonzero(d > 0))
    if n == 0:
        return 1.0
    return float(sum(math.comb(n, i) for i in range(k, n + 1)) / 2.0 ** n)


def _one_value(y):
    """The fixed value of ``y`` if it is one (a grid optimum, or a deterministic arm that gave
    the same number in every run), else None."""
    y = np.asarray(y, float).ravel()
    y = y[np.isfinite(y)]
    return float(y[0]) if len(y) and np.all(y == y[0]) else None


def p_greater(x, y, paired=False) -> float:
    """One-sided p that the runs ``x`` exceed ``y``: the paired sign test of ``x - y`` when
    ``paired`` (two measurements of the same runs); the exact sign test when either side is
    one value (:func:`_one_value`: a grid optimum, a deterministic arm); else the
    Mann-Whitney U test."""
    if paired:
        d = np.asarray(x, float).ravel() - np.asarray(y, float).ravel()
        return sign_test(d, 0.0, "greater")
    if (one := _one_value(y)) is not None:
        return sign_test(x, one, "greater")
    if (one := _one_value(x)) is not None:
        return sign_test(y, one, "less")
    return mann_whitney_u(x, y, "greater")[1]


def effect(x, y) -> float:
    """Relative difference of the medians, (median x - median y) / |median y|."""
    mx, my = _median(x), _median(y)
    return (mx - my) / abs(my) if my != 0 else (math.inf if mx > my else -math.inf if mx < my else 0.0)


def comparison(x, y, paired=False) -> tuple[str, float, float]:
    """(verdict, p, effect) of the claim "the runs ``x`` exceed ``y``" (the comparison rule:
    significant and at least EFFECT_MIN: reproduced; significant only: partly; else not)."""
    p, e = p_greater(x, y, paired), effect(x, y)
    if not (p < ALPHA):
        return NOT, p, e
    return (REPRODUCED if e >= EFFECT_MIN else f"{PARTLY}: significant but {100 * e:.1f} % < "
            f"{100 * EFFECT_MIN:g} %"), p, e


def significantly_greater(x, y, alpha=ALPHA):
    """(verdict, p): reproduced when the runs ``x`` exceed ``y`` at ``alpha``: a one-sided
    Mann-Whitney U test against the runs ``y``, or the sign test when ``y`` is one fixed value
    (no effect size: :func:`comparison` is the scored rule)."""
    p = p_greater(x, y)
    return holds(p < alpha), p


def spearman(x, y) -> float:
    """Spearman rank correlation of two equal-length samples (average ranks for ties)."""
    rx, ry = _ranks(x), _ranks(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = math.sqrt(float((rx ** 2).sum() * (ry ** 2).sum()))
    return float((rx * ry).sum() / den) if den > 0 else float("nan")


# ---------------------------------------------------------------------------- the judging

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


def value(quantity, target, get, rtol=0.3, bound=None, construction="", domain=None) -> Claim:
    """A value claim: ``get()`` against ``target`` within ``rtol`` (:func:`compare`). An evolved
    value passes ``bound=(lower, upper[, scale])`` of its gene: on a bound it is "definition".
    ``domain`` (default: the bound, else any number) is where the value can lie at all (a
    constraint, a fraction); a claim no value in its domain can fail is "definition"."""
    domain = domain or (bound[:2] if bound is not None else (-math.inf, math.inf))
    fails = fails_outside(target, rtol, domain)
    construction = construction or ("" if fails else DEFINITION + f": every value in {domain[0]:g}-{domain[1]:g} passes")

    def thunk():
        v = float(get())
        if bound is not None and on_bound(v, *bound):
            return v, (DEFINITION + f": on its gene's bound ({bound[0]:.3g}-{bound[1]:.3g}, tolerance "
                                    f"{100 * BOUND_TOL:g} % of the range)")
        return v, compare(v, target, rtol)

    return Claim(quantity, target, thunk, fails_if=fails, construction=construction)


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
            val, verdict = c.thunk()
        except (KeyError, IndexError, TypeError, ValueError):
            val, verdict = "-", STALE
        if c.construction and verdict != STALE:
            verdict = c.construction
        if isinstance(val, (np.floating, np.integer)):
            val = val.item()
        if kind(verdict) in SCORED and not c.fails_if:
            raise ValueError(f"judge {eid}: the scored claim {c.quantity!r} says no outcome that would fail it")
        rows.append(dict(quantity=c.quantity, fishjax=val, dissertation=c.dissertation, verdict=verdict,
                         fails_if=c.fails_if if kind(verdict) in SCORED else ""))
    return rows


def rejudge(summary: dict) -> dict:
    """A copy of ``summary`` with its rows re-derived by the current judge (if any)."""
    eid = summary.get("id")
    if not has_judge(eid):
        return dict(summary)
    return dict(summary, rows=judge(eid, summary))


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
    ``part`` "dissertation" counts the dissertation's claims, "beyond" the rest (:func:`beyond`)."""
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
    """``(val, compare(val, target))`` for a thunk."""
    return float(val), compare(val, target, **kw)


def _median(x):
    return float(np.nanmedian(np.asarray(x, float)))


# ------------------------------------------------------------------------------ chapter 3

#: Gene bounds of the chapter-3 searches in the units the summaries report (tested against
#: the experiments' GeneSpaces): E (GPa), length (cm), sinusoid amplitude (deg), frequency (Hz),
#: spring (N m/rad).
E_MAX_3_3_GPA = 5.0
E_MAX_3_4_GPA = 10.0
LENGTH_3_4_CM = (4.0, 14.0)
LENGTH_MAX_3_4_CM = LENGTH_3_4_CM[1]
AMPLITUDE_DEG = (0.0, 720.0)
FREQUENCY_HZ = (0.0, 20.0)
SPRING_N_M = (0.0, 1.8e-2)
SPRING_MAX_3_7 = SPRING_N_M[1]
#: The servo's stroke (deg) and angular-velocity limit (rad/s) of our model (physics.model.Servo).
SERVO_STROKE_DEG, SERVO_RATE_RAD_S = 55.0, 2 * math.pi
#: Table 3.1's speed that the prototype's C_D was fitted on (docs/model.md); the others are held out.
CALIBRATION_3_1_HZ = 0.9
FIT_3_1 = CALIBRATED + ": at the 0.9 Hz, 30 degree gait the servo fish's C_D was fitted on (Table 3.1)"


@judges("3.1")
def _j3_1(s):
    def interior():
        e, cfg = float(s["peak_modulus_gpa"]), s["config"]
        first = float(cfg["e_max_gpa"]) / int(cfg["points"])
        return e, holds(first * 1.001 < e < float(cfg["e_max_gpa"]) * 0.999)

    yield value("peak predicted speed (cm/s)", 5.1, lambda: s["peak_speed_cm_s"], construction=FIT_3_1)
    yield value("E at the peak (GPa)", 0.9, lambda: s["peak_modulus_gpa"])
    yield Claim("intermediate E is fastest (peak inside the sweep, GPa)", "interior", interior,
                "the fastest E at an end of the sweep")


@judges("3.2")
def _j3_2(s):
    e_max = lambda: float(s.get("config", {}).get("e_max_gpa", E_MAX_3_3_GPA))
    yield value("median final E (GPa)", 1.9, lambda: s["median_final_modulus_gpa"], bound=(0.0, e_max()))
    yield value("median final speed (cm/s)", 1.4, lambda: s["median_final_speed_cm_s"])


@judges("3.3")
def _j3_3(s):
    yield value("median best E (GPa)", 1.9, lambda: s["median_best_modulus_gpa"], bound=(0.0, E_MAX_3_3_GPA))
    yield value("median best speed (cm/s)", 1.4, lambda: s["median_best_speed_cm_s"])


@judges("3.4")
def _j3_4(s):
    m = lambda k: float(s["median_best"][k])
    at_bound = lambda: on_bound(m("length_cm"), *LENGTH_3_4_CM)
    twice = lambda why: "" if not at_bound() else DEFINITION + why

    yield value("median best E (GPa)", 7.55, lambda: m("modulus_gpa"), bound=(0.0, E_MAX_3_4_GPA))
    yield value("median best length (cm)", 14.0, lambda: m("length_cm"), bound=LENGTH_3_4_CM)
    # height = fixed area / length, stiffness = f(E, length, height): with the length on its
    # bound they repeat the length row and the E row
    yield Claim("median best height (cm) = fixed area / length", 1.43,
                lambda: (m("height_cm"), twice(": fixed area / the length on its bound") or compare(m("height_cm"), 1.43)),
                fails_if=fails_outside(1.43))
    yield Claim("median best stiffness (N m)", 1.73e-3,
                lambda: (m("stiffness_n_m"), twice(": the E row again (length and height on their bounds)")
                         or compare(m("stiffness_n_m"), 1.73e-3)), fails_if=fails_outside(1.73e-3))
    yield value("median best speed (cm/s)", 2.2, lambda: m("speed_cm_s"))
    yield Claim("longest fin wins: the GA's fins reach the 14 cm length bound (median best L, cm)", 14.0,
                lambda: (m("length_cm"), holds(at_bound())), "the median best length off the 14 cm bound")


TABLE_3_1 = {0.3: (3.58e-4, 0.92), 0.6: (7.80e-4, 2.37), 0.9: (1.38e-3, 3.02)}  # Hz: (N m, cm/s)


@judges("3.5")
def _j3_5(s):
    table = lambda: {round(float(r["frequency_hz"]), 2): r for r in s["table"]}
    s_max = lambda: float(s.get("config", {}).get("s_max", SPRING_N_M[1]))
    for f, (spring, speed) in TABLE_3_1.items():
        yield value(f"{f:g} Hz best spring (N m)", spring, lambda f=f: table()[f]["best_spring_n_m"],
                    bound=(0.0, s_max()) if "config" in s else SPRING_N_M)
        yield value(f"{f:g} Hz best speed (cm/s)", speed, lambda f=f: table()[f]["best_speed_cm_s"],
                    construction=CALIBRATED + ": C_D fitted on it" if f == CALIBRATION_3_1_HZ else "")

    def rising(key):
        t = table()
        v = [float(t[f][key]) for f in sorted(t)]
        return " < ".join(f"{x:.3g}" for x in v), holds(len(v) > 1 and all(a < b for a, b in zip(v, v[1:])))

    yield Claim("the best spring rises with frequency", "rises", lambda: rising("best_spring_n_m"),
                "a best spring that does not rise from 0.3 to 0.6 to 0.9 Hz")


@judges("3.6")
def _j3_6(s):
    sin, mno = lambda k: s["sinusoid"][k], lambda k: s["mno"][k]

    def same():
        a, b = _median(mno("fundamental_hz")), _median(sin("frequency_hz"))
        return a, holds(abs(a - b) <= 0.2 * b)

    yield value("sinusoid median best amplitude (deg)", 110.0, lambda: _median(sin("amplitude_deg")), bound=AMPLITUDE_DEG)
    yield value("sinusoid median best frequency (Hz)", 1.26, lambda: _median(sin("frequency_hz")), bound=FREQUENCY_HZ)
    yield value("sinusoid median best speed (cm/s)", 3.9, lambda: _median(sin("speed_cm_s")))
    yield value("MNO median fundamental (Hz)", 1.26, lambda: _median(mno("fundamental_hz")))
    yield value("MNO median best speed (cm/s)", 3.9, lambda: _median(mno("speed_cm_s")))
    yield Claim("MNO and sinusoid share the fundamental (within 20 %)", "same", same,
                "the MNO's median fundamental more than 20 % from the sinusoid's")


def _compared(x, y, paired=False):
    """(value text, verdict) of the comparison rule for a thunk."""
    verdict, p, e = comparison(x, y, paired)
    return f"p = {p:.2g}, effect {100 * e:+.1f} %", verdict


FAILS_BETTER = f"p >= {ALPHA:g} (one-sided; significant but under {100 * EFFECT_MIN:g} %: partly)"


@judges("3.7")
def _j3_7(s):
    sin, mno = lambda k: np.asarray(s["sinusoid"][k], float), lambda k: np.asarray(s["mno"][k], float)
    superset = DEFINITION + ": the co-evolution gene box contains the grid baseline"

    yield value("sinusoid median best frequency (Hz)", 4.2, lambda: _median(sin("frequency")), bound=FREQUENCY_HZ)
    # above the frequency where a full-stroke sinusoid outruns the servo's rate limit, every
    # amplitude of at least the stroke drives the same triangle: the gene is flat there and its
    # median is wherever the GA left it (tests/test_scoring.py measures the flatness)
    def amplitude():
        a, f = np.degrees(_median(sin("amplitude"))), _median(sin("frequency"))
        flat = a >= SERVO_STROKE_DEG and f >= SERVO_RATE_RAD_S / (2 * np.pi * np.radians(SERVO_STROKE_DEG))
        return a, (DEFINITION + ": a flat gene (rate-limited triangle)" if flat else compare(a, 100.0))

    yield Claim("sinusoid median best amplitude (deg)", 100.0, amplitude, fails_if=fails_outside(100.0))
    yield value("sinusoid median best spring (N m)", 1.7e-2, lambda: _median(sin("spring")), bound=SPRING_N_M)
    yield value("sinusoid best speed (cm/s)", 11.0, lambda: np.nanmax(sin("speed_cm_s")))
    yield value("MNO overall-best spring (N m)", 9.2e-3,
                lambda: mno("spring")[int(np.nanargmax(mno("speed_cm_s")))], bound=SPRING_N_M)
    yield value("MNO best speed (cm/s)", 8.3, lambda: np.nanmax(mno("speed_cm_s")))
    yield Claim(f"sinusoid beats MNO (runs' best speeds, one-sided Mann-Whitney, alpha {ALPHA})", "yes",
                lambda: _compared(sin("speed_cm_s"), mno("speed_cm_s")), FAILS_BETTER)
    yield Claim(f"co-evolved beats control only (runs vs the fixed-spring optimum, sign test, alpha {ALPHA})",
                "significantly", lambda: _compared(sin("speed_cm_s"), s["control_only_cm_s"]), FAILS_BETTER,
                construction=superset)
    yield Claim(f"co-evolved beats morphology only (runs vs the fixed-control optimum, sign test, alpha {ALPHA})",
                "significantly", lambda: _compared(sin("speed_cm_s"), s["morphology_only_cm_s"]), FAILS_BETTER,
                construction=superset)


@judges("3.8")
def _j3_8(s):
    b = lambda k: s["best"][k]
    yield value("best turner radius (cm)", 4.5, lambda: b("turning_radius_cm"))
    yield value("best turner frequency (Hz)", 2.2, lambda: b("frequency_hz"), bound=FREQUENCY_HZ)
    yield value("best turner spring (N m)", 1.2e-2, lambda: b("spring_n_m"), bound=SPRING_N_M)


@judges("3.9")
def _j3_9(s):
    yield value("median best spring (N m)", 1.5e-2, lambda: _median(s["per_run"]["spring"]), bound=SPRING_N_M)
    yield value("turner radius (cm)", 7.0, lambda: s["turner"]["turning_radius_cm"])
    yield value("turner speed (cm/s)", 1.0, lambda: s["turner"]["speed_cm_s"])
    yield value("swimmer frequency (Hz)", 4.6, lambda: s["swimmer"]["swim_frequency_hz"], bound=FREQUENCY_HZ)
    yield value("swimmer spring (N m)", 1.7e-2, lambda: s["swimmer"]["spring_n_m"], bound=SPRING_N_M)


TABLE_3_2 = dict(baseline=22.1, depth=33.5, length=38.9, flexibility=22.1, irregular=51.8)  # cm/s


@judges("3.10")
def _j3_10(s):
    t = lambda: {r["treatment"]: r for r in s["table"]}
    best = lambda n: float(t()[n]["best_speed_cm_s"])
    ran = [r["treatment"] for r in s.get("table", [])] or list(TABLE_3_2)  # a run may take fewer treatments
    for name in ran:  # absolute speeds: the calibrated baseline times a factor near 1; the gains are scored
        why = ("C_D fitted on 7.1's ~22 cm/s, the same fish and fin" if name == "baseline" else
               "the calibrated baseline times a factor near 1 (the speed-up row is scored)")
        yield value(f"{name}: best speed (cm/s)", TABLE_3_2[name], lambda name=name: best(name),
                    construction=f"{CALIBRATED}: {why}")
    for name in ran:
        if name == "baseline":
            continue
        gain = 100 * (TABLE_3_2[name] / TABLE_3_2["baseline"] - 1)
        get = lambda name=name: 100 * (best(name) / best("baseline") - 1)
        if name == "flexibility":  # Table 3.2: no gain; our flexibility space contains the baseline fin
            yield Claim(f"{name}: speed-up over the baseline (%)", gain, lambda get=get: (get(), DEFINITION +
                        ": the flexibility space contains the baseline fin, so its best is at least the baseline's"))
        else:
            yield value(f"{name}: speed-up over the baseline (%)", gain, get)

    yield Claim(f"irregular beats the baseline (runs' best speeds, Mann-Whitney, alpha {ALPHA})", "yes",
                lambda: _compared(t()["irregular"]["per_run_best_speed_cm_s"],
                                  t()["baseline"]["per_run_best_speed_cm_s"]), FAILS_BETTER)

    def fastest():
        speeds = {n: best(n) for n in t()}
        top = max(speeds, key=lambda n: -np.inf if math.isnan(speeds[n]) else speeds[n])
        return top, holds(top == "irregular")

    yield Claim("fastest treatment", "irregular", fastest, "another treatment fastest")


# ------------------------------------------------------------------------------ chapter 4

FAILS_RANGE = "a range overlapping less than half the union of the two"


@judges("4.1")
def _j4_1(s):
    def span(k, ref):
        lo, hi = (float(x) for x in s[k])
        return f"{lo:.3g}-{hi:.3g}", range_verdict(lo, hi, *ref)

    def trade_off():
        # On any two-objective front, sorted by speed, efficiency falls: the claim's content is
        # how much of each objective the front trades, here >= 10 % of its best on both.
        (vlo, vhi), (elo, ehi) = s["front_speed_cm_s"], s["front_efficiency_pct"]
        rel = [(hi - lo) / hi if hi > 0 else float("nan") for lo, hi in ((vlo, vhi), (elo, ehi))]
        return f"{rel[0]:.0%} of speed, {rel[1]:.0%} of efficiency", holds(int(s["front_size"]) > 1 and min(rel) >= 0.1)

    yield Claim("front speed min-max (cm/s)", "4.8-5.8", lambda: span("front_speed_cm_s", (4.8, 5.8)), FAILS_RANGE)
    yield Claim("front efficiency min-max (%)", "35-42", lambda: span("front_efficiency_pct", (35.0, 42.0)),
                FAILS_RANGE)
    yield Claim("trade-off: the front spans >= 10 % of both objectives", "17 % and 17 %", trade_off,
                "a front spanning less than 10 % of either objective")


@judges("4.2")
def _j4_2(s):
    def length_range():
        lo, hi = (float(x) for x in s["front_length_cm"])
        return f"{lo:.3g}-{hi:.3g}", range_verdict(lo, hi, 6.0, 12.0)

    sign = lambda k, positive: (float(s[k]), holds(float(s[k]) > 0 if positive else float(s[k]) < 0))
    sc = lambda k: float(s["scaled_median"][k])
    yield Claim("front fin length min-max (cm)", "6-12", length_range, FAILS_RANGE)
    yield Claim("d speed / d length (cm/s per cm)", "> 0", lambda: sign("slope_speed_per_length", True), "a slope <= 0")
    yield Claim("d efficiency / d length (% per cm)", "< 0", lambda: sign("slope_efficiency_per_length", False),
                "a slope >= 0")
    yield value("median length:height (eq. 4.1 keeps it >= 3)", 3.2, lambda: s["median_ratio"], rtol=0.1,
                domain=(3.0, math.inf))
    # which end of its range the front's modulus takes is a direction the simulation chose
    # (scored), not a value compared with a number
    yield Claim("median scaled modulus (0 = most flexible)", "near 0",
                lambda: (sc("modulus"), holds(sc("modulus") <= 0.1)), "a median scaled modulus above 0.1")
    yield Claim("median scaled amplitude - frequency", "> 0",
                lambda: (sc("amplitude") - sc("frequency"), holds(sc("amplitude") > sc("frequency"))),
                "the median scaled amplitude at or below the frequency's")
    yield value("median power / MAX_POWER", 1.0, lambda: s["median_power_fraction"], rtol=0.05, domain=(0.0, 1.0))


#: J/m = P / U = drag(U) / efficiency: along a speed-efficiency front sorted by speed, drag rises
#: and efficiency falls, so J/m rises monotonically (tests/test_verdicts.py proves it).
JPM_IDENTITY = DEFINITION + ": J/m = drag(U) / efficiency rises along any front sorted by speed"


@judges("4.3")
def _j4_3(s):
    yield Claim("front position of the lowest J/m (0-1; middle third)", "middle",
                lambda: (float(s["best_position"]), NOT), construction=JPM_IDENTITY)
    yield Claim("front position of the highest J/m (0-1)", "fast tail (1)",
                lambda: (float(s["worst_position"]), REPRODUCED), construction=JPM_IDENTITY)


# ------------------------------------------------------------------------------ chapter 5

#: Table 5.1 gene bounds in the units the summaries report (tested against e5_1.TABLE_5_1).
LENGTH_5_CM, HEIGHT_5_CM, SPRING_5_UN_M, FREQUENCY_5_HZ = (1.0, 4.0), (0.3, 1.3), (50.0, 1e5, "log"), (0.1, 5.0)
#: Electrical power is P_max (240 mW, eq. 5.3) x the PWR gene (0.1-1): its bounds in mW.
P_MAX_5_MW = 240.0
POWER_5_MW = (0.1 * P_MAX_5_MW, 1.0 * P_MAX_5_MW)


@judges("5.1")
def _j5_1(s):
    yield value("fastest Pareto speed (cm/s)", 8.6,
                lambda: measured(s, "fastest_speed_cm_s", "fastest Pareto speed (cm/s)"))
    yield value("lowest Pareto power (mW) = P_max x PWR", 24.0,
                lambda: measured(s, "lowest_power_mw", "lowest Pareto power (mW)"), bound=POWER_5_MW)
    yield value("final population feasible (fraction)", 1.0,
                lambda: measured(s, "feasible_fraction", "final population feasible (fraction)"), rtol=0.05,
                construction=DEFINITION + ": NSGA-II with constraint domination and one linear constraint "
                                          "keeps only feasible designs once one is found")


@judges("5.2")
def _j5_2(s):
    c = lambda name, k: float(s["clusters"][name][k])

    def variance():
        control = ("frequency", "pwr")
        cross = [t for t in s["brown_forsythe"] if (t["a"] in control) != (t["b"] in control)]
        wins = [t for t in cross if t["significant"] and (t["var_a"] > t["var_b"]) == (t["a"] in control)]
        return f"{len(wins)}/{len(cross)}", share(len(wins), len(cross))

    def frequency_separates():
        fs, fe = c("speed", "median_frequency"), c("energy", "median_frequency")
        return f"{fs:.3g} vs {fe:.3g}", holds(fs > 1.1 * fe)

    yield value("median length, Pareto (cm)", 3.4, lambda: measured(s, "median_length_cm", "median length, Pareto (cm)"),
                rtol=0.15, bound=LENGTH_5_CM)
    yield value("median height, Pareto (cm)", 1.0, lambda: measured(s, "median_height_cm", "median height, Pareto (cm)"),
                rtol=0.15, bound=HEIGHT_5_CM)
    yield value("median spring, Pareto (uN m/rad)", 50.0,
                lambda: measured(s, "median_spring_un_m", "median spring, Pareto (uN m/rad)"), rtol=0.5,
                bound=SPRING_5_UN_M)
    yield Claim("control vs morphology variance: significant, control larger (pairs)", "6/6", variance,
                "half or fewer of the control-morphology pairs significant with control larger")
    yield Claim("energy cluster median PWR (the cluster is P < 60 mW, i.e. PWR < 0.25)", 0.2,
                lambda: (c("energy", "median_pwr"), DEFINITION))
    # the cluster definition (P >= 60 mW) keeps the median at PWR >= 0.25: only "above" can fail
    yield value("speed cluster median PWR (the cluster is P >= 60 mW, i.e. PWR >= 0.25)", 0.5,
                lambda: c("speed", "median_pwr"), domain=(0.25, 1.0))
    yield value("energy cluster median frequency (Hz)", 1.5, lambda: c("energy", "median_frequency"),
                bound=FREQUENCY_5_HZ)
    yield value("speed cluster median frequency (Hz)", 4.0, lambda: c("speed", "median_frequency"),
                bound=FREQUENCY_5_HZ)
    yield Claim("frequency separates the clusters: speed median > 1.1 x energy median (Hz)", "4 vs 1.5",
                frequency_separates, "the speed cluster's median frequency within 10 % of the energy cluster's")
    yield value("speed/energy cluster median speed ratio", 2.0,
                lambda: c("speed", "median_speed_cm_s") / c("energy", "median_speed_cm_s"))
    yield value("median pulse (activation) time, non-local (ms)", 64.0, lambda: s["activation_ms"]["median"], rtol=0.2)


TABLE_5_3 = dict(best_speed=8.6, best_energy=2.2, dominated=3.2, hand_chosen=2.7)  # cm/s, simulation column
#: The Table 5.2 design the chapter-5 body's C_D was fitted on (docs/chapter5.md).
CALIBRATION_5_3 = "best_speed"


@judges("5.3")
def _j5_3(s):
    base = lambda n: float(s["base_speed_cm_s"][n])
    for name, theirs in TABLE_5_3.items():
        yield value(f"{name.replace('_', ' ')} simulated speed (cm/s)", theirs, lambda name=name: base(name),
                    construction=CALIBRATED + ": C_D fitted on it" if name == CALIBRATION_5_3 else "")

    def ranking():
        rho = spearman([base(n) for n in TABLE_5_3], list(TABLE_5_3.values()))
        return rho, holds(rho > 0.7)

    def spread():
        sp = s["morphology_spread_cm_s"]
        r = float(sp["best_energy"]) / float(sp["best_speed"])
        return r, holds(r < 1)

    def slows():
        k = s["morphology_slows_best_speed"]
        return sum(map(bool, k.values())), share(sum(map(bool, k.values())), len(k))

    sweep = "best speed: {} speed of its control sweeps (cm/s)"
    yield Claim("Table 5.3 ranking: Spearman rho with the dissertation's simulation (> 0.7)", 1.0, ranking,
                "rho <= 0.7")
    yield value(sweep.format("slowest"), 1.0, lambda: measured(s, "control_sweep_min_cm_s", sweep.format("slowest")),
                rtol=0.5, domain=(0.0, math.inf))
    yield value(sweep.format("fastest"), 9.0, lambda: measured(s, "control_sweep_max_cm_s", sweep.format("fastest")),
                construction=CALIBRATED + ": the sweep contains the design C_D was fitted on")
    for end, theirs in (("low", 20.0), ("high", 220.0)):
        q = f"best speed: PWR-sweep power range, {end} end (mW) = P_max x the PWR gene's bound"
        old = f"best speed: PWR-sweep power range, {end} end (mW)"
        yield q, theirs, lambda end=end, old=old: (float(measured(s, f"pwr_sweep_{end}_mw", old)), DEFINITION)
    yield Claim("PWR > 0.5 buys little speed: slope above / below 0.5 (< 1/3)", 0.0,
                lambda: (float(s["pwr_slope_ratio"]), holds(float(s["pwr_slope_ratio"]) < 1 / 3)),
                "a slope ratio >= 1/3")
    yield Claim("best speed: every morphology change slows it (sweeps of L, H, spring)", 3, slows,
                "one or none of the three sweeps slows it")
    yield Claim("morphology matters less for best energy: speed spread ratio energy/speed (< 1)", "< 1", spread,
                "a spread ratio >= 1")


# ------------------------------------------------------------------------------ chapter 6


def tracks(mae_cm_s) -> bool:
    """A controller tracks while its MAE <= TRACKING_LEVEL_CM_S."""
    return math.isfinite(float(mae_cm_s)) and float(mae_cm_s) <= TRACKING_LEVEL_CM_S


LEVEL = f"MAE <= {TRACKING_LEVEL_CM_S:.2g} cm/s"


FAILS_TRACKS, FAILS_LOSES = f"an MAE above {TRACKING_LEVEL_CM_S:.2g} cm/s", f"an MAE at or below {TRACKING_LEVEL_CM_S:.2g} cm/s"


@judges("6.1")
def _j6_1(s):
    yield Claim(f"typical MFAC MAE on the default fin (cm/s; poor = not {LEVEL})", "poor tracking (Fig. 6.5)",
                lambda: (float(s["mae_cm_s"]), holds(not tracks(s["mae_cm_s"]))), FAILS_LOSES)
    yield "tuned PID MAE, same fin and reference (cm/s)", "-", lambda: (float(s["pid_mae_cm_s"]), INFO)


def _best(s):
    return int(np.nanargmin(np.asarray(s["fitness_cm_s"], float)))


@judges("6.2")
def _j6_2(s):
    h = lambda: np.asarray(s["mae_halves_cm_s"], float)

    def own():
        first = h()[_best(s), 0]
        return first, holds(tracks(first))

    def repetition():  # a level claim: the tracking level decides; the paired test is shown
        first, second = h()[_best(s)]
        _, p, e = comparison(h()[:, 1], h()[:, 0], paired=True)
        text = f"{second:.3g} (runs' second / first half: paired sign test p = {p:.2g}, {100 * e:+.1f} %)"
        return text, holds(not tracks(second))

    def replicates():
        lost = [not tracks(b) for a, b in h()]
        return f"{sum(lost)}/{len(lost)}", share(sum(lost), len(lost))

    yield Claim(f"best single-evaluation MAE on its own 60 s (cm/s; good = {LEVEL})", "good (Fig. 6.6)", own,
                FAILS_TRACKS)
    yield Claim(f"same controller, repeated reference, second half (cm/s; fails = not {LEVEL})", "poorer from 80 s",
                repetition, f"the best's second half within {TRACKING_LEVEL_CM_S:.2g} cm/s")
    yield Claim("runs whose best loses tracking on the repetition", "all replicates", replicates,
                "half or fewer of the runs' best lose tracking")
    # The 9-evaluation 6.3 controller, trained on these fins, does no better on the worst one:
    # the row measures the plant's authority there, not overfitting (shown, not scored).
    yield ("best single-evaluation MAE, worst of the 9 Table 6.2 fins (cm/s; the plant's limit there, not "
           "overfitting: shown)", "does not adapt to other fins",
           lambda: (float(np.nanmax(np.asarray(s["table_6_2_mae_cm_s"], float))), INFO))


@judges("6.3")
def _j6_3(s):
    mae = lambda n: float(s["test_mae_cm_s"][n][_best(s)])

    def contrast():
        nine = {n: v[_best(s)] for n, v in s["test_mae_cm_s"].items() if n != "default fin"}
        single = s["single_test_mae_cm_s"]
        a = sum(map(tracks, nine.values()))
        b = sum(tracks(single[n]) for n in nine)
        return f"{a} vs {b} of {len(nine)}", holds(a > b)

    yield Claim(f"best 9-evaluation MAE, default fin (cm/s; tracks = {LEVEL})", "tracks",
                lambda: (mae("default fin"), holds(tracks(mae("default fin")))), FAILS_TRACKS)
    battery = ("length 80 %", "length 120 %", "flexibility 150 %", "length 80 %, flexibility 120 %",
               "length 120 %, flexibility 80 %", "repeated reference, second half", "alternating reference")
    for name in [n for n in s.get("test_mae_cm_s", {}) if n != "default fin"] or battery:
        yield Claim(f"MAE on {name} (cm/s)", "adapts (tracks)", lambda name=name: (mae(name), holds(tracks(mae(name)))),
                    FAILS_TRACKS)
    yield Claim("novel cases tracked: 9-evaluation vs single-evaluation (6.2) best",
                "9-evaluation adapts, single overfits", contrast,
                "the single-evaluation controller tracking as many novel cases")


@judges("6.4")
def _j6_4(s):
    def rng(k, ref):
        lo, hi = (float(x) for x in s[k])
        return f"{lo:g}-{hi:g}", range_verdict(lo, hi, *ref, slack=15.0)

    yield Claim("length adaptation range (% of default)", "60-137", lambda: rng("length_range_pct", (60, 137)),
                FAILS_RANGE)
    yield Claim("flexibility adaptation range (% of default)", "90-160",
                lambda: rng("flexibility_range_pct", (90, 160)), FAILS_RANGE)


@judges("6.5")
def _j6_5(s):
    wide, nine = lambda: s["wide_test_mae_cm_s"], lambda: s["nine_test_mae_cm_s"]

    def overall():
        k = sum(kind(comparison(wide()[n], nine()[n])[0]) == REPRODUCED for n in wide())
        return f"{k}/{len(wide())}", share(k, len(wide()))

    for name in s.get("test_names") or []:
        yield Claim(f"{name}: wide-set runs' MAE > 6.3 runs' (Mann-Whitney, alpha {ALPHA}, effect "
                    f">= {100 * EFFECT_MIN:g} %)", "worse than 6.3",
                    lambda name=name: _compared(wide()[name], nine()[name]), FAILS_BETTER)
    yield Claim("test cases where the wide-set runs are significantly worse", "all", overall,
                "half or fewer of the test cases significantly and practically worse")


@judges("6.6")
def _j6_6(s):
    # the first segment count of the table is the one the verdicts use (e6_6: ``segments``)
    by = lambda: {float(r["flexibility_pct"]): r for r in s["table"]
                  if int(r["segments"]) == int(s["table"][0]["segments"])}
    sw = lambda: by()[200.0]["switch_frequencies_hz"]

    def first():
        r = by()[200.0]
        if r["kind"] != "switching" or not r["switch_frequencies_hz"]:
            return "never", NOT
        return scored(r["switch_frequencies_hz"][0], 1.5)

    def back():
        return ("never", NOT) if len(sw()) < 2 else scored(sw()[1], 3.5)

    def earlier():
        b = by()
        firsts = [(b[k]["switch_frequencies_hz"] or [np.inf])[0] for k in sorted(b)]
        return str(all(a >= c for a, c in zip(firsts, firsts[1:]))), holds(all(a >= c for a, c in zip(firsts, firsts[1:])))

    def loop_model():
        n = int(s["table"][0]["segments"])
        other = [r for r in s["table"] if int(r["segments"]) != n and r["kind"] != "direct"]
        return ", ".join(f"{float(r['flexibility_pct']):g} %" for r in other) or "none", INFO

    yield ("default fin's top speed at 20 degrees (cm/s)", 15.0,
           lambda: (float(by()[100.0]["peak_speed_cm_s"]), CALIBRATED + ": the MFAC fish's C_D fitted on it"))
    yield Claim("200 % fin: first direct->reverse switch (Hz)", 1.5, first, "no switch, or " + fails_outside(1.5))
    yield Claim("200 % fin: back to direct-acting (Hz)", 3.5, back, "no switch back, or " + fails_outside(3.5))
    yield Claim("more flexible fins turn reverse-acting at lower frequency", "True (Fig. 6.14)", earlier,
                "a stiffer fin switching at a lower frequency than a more flexible one")
    yield "closed-loop (3-segment) model: fins that are not direct-acting", "-", loop_model


@judges("6.7")
def _j6_7(s):
    after = lambda i: float(s["table"][i]["mae_after_cm_s"])
    yield Claim(f"9-evaluation MFAC MAE after damage (cm/s; {LEVEL})", "regains tracking",
                lambda: (after(0), holds(tracks(after(0)))), FAILS_TRACKS)
    yield Claim("same network, learning off from the damage on (cm/s)", "non-adaptive loses tracking",
                lambda: (after(1), holds(not tracks(after(1)))), FAILS_LOSES)
    yield Claim("single-evaluation MFAC after damage (cm/s)", "loses tracking (does not adapt)",
                lambda: (after(2), holds(not tracks(after(2)))), FAILS_LOSES)
    yield "typical MFAC after damage (cm/s)", "-", lambda: (after(3), INFO)
    yield "tuned PID after damage (cm/s)", "-", lambda: (after(4), INFO)


# ------------------------------------------------------------------------------ chapter 7

#: Table 7.2 limits (cm, cm, GPa) and Table 7.4 MAE (%): (boundary, volume).
TABLE_7_2_LIMITS = {"length": (6.0, 8.4), "depth": (1.0, 2.7), "modulus": (2.5, 3.0)}
TABLE_7_4 = {"base": (2.76, 2.60), "length_min": (9.30, 7.63), "length_max": (2.74, 2.73),
             "depth_min": (6.23, 4.87), "depth_max": (3.12, 2.92), "modulus_min": (2.98, 2.93),
             "rand_boundary": (4.70, 4.54), "rand_volume": (3.19, 3.14)}
#: 7.3 "much larger" feasible region: at least this many times the feasible fins inside the
#: one-at-a-time box. 7.6 "quickly adapts and re-establishes tracking": MAE after the damage
#: <= RECOVERY_FACTOR x before.
MUCH_LARGER = 2.0
RECOVERY_FACTOR = 1.5


#: 7.1 gene bounds (cm, cm, GPa; tested against e7_1.LOWER / UPPER).
LENGTH_7_CM, DEPTH_7_CM, MODULUS_7_GPA = (2.0, 20.0), (0.5, 4.0), (0.1, 3.0)


@judges("7.1")
def _j7_1(s):
    d = lambda k: float(s["median_design"][k])

    def within_10():
        m = np.asarray(s["mean_best_per_generation_cm_s"], float)
        r = 100 * m[min(10, len(m)) - 1] / m[-1]
        return r, holds(r >= 95.0)

    yield value("best speed (cm/s), mean of runs", 22.0, lambda: _median(s["best_speed_cm_s"]),
                construction=CALIBRATED + ": C_D fitted to it")
    yield Claim("converged within 10 generations (mean best at 10 / final, %)", ">= 95", within_10,
                "the mean best at generation 10 below 95 % of the final")
    yield value("evolved fin length (cm), median", 8.0, lambda: d("length_cm"), rtol=0.15, bound=LENGTH_7_CM)
    yield value("evolved fin depth (cm), median", 2.6, lambda: d("depth_cm"), rtol=0.15, bound=DEPTH_7_CM)
    # the dissertation's optimum sits on the 3.0 GPa limit; on the bound ours is a definition too
    yield value("evolved modulus (GPa), median: at the 3.0 GPa fabrication limit", 3.0, lambda: d("modulus_gpa"),
                rtol=0.05, bound=MODULUS_7_GPA)


@judges("7.2")
def _j7_2(s):
    lim = lambda n, i: float(s["limits"][n][i])
    unit = {"length": "cm", "depth": "cm", "modulus": "GPa"}
    for n in ("length", "depth", "modulus"):
        yield value(f"{n} lower limit ({unit[n]})", TABLE_7_2_LIMITS[n][0], lambda n=n: lim(n, 0), rtol=0.1)
        if n == "modulus":
            yield "modulus upper limit (GPa)", 3.0, lambda: (lim("modulus", 1), DEFINITION + ": the range's upper bound")
        else:
            yield value(f"{n} upper limit ({unit[n]})", TABLE_7_2_LIMITS[n][1], lambda n=n: lim(n, 1), rtol=0.1)
    yield "best boundary controller: mean MAE over its scenarios (% of 20 cm/s)", "-", \
        lambda: (float(np.nanmin(s["best_cost_pct"])), INFO)


@judges("7.3")
def _j7_3(s):
    def larger():
        r = float(s["feasible"]) / max(1, int(s["feasible_in_box"]))
        return r, holds(r >= MUCH_LARGER)

    yield Claim(f"feasible fins in the sweep / inside the one-at-a-time box (much larger: >= {MUCH_LARGER:g})",
                "much larger", larger, f"fewer than {MUCH_LARGER:g} x the feasible fins inside the box")
    yield Claim("fin 6.4 x 2.1 cm, 2.1 GPa (outside the box) is feasible", "feasible",
                lambda: (bool(s["damaged_fin_feasible"]), holds(s["damaged_fin_feasible"])), "that fin infeasible")
    yield "fins simulated in the sweep (x 3 frequencies)", 62068, lambda: (int(s["simulated_fins"]), INFO)
    yield "sweep wall time (s)", "-", lambda: (float(s["sweep_wall_s"]), INFO)


@judges("7.4")
def _j7_4(s):
    yield value("same boundaries as the sweep: balanced accuracy of the mode on the 7.3 grid (1 = same)", 1.0,
                lambda: s["agreement_with_sweep"]["balanced_accuracy"], rtol=0.1, domain=(0.0, 1.0))
    yield "tested scenarios", 10000, lambda: (int(s["n_tested"]), INFO)


FAILS_VOLUME = (f"the boundary controllers significantly (alpha {ALPHA:g}) and by >= {100 * EFFECT_MIN:g} % "
                "better")


@judges("7.5")
def _j7_5(s):
    rows = s["mae_pct"]

    def worse(name):  # the claim fails when the boundary MAE is lower: volume worse
        return comparison(rows[name]["volume"], rows[name]["boundary"])

    def one(name):
        verdict, p, e = worse(name)
        b, v = rows[name]["boundary"], rows[name]["volume"]
        text = f"{_median(b):.2f} / {_median(v):.2f} (boundary better: p {p:.2g}, {100 * e:+.1f} %)"
        return text, {REPRODUCED: NOT, NOT: REPRODUCED}.get(verdict, PARTLY + ": significantly but slightly worse")

    for name in rows:
        theirs = TABLE_7_4.get(name)
        yield Claim(f"{name}: MAE % boundary / volume, median of runs (volume not worse)",
                    "-" if theirs is None else f"{theirs[0]:.2f} / {theirs[1]:.2f}", lambda name=name: one(name),
                    FAILS_VOLUME)

    def everywhere():
        bad = [n for n in rows if worse(n)[0] == REPRODUCED]
        return ", ".join(bad) or "every row", share(len(rows) - len(bad), len(rows))

    yield Claim("volume equal or better in every case", "every row", everywhere,
                "half or more of the rows with the boundary controllers significantly and practically better")


@judges("7.6")
def _j7_6(s):
    def recovers():
        before, after = (float(x) for x in s["mae_cm_s"]["adaptive"])
        return after / before, holds(after <= RECOVERY_FACTOR * before)

    yield Claim(f"adaptive: MAE after / before the damage (recovers: <= {RECOVERY_FACTOR:g})", "quick recovery",
                recovers, f"an MAE after the damage above {RECOVERY_FACTOR:g} x the one before")
    yield "learning stopped at the damage: MAE after (cm/s)", "-", lambda: (float(s["mae_cm_s"]["frozen"][1]), INFO)


#: 7.7 (section 7.4.4): the text's scores, ~100 / ~70 / ~90 % of perfect for known / unknown /
#: inferred positions. Any score 100 x (1 - e / e0) puts a treatment's held-out error at
#: (100 - score) / 100 x e0, so the ratios of the errors do not depend on the zero point e0
#: (ours, the intact robot's error, is large next to every evolved model's and crowds every
#: score near 100 %). Judged on the raw held-out errors: known / unknown = 0 / 30 (at most
#: EEA_KNOWN_RATIO: "~100 %" rounds a score of 97 % or more), inference / unknown = 10 / 30.
EEA_PCT = {"known": 100.0, "unknown": 70.0, "inference": 90.0}
EEA_KNOWN_RATIO = 0.1
EEA_INFERENCE_RATIO = (100 - EEA_PCT["inference"]) / (100 - EEA_PCT["unknown"])


@judges("7.7")
def _j7_7(s):
    err = lambda t: np.asarray(s["battery_error"][t], float)

    def beats(a, b):
        verdict, p, e = comparison(err(b), err(a))
        return f"{_median(err(a)):.3g} vs {_median(err(b)):.3g} (p {p:.2g})", verdict

    yield Claim(f"known beats unknown positions: held-out error lower (one-sided Mann-Whitney over runs, alpha "
                f"{ALPHA:g})", "100 % vs ~70 %", lambda: beats("known", "unknown"), FAILS_BETTER)
    yield Claim(f"inference beats unknown positions: held-out error lower (one-sided Mann-Whitney over runs, alpha "
                f"{ALPHA:g})", "~90 % vs ~70 %", lambda: beats("inference", "unknown"), FAILS_BETTER)
    ratio = lambda a, b: _median(err(a)) / _median(err(b))
    yield Claim(f"known / unknown held-out error, medians of runs (~100 vs ~70 %: 0; <= {EEA_KNOWN_RATIO:g})", 0.0,
                lambda: (ratio("known", "unknown"), holds(ratio("known", "unknown") <= EEA_KNOWN_RATIO)),
                f"a ratio above {EEA_KNOWN_RATIO:g}")
    yield value("inference / unknown held-out error, medians of runs (~90 vs ~70 %: 1/3)", EEA_INFERENCE_RATIO,
                lambda: ratio("inference", "unknown"))
    for t, ref in EEA_PCT.items():
        yield (f"{t} positions: median score (% of perfect; zero point = the intact robot, shown)", ref,
               lambda t=t: (_median(s["score_pct"][t]), INFO))
    yield "intact robot's error on the test battery (the 0 % reference)", "-", lambda: (float(s["intact_error"]), INFO)


# ------------------------------------------------------------------------------ chapter 8

#: 8.1 (section 8.4): "in either case, the system will be able to continue operation despite
#: significant damage". Our experiment (fishjax/experiments/chapter8/e8_1.py), counted beyond
#: the dissertation. Per damage case: without damage no departure is detected; with it, the
#: departure is detected after the damage and the recovered controller tracks better than
#: the mode's controller kept (the comparison rule; the kept controller is deterministic, one
#: value in every run, so the exact sign test). Whether the 7.6 damage (which the adaptive
#: controller rides out) is detected is shown, not scored.
QUIET_CASE, RIDDEN_CASE = "none", "7.6 damage"


@judges("8.1")
def _j8_1(s):
    t_sw = float(s["switch_time"])
    for case, c in s["cases"].items():
        det = c["detected_at"]
        if case in (QUIET_CASE, RIDDEN_CASE):
            quiet = all(d is None for d in det)
            label = " (no damage)" if case == QUIET_CASE else " (the adaptive controller rides it out, 7.6)"
            yield Claim(f"{case}: no departure detected" + label, "-",
                        lambda det=det, quiet=quiet, case=case: ("none" if quiet else
                                                                 f"at {next(d for d in det if d is not None):g} s",
                                                                 holds(quiet) if case == QUIET_CASE else INFO),
                        "a departure detected in any run")
            continue
        yield Claim(f"{case}: departure detected after the damage at {t_sw:g} s (s)", "-",
                    lambda det=det: (_median([d for d in det if d is not None]) if any(d is not None for d in det)
                                     else "not detected", holds(all(d is not None and d >= t_sw for d in det))),
                    f"a run with no detection, or one before {t_sw:g} s")
        if "mae_cm_s" not in c:  # never detected: the loop did not run
            continue

        def better(c=c):
            m = c["mae_cm_s"]
            verdict, p, e = comparison(m["no_recovery"], m["recovery"])
            fixed = _one_value(m["no_recovery"]) is not None or _one_value(m["recovery"]) is not None
            test = "sign test" if fixed else "Mann-Whitney"
            return (f"{_median(m['recovery']):.2f} vs {_median(m['no_recovery']):.2f} cm/s ({test} p {p:.2g})",
                    verdict)

        yield Claim(f"{case}: recovery tracks better than no recovery over runs (alpha {ALPHA:g}; a fixed "
                    f"no-recovery value: exact sign test)", "continues operation despite damage", better,
                    FAILS_BETTER)
        yield (f"{case}: recovery / oracle MAE (median)", "-",
               lambda c=c: (_median(c["mae_cm_s"]["recovery"]) / _median(c["mae_cm_s"]["oracle"]), INFO))
        yield (f"{case}: self-model length / depth / modulus relative error (median)", "-",
               lambda c=c: (" / ".join(f"{v:.2f}" for v in np.nanmedian(np.asarray(c["self_model_rel_error"]), 0)),
                            INFO))


# ------------------------------------------------------------------------------ beyond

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
