"""Judges of chapter 6 (6.1-6.7): MFAC tracking, overfitting, adaptation, damage."""
from __future__ import annotations

import numpy as np

from .rules import (
    ALPHA,
    CALIBRATED,
    EFFECT_MIN,
    FAILS_BETTER,
    FAILS_RANGE,
    INFO,
    LEVEL,
    NOT,
    REPRODUCED,
    TRACKING_LEVEL_CM_S,
    Claim,
    compared,
    comparison,
    count_margin,
    fails_outside,
    holds,
    judges,
    kind,
    past,
    range_margin,
    range_verdict,
    same_fact,
    scored,
    share,
    share_margin,
    tracks,
)

FAILS_TRACKS, FAILS_LOSES = f"an MAE above {TRACKING_LEVEL_CM_S:.2g} cm/s", f"an MAE at or below {TRACKING_LEVEL_CM_S:.2g} cm/s"


def tracking(mae) -> tuple[str, str]:
    """(verdict, margin) of "tracks" (:func:`tracks`: MAE <= the level); margin in cm/s."""
    return holds(tracks(mae)), past(mae, TRACKING_LEVEL_CM_S, "cm/s", below=True)[1]


def losing(mae) -> tuple[str, str]:
    """(verdict, margin) of "loses tracking" (MAE above the level); margin in cm/s."""
    return holds(not tracks(mae)), past(mae, TRACKING_LEVEL_CM_S, "cm/s", strict=True)[1]


@judges("6.1")
def _j6_1(s):
    yield Claim(f"typical MFAC MAE on the default fin (cm/s; poor = not {LEVEL})", "poor tracking (Fig. 6.5)",
                lambda: (float(s["mae_cm_s"]), *losing(s["mae_cm_s"])), FAILS_LOSES)
    yield "tuned PID MAE, same fin and reference (cm/s)", "-", lambda: (float(s["pid_mae_cm_s"]), INFO)


def _best(s):
    return int(np.nanargmin(np.asarray(s["fitness_cm_s"], float)))


@judges("6.2")
def _j6_2(s):
    h = lambda: np.asarray(s["mae_halves_cm_s"], float)

    def own():
        first = h()[_best(s), 0]
        return first, *tracking(first)

    def repetition():  # a level claim: the tracking level decides; the paired test is shown
        first, second = h()[_best(s)]
        _, p, e = comparison(h()[:, 1], h()[:, 0], paired=True)
        text = f"{second:.3g} (runs' second / first half: paired sign test p = {p:.2g}, {100 * e:+.1f} %)"
        return text, *losing(second)

    def replicates():
        lost = [not tracks(b) for a, b in h()]
        return f"{sum(lost)}/{len(lost)}", share(sum(lost), len(lost)), share_margin(sum(lost), len(lost))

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

    q_contrast = "novel cases tracked: 9-evaluation vs single-evaluation (6.2) best"

    def contrast():
        nine = {n: v[_best(s)] for n, v in s["test_mae_cm_s"].items() if n != "default fin"}
        single = s["single_test_mae_cm_s"]
        a = sum(map(tracks, nine.values()))
        b = sum(tracks(single[n]) for n in nine)
        return f"{a} vs {b} of {len(nine)}", holds(a > b), count_margin(a - b if a > b else a - b - 1)

    def case(name):
        # "adapts" to a novel case: tracking it is evidence of adaptation only where the
        # single-evaluation controller, which does not adapt, loses it; a case both track is a
        # term of the contrast's count, shown, not counted
        if tracks(s["single_test_mae_cm_s"][name]):
            return mae(name), same_fact(q_contrast, "the single-evaluation controller tracks it too: no contrast")
        return mae(name), *tracking(mae(name))

    yield Claim(f"best 9-evaluation MAE, default fin (cm/s; tracks = {LEVEL})", "tracks",
                lambda: (mae("default fin"), *tracking(mae("default fin"))), FAILS_TRACKS)
    battery = ("length 80 %", "length 120 %", "flexibility 150 %", "length 80 %, flexibility 120 %",
               "length 120 %, flexibility 80 %", "repeated reference, second half", "alternating reference")
    for name in [n for n in s.get("test_mae_cm_s", {}) if n != "default fin"] or battery:
        yield Claim(f"MAE on {name} (cm/s)", "adapts (tracks)", lambda name=name: case(name), FAILS_TRACKS)
    yield Claim(q_contrast, "9-evaluation adapts, single overfits", contrast,
                "the single-evaluation controller tracking as many novel cases")


@judges("6.4")
def _j6_4(s):
    def rng(k, ref):
        lo, hi = (float(x) for x in s[k])
        return f"{lo:g}-{hi:g}", range_verdict(lo, hi, *ref, slack=15.0), range_margin(lo, hi, *ref, slack=15.0)

    yield Claim("length adaptation range (% of default)", "60-137", lambda: rng("length_range_pct", (60, 137)),
                FAILS_RANGE)
    yield Claim("flexibility adaptation range (% of default)", "90-160",
                lambda: rng("flexibility_range_pct", (90, 160)), FAILS_RANGE)


@judges("6.5")
def _j6_5(s):
    wide, nine = lambda: s["wide_test_mae_cm_s"], lambda: s["nine_test_mae_cm_s"]

    def overall():
        k = sum(kind(comparison(wide()[n], nine()[n])[0]) == REPRODUCED for n in wide())
        return f"{k}/{len(wide())}", share(k, len(wide())), share_margin(k, len(wide()))

    for name in s.get("test_names") or []:
        yield Claim(f"{name}: wide-set runs' MAE > 6.3 runs' (Mann-Whitney, alpha {ALPHA}, effect "
                    f">= {100 * EFFECT_MIN:g} %)", "worse than 6.3",
                    lambda name=name: compared(wide()[name], nine()[name]), FAILS_BETTER)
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
            return "never", NOT, "no switch"
        return scored(r["switch_frequencies_hz"][0], 1.5)

    def back():
        return ("never", NOT, "no switch back") if len(sw()) < 2 else scored(sw()[1], 3.5)

    def earlier():
        b = by()
        firsts = [(b[k]["switch_frequencies_hz"] or [np.inf])[0] for k in sorted(b)]
        ok = all(a >= c for a, c in zip(firsts, firsts[1:]))
        # the margin: the smallest step down from a stiffer fin's first switch to the next more flexible one's
        steps = [a - c for a, c in zip(firsts, firsts[1:]) if np.isfinite(a) and np.isfinite(c)]
        return str(ok), holds(ok), past(min(steps), 0.0, "Hz")[1] if steps else ""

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
                lambda: (after(0), *tracking(after(0))), FAILS_TRACKS)
    yield Claim("same network, learning off from the damage on (cm/s)", "non-adaptive loses tracking",
                lambda: (after(1), *losing(after(1))), FAILS_LOSES)
    yield Claim("single-evaluation MFAC after damage (cm/s)", "loses tracking (does not adapt)",
                lambda: (after(2), *losing(after(2))), FAILS_LOSES)
    yield "typical MFAC after damage (cm/s)", "-", lambda: (after(3), INFO)
    yield "tuned PID after damage (cm/s)", "-", lambda: (after(4), INFO)
