"""Judges of chapter 3 (3.1-3.10): the servo prototype's speed, gene and gait optima, irregular
fins.
"""
from __future__ import annotations

import math

import numpy as np

from ..readings import PRIMARY
from .rules import (
    ALPHA,
    CALIBRATED,
    DEFINITION,
    EFFECT_MIN,
    FAILS_BETTER,
    Claim,
    bound_margin,
    compared,
    fails_outside,
    holds,
    judges,
    on_bound,
    past,
    same_fact,
    scored,
    value,
)
from .stats import median_of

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
SERVO_STROKE_DEG, SERVO_RATE_RAD_S = 55.0, PRIMARY["servo_rate_limit"]  # the chapter-3 servo (rad/s)

#: Table 3.1's speed that the prototype's C_D was fitted on (docs/model.md); the others are held out.
CALIBRATION_3_1_HZ = 0.9
FIT_3_1 = CALIBRATED + ": at the 0.9 Hz, 30 degree gait the servo fish's C_D was fitted on (Table 3.1)"


@judges("3.1")
def _j3_1(s):
    def interior():
        e, cfg = float(s["peak_modulus_gpa"]), s["config"]
        first = float(cfg["e_max_gpa"]) / int(cfg["points"])
        # the nearer end of the sweep: the distance from it is the margin
        return e, *past(min(e - first * 1.001, float(cfg["e_max_gpa"]) * 0.999 - e), 0.0, "GPa", strict=True)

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
    longest = lambda: at_bound() and m("length_cm") > sum(LENGTH_3_4_CM) / 2  # the upper bound, not the lower

    yield value("median best E (GPa)", 7.55, lambda: m("modulus_gpa"), bound=(0.0, E_MAX_3_4_GPA))
    yield value("median best length (cm)", 14.0, lambda: m("length_cm"), bound=LENGTH_3_4_CM)
    # height = fixed area / length, stiffness = f(E, length, height): with the length on its
    # bound they repeat the length row and the E row
    yield Claim("median best height (cm) = fixed area / length", 1.43,
                lambda: ((m("height_cm"), twice(": fixed area / the length on its bound")) if at_bound()
                         else scored(m("height_cm"), 1.43)), fails_if=fails_outside(1.43))
    yield Claim("median best stiffness (N m)", 1.73e-3,
                lambda: ((m("stiffness_n_m"), twice(": the E row again (length and height on their bounds)"))
                         if at_bound() else scored(m("stiffness_n_m"), 1.73e-3)), fails_if=fails_outside(1.73e-3))
    yield value("median best speed (cm/s)", 2.2, lambda: m("speed_cm_s"))
    yield Claim("longest fin wins: the GA's fins reach the 14 cm length bound (median best L, cm)", 14.0,
                lambda: (m("length_cm"), holds(longest()), bound_margin(m("length_cm"), *LENGTH_3_4_CM, "upper", "cm")),
                "the median best length off the 14 cm bound")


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
        steps = [b - a for a, b in zip(v, v[1:])]
        rise = min(steps) if steps and not any(map(math.isnan, steps)) else float("nan")  # the smallest: the margin
        return " < ".join(f"{x:.3g}" for x in v), *past(rise, 0.0, "N m", strict=True)

    yield Claim("the best spring rises with frequency", "rises", lambda: rising("best_spring_n_m"),
                "a best spring that does not rise from 0.3 to 0.6 to 0.9 Hz")


#: 3.6: the MNO's median within this share of the sinusoid's (EFFECT_MIN, the practical
#: difference of the comparison rule): the two controllers found one stroke.
ONE_STROKE = EFFECT_MIN


@judges("3.6")
def _j3_6(s):
    sin, mno = lambda k: s["sinusoid"][k], lambda k: s["mno"][k]
    q_frequency, q_speed = "sinusoid median best frequency (Hz)", "sinusoid median best speed (cm/s)"

    def same():
        a, b = median_of(mno("fundamental_hz")), median_of(sin("frequency_hz"))
        return a, *past(0.2 * b - abs(a - b), 0.0, "Hz")

    def mno_row(key, sin_key, target, q_sin):
        # where the MNO drives the sinusoid's stroke, its number is the sinusoid row's again:
        # shown, not counted; "share the fundamental" is the fact about the MNO
        a, b = median_of(mno(key)), median_of(sin(sin_key))
        if abs(a - b) <= ONE_STROKE * abs(b):
            return a, same_fact(q_sin, f"one stroke: the MNO's median within {100 * ONE_STROKE:g} % of the sinusoid's")
        return scored(a, target)

    yield value("sinusoid median best amplitude (deg)", 110.0, lambda: median_of(sin("amplitude_deg")), bound=AMPLITUDE_DEG)
    yield value(q_frequency, 1.26, lambda: median_of(sin("frequency_hz")), bound=FREQUENCY_HZ)
    yield value(q_speed, 3.9, lambda: median_of(sin("speed_cm_s")))
    yield Claim("MNO median fundamental (Hz)", 1.26, lambda: mno_row("fundamental_hz", "frequency_hz", 1.26, q_frequency),
                fails_outside(1.26))
    yield Claim("MNO median best speed (cm/s)", 3.9, lambda: mno_row("speed_cm_s", "speed_cm_s", 3.9, q_speed),
                fails_outside(3.9))
    yield Claim("MNO and sinusoid share the fundamental (within 20 %)", "same", same,
                "the MNO's median fundamental more than 20 % from the sinusoid's")


