"""Judges of chapter 5 (5.1-5.3): the electromagnetic fish's front, clusters and sweeps."""
from __future__ import annotations

import math

from .rules import CALIBRATED, DEFINITION, INFO, Claim, judges, measured, past, share, share_margin, value
from .stats import spearman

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
        return f"{len(wins)}/{len(cross)}", share(len(wins), len(cross)), share_margin(len(wins), len(cross))

    def frequency_separates():
        fs, fe = c("speed", "median_frequency"), c("energy", "median_frequency")
        return f"{fs:.3g} vs {fe:.3g}", *past(fs, 1.1 * fe, "Hz", strict=True)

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
    # Section 5.2 reads its "lower limit of approximately 50 ms" off the same Pareto pulses whose
    # median is 64 ms, and the coil's rotor is fitted on that limit: the shortest pulse that
    # completes a stroke (docs/chapter5.md). A pulse longer than its stroke only spends power,
    # so the front's pulses gather at that fitted stroke time (the speed cluster's full strokes
    # just above it, the energy cluster's partial strokes below): their median is the fitted
    # number times a factor near 1, and the band's low edge (51.2 ms) is the fit itself
    yield value("median pulse (activation) time, non-local (ms)", 64.0, lambda: s["activation_ms"]["median"], rtol=0.2,
                construction=CALIBRATED + ": the rotor is fitted on this passage's 50 ms lower limit of the same "
                                          "pulses; the median is that fitted stroke time times a factor near 1")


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
        return rho, *past(rho, 0.7, strict=True)

    def spread():
        sp = s["morphology_spread_cm_s"]
        r = float(sp["best_energy"]) / float(sp["best_speed"])
        return r, *past(r, 1.0, below=True, strict=True)

    def slows(key):
        k = s[key]
        n = sum(map(bool, k.values()))
        return n, share(n, len(k)), share_margin(n, len(k))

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
                lambda: (float(s["pwr_slope_ratio"]), *past(float(s["pwr_slope_ratio"]), 1 / 3, below=True, strict=True)),
                "a slope ratio >= 1/3")
    # Section 5.3: "for the best speed individual ... any change in morphology results in a speed
    # reduction": the evolved fastest design is a morphological optimum. The Table 5.2 Best
    # Speed design is that optimum of the dissertation's model, not of ours: judged around our
    # own evolved fastest design (5.1's fastest Pareto member), shown for the text's
    yield Claim("evolved fastest design (ours, 5.1): every morphology change slows it (sweeps of L, H, spring)", 3,
                lambda: slows("morphology_slows_evolved_fastest"), "one or none of the three sweeps slows it")
    yield ("Table 5.2 Best Speed design in our model (not our optimum): morphology sweeps that slow it", 3,
           lambda: (slows("morphology_slows_best_speed")[0], INFO))
    yield Claim("morphology matters less for best energy: speed spread ratio energy/speed (< 1)", "< 1", spread,
                "a spread ratio >= 1")
