"""Statistics of the verdicts: Mann-Whitney U (exact and asymptotic), the exact sign test,
Spearman's rho, effect sizes. Pure NumPy (tested against scipy).
"""
from __future__ import annotations

import math

import numpy as np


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


def one_value(y):
    """The fixed value of ``y`` if it is one (a grid optimum, or a deterministic arm that gave
    the same number in every run), else None."""
    y = np.asarray(y, float).ravel()
    y = y[np.isfinite(y)]
    return float(y[0]) if len(y) and np.all(y == y[0]) else None


def p_greater(x, y, paired=False) -> float:
    """One-sided p that the runs ``x`` exceed ``y``: the paired sign test of ``x - y`` when
    ``paired`` (two measurements of the same runs); the exact sign test when either side is
    one value (:func:`one_value`: a grid optimum, a deterministic arm); else the
    Mann-Whitney U test."""
    if paired:
        d = np.asarray(x, float).ravel() - np.asarray(y, float).ravel()
        return sign_test(d, 0.0, "greater")
    if (one := one_value(y)) is not None:
        return sign_test(x, one, "greater")
    if (one := one_value(x)) is not None:
        return sign_test(y, one, "less")
    return mann_whitney_u(x, y, "greater")[1]


def effect(x, y) -> float:
    """Relative difference of the medians, (median x - median y) / |median y|."""
    mx, my = median_of(x), median_of(y)
    return (mx - my) / abs(my) if my != 0 else (math.inf if mx > my else -math.inf if mx < my else 0.0)


def spearman(x, y) -> float:
    """Spearman rank correlation of two equal-length samples (average ranks for ties)."""
    rx, ry = _ranks(x), _ranks(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = math.sqrt(float((rx ** 2).sum() * (ry ** 2).sum()))
    return float((rx * ry).sum() / den) if den > 0 else float("nan")


def median_of(x):
    return float(np.nanmedian(np.asarray(x, float)))
