"""Judges of chapter 7 (7.1-7.7): the base fin, modes, Table 7.4, damage, the EEA."""
from __future__ import annotations

import numpy as np

from .rules import (
    ALPHA,
    BOUND_TOL,
    CALIBRATED,
    DEFINITION,
    EFFECT_MIN,
    FAILS_BETTER,
    INFO,
    NOT,
    PARTLY,
    REPRODUCED,
    Claim,
    bound_margin,
    comparison,
    comparison_margin,
    holds,
    judges,
    on_bound,
    past,
    same_fact,
    share,
    share_margin,
    value,
)
from .stats import median_of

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
        return r, *past(r, 95.0, "% pts")

    def at_limit():  # which end of its range the optimum takes: the bound rule, scored (as 3.4's length)
        e, (lo, hi) = d("modulus_gpa"), MODULUS_7_GPA
        return e, holds(on_bound(e, lo, hi) and e > (lo + hi) / 2), bound_margin(e, lo, hi, "upper", "GPa")

    yield value("best speed (cm/s), mean of runs", 22.0, lambda: median_of(s["best_speed_cm_s"]),
                construction=CALIBRATED + ": C_D fitted to it")
    yield Claim("converged within 10 generations (mean best at 10 / final, %)", ">= 95", within_10,
                "the mean best at generation 10 below 95 % of the final")
    yield value("evolved fin length (cm), median", 8.0, lambda: d("length_cm"), rtol=0.15, bound=LENGTH_7_CM)
    yield value("evolved fin depth (cm), median", 2.6, lambda: d("depth_cm"), rtol=0.15, bound=DEPTH_7_CM)
    # section 7.1: the evolved modulus converged on the maximum "dictated by our fabrication
    # process", the 3.0 GPa end of the gene: on the bound (BOUND_TOL) or not
    span = MODULUS_7_GPA[1] - MODULUS_7_GPA[0]
    yield Claim("evolved modulus (GPa), median: on the 3.0 GPa fabrication limit (the gene's upper bound)", 3.0,
                at_limit, f"a median more than {100 * BOUND_TOL:g} % of the gene's range ({BOUND_TOL * span:.2g} GPa) "
                          "below the 3.0 GPa bound")


#: 7.2's limits are points of a grid (1 mm, 1 mm, 0.5 MPa steps: the summary's config, in SI):
#: each is compared within half its step (:func:`compare`'s ``slack``), the grid's resolution.
LIMIT_UNITS = {"length": ("cm", 100.0), "depth": ("cm", 100.0), "modulus": ("GPa", 1e-9)}


@judges("7.2")
def _j7_2(s):
    lim = lambda n, i: float(s["limits"][n][i])
    half = {n: 0.5 * float(s.get("config", {}).get(f"{n}_step", 0.0)) * per for n, (_, per) in LIMIT_UNITS.items()}
    for n, (unit, _) in LIMIT_UNITS.items():
        yield value(f"{n} lower limit ({unit})", TABLE_7_2_LIMITS[n][0], lambda n=n: lim(n, 0), rtol=0.1, slack=half[n])
        if n == "modulus":
            yield "modulus upper limit (GPa)", 3.0, lambda: (lim("modulus", 1), DEFINITION + ": the range's upper bound")
        else:
            yield value(f"{n} upper limit ({unit})", TABLE_7_2_LIMITS[n][1], lambda n=n: lim(n, 1), rtol=0.1,
                        slack=half[n])
    yield "best boundary controller: mean MAE over its scenarios (% of 20 cm/s)", "-", \
        lambda: (float(np.nanmin(s["best_cost_pct"])), INFO)


@judges("7.3")
def _j7_3(s):
    def larger():
        r = float(s["feasible"]) / max(1, int(s["feasible_in_box"]))
        return r, *past(r, MUCH_LARGER)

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
        text = f"{median_of(b):.2f} / {median_of(v):.2f} (boundary better: p {p:.2g}, {100 * e:+.1f} %)"
        # the margin of the reversed comparison: not significant: p against alpha; significant:
        # the boundary's effect under (partly, +) or over (not, -) EFFECT_MIN
        margin = (f"p {p:.2g}, fails below {ALPHA:g}" if not p < ALPHA else
                  f"effect {100 * (EFFECT_MIN - e) + 0.0:+.3g} % pts")
        return text, {REPRODUCED: NOT, NOT: REPRODUCED}.get(verdict, PARTLY + ": significantly but slightly worse"), margin

    for name in rows:
        theirs = TABLE_7_4.get(name)
        yield Claim(f"{name}: MAE % boundary / volume, median of runs (volume not worse)",
                    "-" if theirs is None else f"{theirs[0]:.2f} / {theirs[1]:.2f}", lambda name=name: one(name),
                    FAILS_VOLUME)

    def everywhere():
        bad = [n for n in rows if worse(n)[0] == REPRODUCED]
        return ", ".join(bad) or "every row", share(len(rows) - len(bad), len(rows)), \
            share_margin(len(rows) - len(bad), len(rows))

    yield Claim("volume equal or better in every case", "every row", everywhere,
                "half or more of the rows with the boundary controllers significantly and practically better")


@judges("7.6")
def _j7_6(s):
    def recovers():
        before, after = (float(x) for x in s["mae_cm_s"]["adaptive"])
        return after / before, holds(after <= RECOVERY_FACTOR * before), past(after / before, RECOVERY_FACTOR, below=True)[1]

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
        return f"{median_of(err(a)):.3g} vs {median_of(err(b)):.3g} (p {p:.2g})", verdict, comparison_margin(p, e)

    ratio = lambda a, b: median_of(err(a)) / median_of(err(b))
    q_known = f"known / unknown held-out error, medians of runs (~100 vs ~70 %: 0; <= {EEA_KNOWN_RATIO:g})"
    # "~100 % vs ~70 %" is one fact, the known positions' error near 0 beside the unknown's: the
    # ratio row tests it (<= 0.1); "lower" follows from it and is shown, not counted
    yield Claim(f"known beats unknown positions: held-out error lower (one-sided Mann-Whitney over runs, alpha "
                f"{ALPHA:g})", "100 % vs ~70 %",
                lambda: (beats("known", "unknown")[0], same_fact(q_known, "the ratio row's claim contains it")),
                FAILS_BETTER)
    yield Claim(f"inference beats unknown positions: held-out error lower (one-sided Mann-Whitney over runs, alpha "
                f"{ALPHA:g})", "~90 % vs ~70 %", lambda: beats("inference", "unknown"), FAILS_BETTER)
    yield Claim(q_known, 0.0,
                lambda: (ratio("known", "unknown"), *past(ratio("known", "unknown"), EEA_KNOWN_RATIO, below=True)),
                f"a ratio above {EEA_KNOWN_RATIO:g}")
    yield value("inference / unknown held-out error, medians of runs (~90 vs ~70 %: 1/3)", EEA_INFERENCE_RATIO,
                lambda: ratio("inference", "unknown"))
    for t, ref in EEA_PCT.items():
        yield (f"{t} positions: median score (% of perfect; zero point = the intact robot, shown)", ref,
               lambda t=t: (median_of(s["score_pct"][t]), INFO))
    yield "intact robot's error on the test battery (the 0 % reference)", "-", lambda: (float(s["intact_error"]), INFO)