@judges("3.7")
def _j3_7(s):
    sin, mno = lambda k: np.asarray(s["sinusoid"][k], float), lambda k: np.asarray(s["mno"][k], float)
    superset = DEFINITION + ": the co-evolution gene box contains the grid baseline"

    yield value("sinusoid median best frequency (Hz)", 4.2, lambda: median_of(sin("frequency")), bound=FREQUENCY_HZ)
    # above the frequency where a full-stroke sinusoid outruns the servo's rate limit, every
    # amplitude of at least the stroke drives the same triangle: the gene is flat there and its
    # median is wherever the GA left it (tests/test_scoring.py measures the flatness)
    def amplitude():
        a, f = np.degrees(median_of(sin("amplitude"))), median_of(sin("frequency"))
        flat = a >= SERVO_STROKE_DEG and f >= SERVO_RATE_RAD_S / (2 * np.pi * np.radians(SERVO_STROKE_DEG))
        return (a, DEFINITION + ": a flat gene (rate-limited triangle)") if flat else scored(a, 100.0)

    yield Claim("sinusoid median best amplitude (deg)", 100.0, amplitude, fails_if=fails_outside(100.0))
    yield value("sinusoid median best spring (N m)", 1.7e-2, lambda: median_of(sin("spring")), bound=SPRING_N_M)
    yield value("sinusoid best speed (cm/s)", 11.0, lambda: np.nanmax(sin("speed_cm_s")))
    yield value("MNO overall-best spring (N m)", 9.2e-3,
                lambda: mno("spring")[int(np.nanargmax(mno("speed_cm_s")))], bound=SPRING_N_M)
    yield value("MNO best speed (cm/s)", 8.3, lambda: np.nanmax(mno("speed_cm_s")))
    yield Claim(f"sinusoid beats MNO (runs' best speeds, one-sided Mann-Whitney, alpha {ALPHA})", "yes",
                lambda: compared(sin("speed_cm_s"), mno("speed_cm_s")), FAILS_BETTER)
    yield Claim(f"co-evolved beats control only (runs vs the fixed-spring optimum, sign test, alpha {ALPHA})",
                "significantly", lambda: compared(sin("speed_cm_s"), s["control_only_cm_s"]), FAILS_BETTER,
                construction=superset)
    yield Claim(f"co-evolved beats morphology only (runs vs the fixed-control optimum, sign test, alpha {ALPHA})",
                "significantly", lambda: compared(sin("speed_cm_s"), s["morphology_only_cm_s"]), FAILS_BETTER,
                construction=superset)


@judges("3.8")
def _j3_8(s):
    b = lambda k: s["best"][k]
    yield value("best turner radius (cm)", 4.5, lambda: b("turning_radius_cm"))
    yield value("best turner frequency (Hz)", 2.2, lambda: b("frequency_hz"), bound=FREQUENCY_HZ)
    yield value("best turner spring (N m)", 1.2e-2, lambda: b("spring_n_m"), bound=SPRING_N_M)


@judges("3.9")
def _j3_9(s):
    yield value("median best spring (N m)", 1.5e-2, lambda: median_of(s["per_run"]["spring"]), bound=SPRING_N_M)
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
                lambda: compared(t()["irregular"]["per_run_best_speed_cm_s"],
                                  t()["baseline"]["per_run_best_speed_cm_s"]), FAILS_BETTER)

    def fastest():
        speeds = {n: best(n) for n in t()}
        top = max(speeds, key=lambda n: -np.inf if math.isnan(speeds[n]) else speeds[n])
        others = max((x for n, x in speeds.items() if n != "irregular" and not math.isnan(x)), default=-np.inf)
        lead = best("irregular") - others  # the margin: irregular's lead over the fastest other treatment
        return top, holds(top == "irregular"), past(lead, 0.0, "cm/s", strict=True)[1]

    yield Claim("fastest treatment", "irregular", fastest, "another treatment fastest")
