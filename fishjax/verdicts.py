"""Reproduction verdicts: each one a small pure function of an experiment's measured numbers.

A *judge* (one per experiment id, ``@judges("3.7")``) reads a summary -- the dict an
experiment returns, or a published ``summary.json`` -- and yields its claims as
``(quantity, dissertation, thunk)``; ``thunk()`` returns ``(fishjax value, verdict)``.
:func:`judge` evaluates them; a claim whose numbers the summary lacks becomes
:data:`STALE` ("stale: needs re-run") instead of a guess. So changing a judge re-judges the
published results without re-running them (``scripts/publish_results.py --rejudge``).

Verdict kinds (the text before any ``:`` of a verdict):

- scored: ``reproduced``, ``partly``, ``not``;
- shown, never counted: ``calibrated`` (the quantity was used to fit a model constant, e.g.
  a body's C_D; docs/model.md) and ``definition`` (it follows from our own definitions or
  gene bounds, so no simulation could have contradicted it);
- ``-`` (information only) and :data:`STALE`.

Significance: one-sided Mann-Whitney U over replicate runs at :data:`ALPHA` = 0.05.
Controllers are judged on an absolute tracking level (:data:`TRACKING_LEVEL_CM_S`).
"""
from __future__ import annotations

import math
from collections import Counter

import numpy as np

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not"
CALIBRATED, DEFINITION = "calibrated", "definition"
INFO, STALE = "-", "stale: needs re-run"
SCORED = (REPRODUCED, PARTLY, NOT)
KINDS = SCORED + (CALIBRATED, DEFINITION)
ALPHA = 0.05  # one-sided significance level of every statistical verdict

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


