"""Judges of chapter 8 (8.1, our experiment: counted beyond the dissertation)."""
from __future__ import annotations

import numpy as np

from .rules import ALPHA, FAILS_BETTER, INFO, Claim, comparison, comparison_margin, count_margin, holds, judges
from .stats import median_of, one_value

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
            # the margin: runs that would change the verdict (one detection fails it)
            n_det = sum(d is not None for d in det)
            yield Claim(f"{case}: no departure detected" + label, "-",
                        lambda det=det, quiet=quiet, case=case, n_det=n_det: (
                            "none" if quiet else f"at {next(d for d in det if d is not None):g} s",
                            holds(quiet) if case == QUIET_CASE else INFO,
                            count_margin(1 if quiet else -n_det, "run")),
                        "a departure detected in any run")
            continue

        def detected(det=det):
            late = [d is not None and d >= t_sw for d in det]
            ok = all(late)
            # the margin: the earliest detection after the damage (s), or the runs that fail
            margin = f"{min(det) - t_sw:+.3g} s" if ok and det else count_margin(-late.count(False), "run")
            return (median_of([d for d in det if d is not None]) if any(d is not None for d in det)
                    else "not detected", holds(ok), margin)

        yield Claim(f"{case}: departure detected after the damage at {t_sw:g} s (s)", "-", detected,
                    f"a run with no detection, or one before {t_sw:g} s")
        if "mae_cm_s" not in c:  # never detected: the loop did not run
            continue

        def better(c=c):
            m = c["mae_cm_s"]
            verdict, p, e = comparison(m["no_recovery"], m["recovery"])
            fixed = one_value(m["no_recovery"]) is not None or one_value(m["recovery"]) is not None
            test = "sign test" if fixed else "Mann-Whitney"
            return (f"{median_of(m['recovery']):.2f} vs {median_of(m['no_recovery']):.2f} cm/s ({test} p {p:.2g})",
                    verdict, comparison_margin(p, e))

        yield Claim(f"{case}: recovery tracks better than no recovery over runs (alpha {ALPHA:g}; a fixed "
                    f"no-recovery value: exact sign test)", "continues operation despite damage", better,
                    FAILS_BETTER)
        yield (f"{case}: recovery / oracle MAE (median)", "-",
               lambda c=c: (median_of(c["mae_cm_s"]["recovery"]) / median_of(c["mae_cm_s"]["oracle"]), INFO))
        yield (f"{case}: self-model length / depth / modulus relative error (median)", "-",
               lambda c=c: (" / ".join(f"{v:.2f}" for v in np.nanmedian(np.asarray(c["self_model_rel_error"]), 0)),
                            INFO))