def compare(value, target, rtol=0.3, partly=2.0) -> str:
    """reproduced within ``rtol`` (relative) of ``target``, partly within a factor
    ``partly``, else not (also for non-finite values)."""
    v, d = float(value), float(target)
    if not (math.isfinite(v) and math.isfinite(d)):
        return NOT
    if abs(v - d) <= rtol * abs(d):
        return REPRODUCED
    return PARTLY if d != 0 and 1 / partly <= v / d <= partly else NOT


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
    the overlap covers at least half of the reference range; else not."""
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return NOT
    near = (lambda a, b: abs(a - b) <= slack) if slack is not None else (lambda a, b: abs(a - b) <= tol * abs(b))
    if near(lo, ref_lo) and near(hi, ref_hi):
        return REPRODUCED
    overlap = min(hi, ref_hi) - max(lo, ref_lo)
    return PARTLY if overlap >= 0.5 * (ref_hi - ref_lo) else NOT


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


def significantly_greater(x, y, alpha=ALPHA):
    """(verdict, p): reproduced when the runs ``x`` exceed ``y`` at ``alpha``: a one-sided
    Mann-Whitney U test against the runs ``y``, or the sign test when ``y`` is one fixed value."""
    if np.size(y) == 1:
        p = sign_test(x, float(np.ravel(y)[0]), "greater")
    else:
        _, p = mann_whitney_u(x, y, "greater")
    return holds(p < alpha), p


def spearman(x, y) -> float:
    """Spearman rank correlation of two equal-length samples (average ranks for ties)."""
    rx, ry = _ranks(x), _ranks(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = math.sqrt(float((rx ** 2).sum() * (ry ** 2).sum()))
    return float((rx * ry).sum() / den) if den > 0 else float("nan")


# ---------------------------------------------------------------------------- the judging

JUDGES: dict = {}


def judges(eid: str):
    """Register ``fn(summary) -> iterable of (quantity, dissertation, thunk)`` for ``eid``."""

    def deco(fn):
        JUDGES[eid] = fn
        return fn

    return deco


def has_judge(eid: str) -> bool:
    return eid in JUDGES


def judge(eid: str, summary: dict) -> list[dict]:
    """The rows of experiment ``eid`` judged from ``summary``: dicts with quantity,
    fishjax, dissertation, verdict. Claims whose numbers are missing are STALE."""
    rows = []
    for quantity, dissertation, thunk in JUDGES[eid](summary):
        try:
            value, verdict = thunk()
        except (KeyError, IndexError, TypeError, ValueError):
            value, verdict = "-", STALE
        if isinstance(value, (np.floating, np.integer)):
            value = value.item()
        rows.append(dict(quantity=quantity, fishjax=value, dissertation=dissertation, verdict=verdict))
    return rows


def rejudge(summary: dict) -> dict:
    """A copy of ``summary`` with its rows re-derived by the current judge (if any)."""
    eid = summary.get("id")
    if not has_judge(eid):
        return dict(summary)
    return dict(summary, rows=judge(eid, summary))


def chapter(eid: str) -> str:
    return str(eid).split(".")[0]


def counts(summaries) -> dict:
    """{chapter: Counter of verdict kinds} over the rows of ``summaries`` (KINDS and stale)."""
    out: dict = {}
    for s in summaries:
        c = out.setdefault(chapter(s.get("id", "?")), Counter())
        for r in s.get("rows", []):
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


def scored(value, target, **kw):
    """``(value, compare(value, target))`` for a thunk."""
    return float(value), compare(value, target, **kw)


def _median(x):
    return float(np.nanmedian(np.asarray(x, float)))


# ------------------------------------------------------------------------------ chapter 3


@judges("3.1")
def _j3_1(s):
    def interior():
        e, cfg = float(s["peak_modulus_gpa"]), s["config"]
        first = float(cfg["e_max_gpa"]) / int(cfg["points"])
        return e, holds(first * 1.001 < e < float(cfg["e_max_gpa"]) * 0.999)

    yield "peak predicted speed (cm/s)", 5.1, lambda: scored(s["peak_speed_cm_s"], 5.1)
    yield "E at the peak (GPa)", 0.9, lambda: scored(s["peak_modulus_gpa"], 0.9)
    yield "intermediate E is fastest (peak inside the sweep, GPa)", "interior", interior


@judges("3.2")
def _j3_2(s):
    yield "median final E (GPa)", 1.9, lambda: scored(s["median_final_modulus_gpa"], 1.9)
    yield "median final speed (cm/s)", 1.4, lambda: scored(s["median_final_speed_cm_s"], 1.4)


@judges("3.3")
def _j3_3(s):
    yield "median best E (GPa)", 1.9, lambda: scored(s["median_best_modulus_gpa"], 1.9)
    yield "median best speed (cm/s)", 1.4, lambda: scored(s["median_best_speed_cm_s"], 1.4)


LENGTH_MAX_3_4_CM = 14.0  # cm, the 3.4 length gene's upper bound (and the dissertation's optimum)
SPRING_MAX_3_7 = 1.8e-2  # N m, the upper bound of the 3.7 spring gene (chapter3.SPRING)


@judges("3.4")
def _j3_4(s):
    m = lambda k: float(s["median_best"][k])  # noqa: E731
    at_bound = lambda: m("length_cm") >= 0.99 * LENGTH_MAX_3_4_CM  # noqa: E731

    def bound_or(k, target):
        return m(k), DEFINITION + ": the length gene's upper bound" if at_bound() else compare(m(k), target)

    yield "median best E (GPa)", 7.55, lambda: scored(m("modulus_gpa"), 7.55)
    yield "median best length (cm)", 14.0, lambda: bound_or("length_cm", 14.0)
    yield "median best height (cm) = fixed area / length", 1.43, lambda: bound_or("height_cm", 1.43)
    yield "median best stiffness (N m)", 1.73e-3, lambda: scored(m("stiffness_n_m"), 1.73e-3)
    yield "median best speed (cm/s)", 2.2, lambda: scored(m("speed_cm_s"), 2.2)
    yield ("longest fin wins: the GA's fins reach the 14 cm length bound (median best L, cm)", 14.0,
           lambda: (m("length_cm"), holds(at_bound())))


TABLE_3_1 = {0.3: (3.58e-4, 0.92), 0.6: (7.80e-4, 2.37), 0.9: (1.38e-3, 3.02)}  # Hz: (N m, cm/s)
#: Table 3.1's speed that the prototype's C_D was fitted on (docs/model.md); the others are held out.
CALIBRATION_3_1_HZ = 0.9


@judges("3.5")
def _j3_5(s):
    table = lambda: {round(float(r["frequency_hz"]), 2): r for r in s["table"]}  # noqa: E731
    for f, (spring, speed) in TABLE_3_1.items():
        yield (f"{f:g} Hz best spring (N m)", spring,
               lambda f=f, spring=spring: scored(table()[f]["best_spring_n_m"], spring))
        if f == CALIBRATION_3_1_HZ:
            yield (f"{f:g} Hz best speed (cm/s)", speed,
                   lambda f=f: (float(table()[f]["best_speed_cm_s"]), CALIBRATED + ": C_D fitted on it"))
        else:
            yield f"{f:g} Hz best speed (cm/s)", speed, lambda f=f, speed=speed: scored(table()[f]["best_speed_cm_s"], speed)

    def rising(key):
        t = table()
        v = [float(t[f][key]) for f in sorted(t)]
        return " < ".join(f"{x:.3g}" for x in v), holds(len(v) > 1 and all(a < b for a, b in zip(v, v[1:])))

    yield "the best spring rises with frequency", "rises", lambda: rising("best_spring_n_m")


@judges("3.6")
def _j3_6(s):
    sin, mno = lambda k: s["sinusoid"][k], lambda k: s["mno"][k]  # noqa: E731

    def share():
        a, b = _median(mno("fundamental_hz")), _median(sin("frequency_hz"))
        return a, holds(abs(a - b) <= 0.2 * b)

    yield "sinusoid median best amplitude (deg)", 110.0, lambda: scored(_median(sin("amplitude_deg")), 110.0)
    yield "sinusoid median best frequency (Hz)", 1.26, lambda: scored(_median(sin("frequency_hz")), 1.26)
    yield "sinusoid median best speed (cm/s)", 3.9, lambda: scored(_median(sin("speed_cm_s")), 3.9)
    yield "MNO median fundamental (Hz)", 1.26, lambda: scored(_median(mno("fundamental_hz")), 1.26)
    yield "MNO median best speed (cm/s)", 3.9, lambda: scored(_median(mno("speed_cm_s")), 3.9)
    yield "MNO and sinusoid share the fundamental (within 20 %)", "same", share


@judges("3.7")
def _j3_7(s):
    sin, mno = lambda k: np.asarray(s["sinusoid"][k], float), lambda k: np.asarray(s["mno"][k], float)  # noqa: E731

    def beats(x, y):
        verdict, p = significantly_greater(x, y)
        return f"p = {p:.2g}", verdict

    yield "sinusoid median best frequency (Hz)", 4.2, lambda: scored(_median(sin("frequency")), 4.2)
    yield "sinusoid median best amplitude (deg)", 100.0, lambda: scored(np.degrees(_median(sin("amplitude"))), 100.0)
    def spring(value, target):  # an optimum on the gene's bound follows from the bound
        if value >= 0.99 * SPRING_MAX_3_7:
            return float(value), DEFINITION + ": the spring gene's upper bound"
        return scored(value, target)

    yield "sinusoid median best spring (N m)", 1.7e-2, lambda: spring(_median(sin("spring")), 1.7e-2)
    yield "sinusoid best speed (cm/s)", 11.0, lambda: scored(np.nanmax(sin("speed_cm_s")), 11.0)
    yield ("MNO overall-best spring (N m)", 9.2e-3,
           lambda: spring(mno("spring")[int(np.nanargmax(mno("speed_cm_s")))], 9.2e-3))
    yield "MNO best speed (cm/s)", 8.3, lambda: scored(np.nanmax(mno("speed_cm_s")), 8.3)
    yield (f"sinusoid beats MNO (runs' best speeds, one-sided Mann-Whitney, alpha {ALPHA})", "yes",
           lambda: beats(sin("speed_cm_s"), mno("speed_cm_s")))
    yield (f"co-evolved beats control only (runs vs the fixed-spring optimum, sign test, alpha {ALPHA})",
           "significantly", lambda: beats(sin("speed_cm_s"), s["control_only_cm_s"]))
    yield (f"co-evolved beats morphology only (runs vs the fixed-control optimum, sign test, alpha {ALPHA})",
           "significantly", lambda: beats(sin("speed_cm_s"), s["morphology_only_cm_s"]))


@judges("3.8")
def _j3_8(s):
    b = lambda k: s["best"][k]  # noqa: E731
    yield "best turner radius (cm)", 4.5, lambda: scored(b("turning_radius_cm"), 4.5)
    yield "best turner frequency (Hz)", 2.2, lambda: scored(b("frequency_hz"), 2.2)
    yield "best turner spring (N m)", 1.2e-2, lambda: scored(b("spring_n_m"), 1.2e-2)


@judges("3.9")
def _j3_9(s):
    yield "median best spring (N m)", 1.5e-2, lambda: scored(_median(s["per_run"]["spring"]), 1.5e-2)
    yield "turner radius (cm)", 7.0, lambda: scored(s["turner"]["turning_radius_cm"], 7.0)
    yield "turner speed (cm/s)", 1.0, lambda: scored(s["turner"]["speed_cm_s"], 1.0)
    yield "swimmer frequency (Hz)", 4.6, lambda: scored(s["swimmer"]["swim_frequency_hz"], 4.6)
    yield "swimmer spring (N m)", 1.7e-2, lambda: scored(s["swimmer"]["spring_n_m"], 1.7e-2)


TABLE_3_2 = dict(baseline=22.1, depth=33.5, length=38.9, flexibility=22.1, irregular=51.8)  # cm/s


def gain_verdict(ours, theirs, flat=0.05):
    """Speed-up over the baseline: reproduced within 25 % of theirs; partly if on the same
    side of 1 (or both within ``flat`` of 1); else not."""
    if not (math.isfinite(ours) and math.isfinite(theirs)):
        return NOT
    if abs(ours / theirs - 1) <= 0.25:
        return REPRODUCED
    side = lambda r: 0 if abs(r - 1) <= flat else np.sign(r - 1)  # noqa: E731
    return PARTLY if side(ours) == side(theirs) else NOT


@judges("3.10")
def _j3_10(s):
    t = lambda: {r["treatment"]: r for r in s["table"]}  # noqa: E731
    best = lambda n: float(t()[n]["best_speed_cm_s"])  # noqa: E731
    ran = [r["treatment"] for r in s.get("table", [])] or list(TABLE_3_2)  # a run may take fewer treatments
    for name in ran:
        theirs = TABLE_3_2[name]
        if name == "baseline":  # ~ the 7.1 base system the chapter-7 fish's C_D is fitted on
            yield (f"{name}: best speed (cm/s)", theirs,
                   lambda: (best("baseline"), CALIBRATED + ": C_D fitted on 7.1's ~22 cm/s, the same fish and fin"))
            continue
        yield f"{name}: best speed (cm/s)", theirs, lambda name=name, theirs=theirs: scored(best(name), theirs)
    for name in ran:
        theirs = TABLE_3_2[name]
        if name != "baseline":
            ratio = theirs / TABLE_3_2["baseline"]
            yield (f"{name} / baseline best speed", ratio,
                   lambda name=name, ratio=ratio: (best(name) / best("baseline"),
                                                   gain_verdict(best(name) / best("baseline"), ratio)))

    def irregular_beats():
        verdict, p = significantly_greater(t()["irregular"]["per_run_best_speed_cm_s"],
                                           t()["baseline"]["per_run_best_speed_cm_s"])
        return f"p = {p:.2g}", verdict

    def fastest():
        speeds = {n: best(n) for n in t()}
        top = max(speeds, key=lambda n: -np.inf if math.isnan(speeds[n]) else speeds[n])
        return top, holds(top == "irregular")

    yield f"irregular beats the baseline (runs' best speeds, Mann-Whitney, alpha {ALPHA})", "yes", irregular_beats
    yield "fastest treatment", "irregular", fastest


# ------------------------------------------------------------------------------ chapter 4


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

    yield "front speed min-max (cm/s)", "4.8-5.8", lambda: span("front_speed_cm_s", (4.8, 5.8))
    yield "front efficiency min-max (%)", "35-42", lambda: span("front_efficiency_pct", (35.0, 42.0))
    yield "trade-off: the front spans >= 10 % of both objectives", "17 % and 17 %", trade_off


@judges("4.2")
def _j4_2(s):
    def length_range():
        lo, hi = (float(x) for x in s["front_length_cm"])
        return f"{lo:.3g}-{hi:.3g}", range_verdict(lo, hi, 6.0, 12.0)

    sign = lambda k, positive: (float(s[k]), holds(float(s[k]) > 0 if positive else float(s[k]) < 0))  # noqa: E731
    sc = lambda k: float(s["scaled_median"][k])  # noqa: E731
    yield "front fin length min-max (cm)", "6-12", length_range
    yield "d speed / d length (cm/s per cm)", "> 0", lambda: sign("slope_speed_per_length", True)
    yield "d efficiency / d length (% per cm)", "< 0", lambda: sign("slope_efficiency_per_length", False)
    yield ("median length:height (eq. 4.1 keeps it >= 3)", 3.2,
           lambda: (float(s["median_ratio"]), compare(s["median_ratio"], 3.2, rtol=0.1, partly=1.4)))
    yield ("median scaled modulus (0 = most flexible)", "near 0",
           lambda: (sc("modulus"), at_most(sc("modulus"), 0.1, 0.25)))
    yield ("median scaled amplitude - frequency", "> 0",
           lambda: (sc("amplitude") - sc("frequency"), holds(sc("amplitude") > sc("frequency"))))
    yield ("median power / MAX_POWER", "about 1",
           lambda: (float(s["median_power_fraction"]), at_least(s["median_power_fraction"], 0.95, 0.8)))


@judges("4.3")
def _j4_3(s):
    def middle():
        b, n = float(s["best_position"]), int(s["front_size"])
        ok = n >= 3
        return b, REPRODUCED if ok and 1 / 3 <= b <= 2 / 3 else (PARTLY if ok and 0.2 <= b <= 0.8 else NOT)

    yield "front position of the lowest J/m (0-1; middle third)", "middle", middle
    yield ("front position of the highest J/m (0-1)", "fast tail (1)",
           lambda: (float(s["worst_position"]), holds(float(s["worst_position"]) >= 0.9)))


# ------------------------------------------------------------------------------ chapter 5


@judges("5.1")
def _j5_1(s):
    yield ("fastest Pareto speed (cm/s)", 8.6,
           lambda: scored(measured(s, "fastest_speed_cm_s", "fastest Pareto speed (cm/s)"), 8.6))
    yield ("lowest Pareto power (mW) = P_max x the PWR gene's lower bound", 24.0,
           lambda: (float(measured(s, "lowest_power_mw", "lowest Pareto power (mW)")), DEFINITION))
    yield ("final population feasible (fraction)", 1.0,
           lambda: scored(measured(s, "feasible_fraction", "final population feasible (fraction)"), 1.0, rtol=0.05))


@judges("5.2")
def _j5_2(s):
    c = lambda name, k: float(s["clusters"][name][k])  # noqa: E731

    def variance():
        control = ("frequency", "pwr")
        cross = [t for t in s["brown_forsythe"] if (t["a"] in control) != (t["b"] in control)]
        wins = [t for t in cross if t["significant"] and (t["var_a"] > t["var_b"]) == (t["a"] in control)]
        n, k = len(cross), len(wins)
        return f"{k}/{n}", REPRODUCED if n and k == n else (PARTLY if 2 * k > n else NOT)

    def speed_frequency():
        f = c("speed", "median_frequency")
        if f >= 0.98 * TABLE_5_1_FREQUENCY_MAX_HZ:
            return f, DEFINITION + ": the frequency gene's upper bound"
        return scored(f, 4.0)

    def frequency_separates():
        fs, fe = c("speed", "median_frequency"), c("energy", "median_frequency")
        return f"{fs:.3g} vs {fe:.3g}", holds(fs > 1.1 * fe)

    yield ("median length, Pareto (cm)", 3.4,
           lambda: scored(measured(s, "median_length_cm", "median length, Pareto (cm)"), 3.4, rtol=0.15))
    yield ("median height, Pareto (cm)", 1.0,
           lambda: scored(measured(s, "median_height_cm", "median height, Pareto (cm)"), 1.0, rtol=0.15))
    yield ("median spring, Pareto (uN m/rad)", 50.0,
           lambda: scored(measured(s, "median_spring_un_m", "median spring, Pareto (uN m/rad)"), 50.0, rtol=0.5))
    yield "control vs morphology variance: significant, control larger (pairs)", "6/6", variance
    yield ("energy cluster median PWR (the cluster is P < 60 mW, i.e. PWR < 0.25)", 0.2,
           lambda: (c("energy", "median_pwr"), DEFINITION))
    yield "speed cluster median PWR", 0.5, lambda: scored(c("speed", "median_pwr"), 0.5)
    yield "energy cluster median frequency (Hz)", 1.5, lambda: scored(c("energy", "median_frequency"), 1.5)
    yield "speed cluster median frequency (Hz)", 4.0, speed_frequency
    yield "frequency separates the clusters: speed median > 1.1 x energy median (Hz)", "4 vs 1.5", frequency_separates
    yield ("speed/energy cluster median speed ratio", 2.0,
           lambda: scored(c("speed", "median_speed_cm_s") / c("energy", "median_speed_cm_s"), 2.0))
    yield ("median pulse (activation) time, non-local (ms)", 64.0,
           lambda: scored(s["activation_ms"]["median"], 64.0, rtol=0.2))


TABLE_5_3 = dict(best_speed=8.6, best_energy=2.2, dominated=3.2, hand_chosen=2.7)  # cm/s, simulation column
#: The Table 5.2 design the chapter-5 body's C_D was fitted on (docs/chapter5.md).
CALIBRATION_5_3 = "best_speed"


@judges("5.3")
def _j5_3(s):
    base = lambda n: float(s["base_speed_cm_s"][n])  # noqa: E731
    for name, theirs in TABLE_5_3.items():
        q = f"{name.replace('_', ' ')} simulated speed (cm/s)"
        if name == CALIBRATION_5_3:
            yield q, theirs, lambda name=name: (base(name), CALIBRATED + ": C_D fitted on it")
        else:
            yield q, theirs, lambda name=name, theirs=theirs: scored(base(name), theirs)

    def ranking():
        rho = spearman([base(n) for n in TABLE_5_3], list(TABLE_5_3.values()))
        return rho, holds(rho > 0.7)

    def spread():
        sp = s["morphology_spread_cm_s"]
        r = float(sp["best_energy"]) / float(sp["best_speed"])
        return r, holds(r < 1)

    slows = lambda: (sum(map(bool, s["morphology_slows_best_speed"].values())),  # noqa: E731
                     holds(all(s["morphology_slows_best_speed"].values())))
    sweep = "best speed: {} speed of its control sweeps (cm/s)"
    yield "Table 5.3 ranking: Spearman rho with the dissertation's simulation (> 0.7)", 1.0, ranking
    yield (sweep.format("slowest"), 1.0,
           lambda: scored(measured(s, "control_sweep_min_cm_s", sweep.format("slowest")), 1.0, rtol=0.5))
    yield (sweep.format("fastest"), 9.0,
           lambda: scored(measured(s, "control_sweep_max_cm_s", sweep.format("fastest")), 9.0))
    for end, theirs in (("low", 20.0), ("high", 220.0)):
        q = f"best speed: PWR-sweep power range, {end} end (mW) = P_max x the PWR gene's bound"
        old = f"best speed: PWR-sweep power range, {end} end (mW)"
        yield q, theirs, lambda end=end, old=old: (float(measured(s, f"pwr_sweep_{end}_mw", old)), DEFINITION)
    yield ("PWR > 0.5 buys little speed: slope above / below 0.5 (< 1/3)", 0.0,
           lambda: (float(s["pwr_slope_ratio"]), holds(float(s["pwr_slope_ratio"]) < 1 / 3)))
    yield "best speed: every morphology change slows it (sweeps of L, H, spring)", 3, slows
    yield "morphology matters less for best energy: speed spread ratio energy/speed (< 1)", "< 1", spread


# ------------------------------------------------------------------------------ chapter 6


def tracks(mae_cm_s) -> bool:
    """A controller tracks while its MAE <= TRACKING_LEVEL_CM_S."""
    return math.isfinite(float(mae_cm_s)) and float(mae_cm_s) <= TRACKING_LEVEL_CM_S


LEVEL = f"MAE <= {TRACKING_LEVEL_CM_S:.2g} cm/s"


@judges("6.1")
def _j6_1(s):
    yield (f"typical MFAC MAE on the default fin (cm/s; poor = not {LEVEL})", "poor tracking (Fig. 6.5)",
           lambda: (float(s["mae_cm_s"]), holds(not tracks(s["mae_cm_s"]))))
    yield "tuned PID MAE, same fin and reference (cm/s)", "-", lambda: (float(s["pid_mae_cm_s"]), INFO)


def _best(s):
    return int(np.nanargmin(np.asarray(s["fitness_cm_s"], float)))


@judges("6.2")
def _j6_2(s):
    h = lambda: np.asarray(s["mae_halves_cm_s"], float)  # noqa: E731

    def own():
        first = h()[_best(s), 0]
        return first, holds(tracks(first))

    def repetition():
        first, second = h()[_best(s)]
        if tracks(first) and not tracks(second):
            return second, REPRODUCED
        _, p = mann_whitney_u(h()[:, 1], h()[:, 0], "greater")
        return second, (f"{PARTLY}: significantly worse over the runs (p = {p:.2g}) but still tracking"
                        if p < ALPHA else NOT)

    def replicates():
        lost = [not tracks(b) for a, b in h()]
        return f"{sum(lost)}/{len(lost)}", holds(2 * sum(lost) > len(lost))

    def fins():
        worst = float(np.nanmax(np.asarray(s["table_6_2_mae_cm_s"], float)))
        return worst, holds(not tracks(worst))

    yield f"best single-evaluation MAE on its own 60 s (cm/s; good = {LEVEL})", "good (Fig. 6.6)", own
    yield f"same controller, repeated reference, second half (cm/s; fails = not {LEVEL})", "poorer from 80 s", repetition
    yield "runs whose best loses tracking on the repetition", "all replicates", replicates
    yield ("best single-evaluation MAE, worst of the 9 Table 6.2 fins (cm/s)", "does not adapt to other fins",
           fins)


@judges("6.3")
def _j6_3(s):
    mae = lambda n: float(s["test_mae_cm_s"][n][_best(s)])  # noqa: E731

    def contrast():
        nine = {n: v[_best(s)] for n, v in s["test_mae_cm_s"].items() if n != "default fin"}
        single = s["single_test_mae_cm_s"]
        a = sum(map(tracks, nine.values()))
        b = sum(tracks(single[n]) for n in nine)
        return f"{a} vs {b} of {len(nine)}", holds(a > b)

    yield f"best 9-evaluation MAE, default fin (cm/s; tracks = {LEVEL})", "tracks", \
        lambda: (mae("default fin"), holds(tracks(mae("default fin"))))
    battery = ("length 80 %", "length 120 %", "flexibility 150 %", "length 80 %, flexibility 120 %",
               "length 120 %, flexibility 80 %", "repeated reference, second half", "alternating reference")
    for name in [n for n in s.get("test_mae_cm_s", {}) if n != "default fin"] or battery:
        yield f"MAE on {name} (cm/s)", "adapts (tracks)", lambda name=name: (mae(name), holds(tracks(mae(name))))
    yield ("novel cases tracked: 9-evaluation vs single-evaluation (6.2) best", "9-evaluation adapts, single overfits",
           contrast)


@judges("6.4")
def _j6_4(s):
    def rng(k, ref):
        lo, hi = (float(x) for x in s[k])
        return f"{lo:g}-{hi:g}", range_verdict(lo, hi, *ref, slack=15.0)

    yield "length adaptation range (% of default)", "60-137", lambda: rng("length_range_pct", (60, 137))
    yield "flexibility adaptation range (% of default)", "90-160", lambda: rng("flexibility_range_pct", (90, 160))


@judges("6.5")
def _j6_5(s):
    def per_case():
        wide, nine = s["wide_test_mae_cm_s"], s["nine_test_mae_cm_s"]
        return {n: mann_whitney_u(wide[n], nine[n], "greater")[1] for n in wide}

    def case(name):
        p = per_case()[name]
        return f"p = {p:.2g}", holds(p < ALPHA)

    def overall():
        ps = per_case()
        k = sum(p < ALPHA for p in ps.values())
        return f"{k}/{len(ps)}", REPRODUCED if k == len(ps) else (PARTLY if 2 * k >= len(ps) else NOT)

    names = s.get("test_names") or []
    for name in names:
        yield (f"{name}: wide-set runs' MAE > 6.3 runs' (Mann-Whitney, alpha {ALPHA})", "worse than 6.3",
               lambda name=name: case(name))
    yield "test cases where the wide-set runs are significantly worse", "all", overall


@judges("6.6")
def _j6_6(s):
    # the first segment count of the table is the one the verdicts use (e6_6: ``segments``)
    by = lambda: {float(r["flexibility_pct"]): r for r in s["table"]  # noqa: E731
                  if int(r["segments"]) == int(s["table"][0]["segments"])}
    sw = lambda: by()[200.0]["switch_frequencies_hz"]  # noqa: E731

    def first():
        r = by()[200.0]
        if r["kind"] != "switching" or not r["switch_frequencies_hz"]:
            return float("nan"), NOT
        f = float(r["switch_frequencies_hz"][0])
        return f, REPRODUCED if abs(f - 1.5) <= 0.5 else PARTLY

    def back():
        if len(sw()) < 2:
            return "never", NOT
        f = float(sw()[1])
        return f, REPRODUCED if abs(f - 3.5) <= 0.5 else PARTLY

    def earlier():
        b = by()
        firsts = [(b[k]["switch_frequencies_hz"] or [np.inf])[0] for k in sorted(b)]
        return str(all(a >= c for a, c in zip(firsts, firsts[1:]))), holds(all(a >= c for a, c in zip(firsts, firsts[1:])))

    yield ("default fin's top speed at 20 degrees (cm/s)", 15.0,
           lambda: (float(by()[100.0]["peak_speed_cm_s"]), CALIBRATED + ": the MFAC fish's C_D fitted on it"))
    yield "200 % fin: first direct->reverse switch (Hz)", 1.5, first
    yield "200 % fin: back to direct-acting (Hz)", 3.5, back
    def loop_model():
        n = int(s["table"][0]["segments"])
        other = [r for r in s["table"] if int(r["segments"]) != n and r["kind"] != "direct"]
        return ", ".join(f"{float(r['flexibility_pct']):g} %" for r in other) or "none", INFO

    yield "more flexible fins turn reverse-acting at lower frequency", "True (Fig. 6.14)", earlier
    yield "closed-loop (3-segment) model: fins that are not direct-acting", "-", loop_model


@judges("6.7")
def _j6_7(s):
    after = lambda i: float(s["table"][i]["mae_after_cm_s"])  # noqa: E731
    yield (f"9-evaluation MFAC MAE after damage (cm/s; {LEVEL})", "regains tracking",
           lambda: (after(0), holds(tracks(after(0)))))
    yield ("same network, learning off from the damage on (cm/s)", "non-adaptive loses tracking",
           lambda: (after(1), holds(not tracks(after(1)))))
    yield ("single-evaluation MFAC after damage (cm/s)", "loses tracking (does not adapt)",
           lambda: (after(2), holds(not tracks(after(2)))))
    yield "typical MFAC after damage (cm/s)", "-", lambda: (after(3), INFO)
    yield "tuned PID after damage (cm/s)", "-", lambda: (after(4), INFO)


# ------------------------------------------------------------------------------ chapter 7

#: Table 7.2 limits (cm, cm, GPa) and Table 7.4 MAE (%): (boundary, volume).
TABLE_7_2_LIMITS = {"length": (6.0, 8.4), "depth": (1.0, 2.7), "modulus": (2.5, 3.0)}
TABLE_7_4 = {"base": (2.76, 2.60), "length_min": (9.30, 7.63), "length_max": (2.74, 2.73),
             "depth_min": (6.23, 4.87), "depth_max": (3.12, 2.92), "modulus_min": (2.98, 2.93),
             "rand_boundary": (4.70, 4.54), "rand_volume": (3.19, 3.14)}
#: 7.3 "much larger" feasible region: at least this many times the feasible fins inside the
#: one-at-a-time box. 7.4 "same boundaries": balanced accuracy on the sweep grid (good, fair).
MUCH_LARGER = 2.0
SAME_BOUNDARIES = (0.9, 0.75)
#: 7.2 limits: reproduced within 10 %, partly within a factor 1.3 (a limit is a position on an
#: axis whose feasible span is itself only ~2x wide). 7.6 "quickly adapts and re-establishes tracking": MAE after the damage <= this x before.
RECOVERY_FACTOR = 1.5


@judges("7.1")
def _j7_1(s):
    d = lambda k: float(s["median_design"][k])  # noqa: E731

    def within_10():
        m = np.asarray(s["mean_best_per_generation_cm_s"], float)
        r = 100 * m[min(10, len(m)) - 1] / m[-1]
        return r, holds(r >= 95.0)

    yield "best speed (cm/s), mean of runs", 22.0, lambda: (_median(s["best_speed_cm_s"]), CALIBRATED + ": C_D fitted to it")
    yield "converged within 10 generations (mean best at 10 / final, %)", ">= 95", within_10
    yield "evolved fin length (cm), median", 8.0, lambda: scored(d("length_cm"), 8.0, rtol=0.15)
    yield "evolved fin depth (cm), median", 2.6, lambda: scored(d("depth_cm"), 2.6, rtol=0.15)
    yield "evolved modulus (GPa), median: at the 3.0 GPa fabrication limit", 3.0, \
        lambda: scored(d("modulus_gpa"), 3.0, rtol=0.05)


@judges("7.2")
def _j7_2(s):
    lim = lambda n, i: float(s["limits"][n][i])  # noqa: E731
    unit = {"length": "cm", "depth": "cm", "modulus": "GPa"}
    for n in ("length", "depth", "modulus"):
        yield f"{n} lower limit ({unit[n]})", TABLE_7_2_LIMITS[n][0], \
            (lambda n=n: scored(lim(n, 0), TABLE_7_2_LIMITS[n][0], rtol=0.1, partly=1.3))
        if n == "modulus":
            yield "modulus upper limit (GPa)", 3.0, lambda: (lim("modulus", 1), DEFINITION + ": the range's upper bound")
        else:
            yield f"{n} upper limit ({unit[n]})", TABLE_7_2_LIMITS[n][1], \
                (lambda n=n: scored(lim(n, 1), TABLE_7_2_LIMITS[n][1], rtol=0.1, partly=1.3))
    yield "best boundary controller: mean MAE over its scenarios (% of 20 cm/s)", "-", \
        lambda: (float(np.nanmin(s["best_cost_pct"])), INFO)


@judges("7.3")
def _j7_3(s):
    def larger():
        r = float(s["feasible"]) / max(1, int(s["feasible_in_box"]))
        return r, holds(r >= MUCH_LARGER)

    yield f"feasible fins in the sweep / inside the one-at-a-time box (much larger: >= {MUCH_LARGER:g})", \
        "much larger", larger
    yield "fin 6.4 x 2.1 cm, 2.1 GPa (outside the box) is feasible", "feasible", \
        lambda: (bool(s["damaged_fin_feasible"]), holds(s["damaged_fin_feasible"]))
    yield "fins simulated in the sweep (x 3 frequencies)", 62068, lambda: (int(s["simulated_fins"]), INFO)
    yield "sweep wall time (s)", "-", lambda: (float(s["sweep_wall_s"]), INFO)


@judges("7.4")
def _j7_4(s):
    def same():
        b = float(s["agreement_with_sweep"]["balanced_accuracy"])
        return b, at_least(b, *SAME_BOUNDARIES)

    yield "same boundaries as the sweep: balanced accuracy of the mode on the 7.3 grid", "same", same
    yield "tested scenarios", 10000, lambda: (int(s["n_tested"]), INFO)


@judges("7.5")
def _j7_5(s):
    rows = s["mae_pct"]

    def one(name):
        b, v = rows[name]["boundary"], rows[name]["volume"]
        _, p_b = mann_whitney_u(b, v, "less")  # boundary MAE lower: volume worse
        _, p_v = mann_whitney_u(v, b, "less")
        value = f"{_median(b):.2f} / {_median(v):.2f} (p boundary better {p_b:.2g}, volume better {p_v:.2g})"
        return value, holds(not p_b < ALPHA)

    for name in rows:
        theirs = TABLE_7_4.get(name)
        yield (f"{name}: MAE % boundary / volume, median of runs (volume not significantly worse)",
               "-" if theirs is None else f"{theirs[0]:.2f} / {theirs[1]:.2f}", lambda name=name: one(name))

    def everywhere():
        worse = [n for n in rows if mann_whitney_u(rows[n]["boundary"], rows[n]["volume"], "less")[1] < ALPHA]
        return ", ".join(worse) or "every row", holds(not worse)

    yield "volume equal or better in every case", "every row", everywhere


@judges("7.6")
def _j7_6(s):
    def recovers():
        before, after = (float(x) for x in s["mae_cm_s"]["adaptive"])
        return after / before, holds(after <= RECOVERY_FACTOR * before)

    yield f"adaptive: MAE after / before the damage (recovers: <= {RECOVERY_FACTOR:g})", "quick recovery", recovers
    yield "learning stopped at the damage: MAE after (cm/s)", "-", lambda: (float(s["mae_cm_s"]["frozen"][1]), INFO)


#: 7.7 (section 7.4.4): median score of each treatment, % of the perfect score (the score:
#: fishjax/experiments/chapter7/e7_7.py), and the tolerance: reproduced within 15 % (relative) of the
#: text's round numbers ("approximately"), partly within a factor 1.5.
EEA_PCT = {"known": 100.0, "unknown": 70.0, "inference": 90.0}
EEA_RTOL, EEA_PARTLY = 0.15, 1.5


@judges("7.7")
def _j7_7(s):
    sc = lambda t: s["score_pct"][t]  # noqa: E731

    def beats(a, b):
        _, p = mann_whitney_u(sc(a), sc(b), "greater")
        return f"{_median(sc(a)):.1f} vs {_median(sc(b)):.1f} % (p {p:.2g})", holds(p < ALPHA)

    yield f"known beats unknown positions: one-sided Mann-Whitney over runs (alpha {ALPHA:g})", \
        "100 % vs ~70 %", lambda: beats("known", "unknown")
    yield f"inference beats unknown positions: one-sided Mann-Whitney over runs (alpha {ALPHA:g})", \
        "~90 % vs ~70 %", lambda: beats("inference", "unknown")
    for t, ref in EEA_PCT.items():
        yield (f"{t} positions: median score (% of perfect; within {100 * EEA_RTOL:g} %)", ref,
               lambda t=t, ref=ref: scored(_median(sc(t)), ref, rtol=EEA_RTOL, partly=EEA_PARTLY))
    yield "intact robot's error on the test battery (the 0 % reference)", "-", lambda: (float(s["intact_error"]), INFO)


# ------------------------------------------------------------------------------ chapter 8

#: 8.1 (section 8.4): "in either case, the system will be able to continue operation despite
#: significant damage". Judged per damage case of fishjax/experiments/chapter8/e8_1.py: without damage
#: no departure is detected; with it, the departure is detected after the damage and the
#: recovered controller tracks better than the mode's controller kept (one-sided Mann-Whitney
#: over the runs). Whether the 7.6 damage (which the adaptive controller rides out) is
#: detected is shown, not scored.
QUIET_CASE, RIDDEN_CASE = "none", "7.6 damage"


@judges("8.1")
def _j8_1(s):
    t_sw = float(s["switch_time"])
    for case, c in s["cases"].items():
        det = c["detected_at"]
        if case in (QUIET_CASE, RIDDEN_CASE):
            quiet = all(d is None for d in det)
            yield (f"{case}: no departure detected" + (" (no damage)" if case == QUIET_CASE else
                                                       " (the adaptive controller rides it out, 7.6)"), "-",
                   lambda det=det, quiet=quiet, case=case: ("none" if quiet else f"at {det[0]:g} s",
                                                            holds(quiet) if case == QUIET_CASE else INFO))
            continue
        yield (f"{case}: departure detected after the damage at {t_sw:g} s (s)", "-",
               lambda det=det: (_median([d for d in det if d is not None]) if any(d is not None for d in det)
                                else "not detected", holds(all(d is not None and d >= t_sw for d in det))))
        if "mae_cm_s" not in c:  # never detected: the loop did not run
            continue

        def better(c=c):
            m = c["mae_cm_s"]
            _, p = mann_whitney_u(m["no_recovery"], m["recovery"], "greater")
            return (f"{_median(m['recovery']):.2f} vs {_median(m['no_recovery']):.2f} cm/s (p {p:.2g})",
                    holds(p < ALPHA))

        yield (f"{case}: recovery tracks better than no recovery: one-sided Mann-Whitney over runs "
               f"(alpha {ALPHA:g})", "continues operation despite damage", better)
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
