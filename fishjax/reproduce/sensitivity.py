"""Generate docs/sensitivity.md: for each modelling choice the text leaves open, the readings
and, for every published row the choice can move, the verdict under each reading.

So far one choice, the one that re-judges exactly without a simulation:

- **joint-stiffness convention** (eq. 3.3 gives the whole fin's spring coefficient s; the text
  does not say how a chain of N - 1 joints shares it). Ours: each joint gets K = (N - 1) s, the
  series-spring reading (N - 1 springs in series have the whole fin's stiffness s). The other
  reading: each joint gets K = s. The physics depends only on K, so a published optimum s_A
  (or E_A) is the optimum s_B = (N - 1) s_A (E_B = (N - 1) E_A) of the other reading -- exact
  while that value lies inside the search box (else "needs a run"). Speeds do not change.

And the two scoring choices of the method section, re-judged on the published summaries:
the value rule's partly band (2 rtol, or the factor of two used before) and the gene-bound
tolerance (0.1 % of the range, or 1 %): the dissertation's counts under each.

And the model's open choices (``fishjax.readings``; chapter 6's T_s floor and MAX_POWER, run settings):
each other reading is a queue of the experiments it can move, run at the dissertation's
settings with its own calibrated constants (refitted under it by scripts/calibrate.py) into
``results/sensitivity/<tag>/`` and collected into ``docs/sensitivity/<tag>/``; the table sets
every row of those experiments beside the primary published one.

    fishjax sensitivity                  # regenerate docs/sensitivity.md
    fishjax sensitivity --run ts-20ms    # run a queue (resumable; checkpoints as fishjax queue's)
    fishjax sensitivity --run as-written --only 3.1 3.2   # part of a queue
    fishjax sensitivity --collect        # copy finished queue runs into docs/sensitivity/

(``python scripts/sensitivity.py`` takes the same arguments.)
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from .. import experiments, readings, report, revision, verdicts
from ..verdicts import rules
from . import ROOT

CH3 = ("3.1", "3.2", "3.3", "3.4", "3.5", "3.6", "3.7", "3.8", "3.9", "3.10")
CH3_PROTOTYPE = CH3[:-1]  # 3.10 runs the Simulink model: no servo limit (its own queue below)
CH4 = ("4.1", "4.2", "4.3")
CH5 = ("5.1", "5.2", "5.3")
CH6 = ("6.1", "6.2", "6.3", "6.4", "6.5", "6.6", "6.7")
CH6_EVOLVED = ("6.2", "6.3", "6.4", "6.5", "6.7")  # the controllers whose T_s evolves, and their users
CH7 = ("7.1", "7.2", "7.3", "7.4", "7.5", "7.6", "8.1")
#: Each other reading: the choice, its readings (``fishjax.readings``) and settings (``--set``),
#: and the experiments it can move (7.7's aquatic robot has none of these choices).
QUEUES = {
    "as-written": dict(choice="reactive forces: eqs. 3.1-3.2 as written", readings=dict(energy_consistent=0.0),
                       ids=CH3 + CH4 + CH5 + CH6 + CH7 + ("X.1",)),
    # the servo limit: the ends of the text's bracket for our position servo (docs/model.md,
    # "Servo"), and, on the same position servo, the values of the rate-clip law's bracket (its ends
    # and midpoint, 2.47: revision 2's limit); that law itself is not simulated
    **{f"servo-{r}": dict(choice=f"chapter-3 servo limit {r} rad/s ({why})", readings=dict(servo_rate_limit=r),
                          ids=CH3_PROTOTYPE + CH4)
       for r, why in ((1.43, "the position servo's bracket, low end"), (2.15, "the position servo's bracket, high end"),
                      (1.57, "the midpoint of a mis-computed bracket, revision 3's first"),
                      (1.97, "the position servo at the rate-clip law's bracket's low end; that law is not simulated"),
                      (2.47, "the position servo at the rate-clip law's bracket's midpoint: model revision 2's primary"),
                      (2.96, "the position servo at the rate-clip law's bracket's high end"))},
    "3.10-servo-1.79": dict(choice="3.10 on the prototype's servo limit, 1.79 rad/s", settings=dict(rate_limit=1.79),
                            ids=("3.10",)),
    # MAX_POWER's rule alone: the same rule at the servo bracket's ends, every other constant
    # primary (the servo queues above also refit C_D, so their chapter-4 rows move by both)
    **{f"max-power-{r}": dict(choice=f"MAX_POWER by its rule at {r} rad/s (the bracket's {end}), all else primary",
                              max_power_at=r, ids=CH4)
       for r, end in ((1.43, "low end"), (2.15, "high end"))},
    # eq. 3.3's s per joint: the rows that cannot be re-judged by relabelling (see the table)
    "joints-s": dict(choice="each joint gets eq. 3.3's s (not (N - 1) s)", readings=dict(joints_in_series=0.0),
                     ids=("3.2", "3.4", "3.6", "3.7", "3.8", "3.9")),
    "ch7-20deg": dict(choice="chapter-7 loops at 20 deg (chapter 6's NCO)", readings=dict(chapter7_amplitude_deg=20.0),
                      ids=CH7),
    "ts-20ms": dict(choice="T_s >= 20 ms", settings=dict(t_s_min=0.02), ids=CH6_EVOLVED),
    "ts-50ms": dict(choice="T_s >= 50 ms", settings=dict(t_s_min=0.05), ids=CH6_EVOLVED),
    "ts-100ms": dict(choice="T_s >= 100 ms (section 6.2's typical period)", settings=dict(t_s_min=0.1),
                     ids=CH6_EVOLVED),
}
#: The choices as the table groups them: (heading, primary reading, the queues of the others).
CHOICES = [("Reactive forces (docs/model.md, \"Passivity\")", "energy-consistent", ("as-written",)),
           ("Joint-stiffness convention, by runs (the rows the relabelling above cannot re-judge)",
            "each of the N - 1 joints gets (N - 1) s", ("joints-s",)),
           ("The chapter-3 servo's angular-velocity limit (docs/model.md)", "1.79 rad/s (and MAX_POWER's rule at it)",
            ("servo-1.43", "servo-2.15", "servo-1.57", "servo-1.97", "servo-2.47", "servo-2.96")),
           ("MAX_POWER's rule (docs/chapter4.md)", "the servo's peak rate at 1.79 rad/s: 0.0509 mW",
            ("max-power-1.43", "max-power-2.15")),
           ("Chapter 7's loop amplitude and the drag fitted at it (docs/chapter7.md)", "55 deg, C_D 0.171",
            ("ch7-20deg",)),
           ("Chapter 6's control-period floor", "T_s >= the 2 ms step", ("ts-20ms", "ts-50ms", "ts-100ms")),
           ("3.10's servo (docs/irregular_fins.md)", "the Simulink model's: no rate limit", ("3.10-servo-1.79",))]


def queue_setup(tag: str, echo=print) -> tuple[dict, dict]:
    """(readings incl. the refitted calibrated constants, settings) of a queue."""
    from . import calibrate

    q = QUEUES[tag]
    with readings.use(**q.get("readings", {})):
        fits = {k: v for k, (v, _) in calibrate.fit_all(echo=echo).items()}
    chosen = {**q.get("readings", {}), **{k: v for k, v in fits.items() if k != "max_power_mw"}}
    settings = dict(q.get("settings", {}))
    if any(i in CH4 for i in q["ids"]):
        settings["max_power_mw"] = fits["max_power_mw"]
        if "max_power_at" in q:  # the rule at another servo limit, with the constants fitted above
            with readings.use(**chosen, servo_rate_limit=q["max_power_at"]):
                settings["max_power_mw"] = calibrate.fit_all(only=["max_power_mw"], echo=echo)["max_power_mw"][0]
    return chosen, settings


def run_queue(tag: str, only=None) -> None:
    """Run a queue's experiments (or those of ``only`` among them) at the dissertation's settings
    into results/sensitivity/<tag> (:mod:`fishjax.reproduce.queue`, in a process of its own that
    reads the readings from its environment: resumable, ``--save-progress`` to commit its
    checkpoints)."""
    ids = QUEUES[tag]["ids"]
    if only and set(only) - set(ids):
        raise SystemExit(f"--only {' '.join(sorted(set(only) - set(ids)))}: not in queue {tag}'s ids {' '.join(ids)}")
    chosen, settings = queue_setup(tag)
    cmd = [sys.executable, "-m", "fishjax.reproduce.queue", "--out", str(ROOT / "results" / "sensitivity" / tag),
           "--only", *(only or ids)]
    if settings:
        cmd += ["--set", *(f"{k}={v}" for k, v in settings.items())]
    print(f"[{tag}] FISHJAX_READINGS={readings.as_text(chosen)} {' '.join(cmd[3:])}", flush=True)
    subprocess.run(cmd, env={**os.environ, "FISHJAX_READINGS": readings.as_text(chosen)}, check=True)


def collect(docs: Path) -> None:
    """Copy the summaries of finished queue runs into ``docs/sensitivity/<tag>/<id>/``: only
    run directories named by an experiment id (not ``<id>-revision2`` kept aside), and only runs
    on the current model (``fishjax.revision``; a stale one already collected stays as it is)."""
    ids = {e.id for e in experiments.list_experiments()}
    for tag in QUEUES:
        for d in sorted((ROOT / "results" / "sensitivity" / tag).glob("*/summary.json")):
            if d.parent.name not in ids or not revision.is_current(json.loads(d.read_text())):
                continue
            dest = docs / "sensitivity" / tag / d.parent.name
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copy2(d, dest / "summary.json")
            print(f"collected {tag}/{d.parent.name}")


def _rows(summary_path: Path) -> dict:
    if not summary_path.exists():
        return {}
    s = verdicts.rejudge(json.loads(summary_path.read_text()))
    return {r["quantity"]: r for r in s.get("rows", [])}


def _stale_revision(docs: Path, tag: str, eid: str):
    """The older model revision a collected queue run was computed on, or None (current or absent)."""
    p = docs / "sensitivity" / tag / eid / "summary.json"
    run = json.loads(p.read_text()) if p.exists() else None
    return revision.revision_of(run) if run and not revision.is_current(run) else None


def choice_rows(docs: Path, tags) -> list[str]:
    """Every row of the experiments a choice can move: the primary reading's value and verdict
    (docs/results) beside each other reading's (docs/sensitivity/<tag>), and how many scored
    rows keep their verdict."""
    ids = sorted({i for t in tags for i in QUEUES[t]["ids"]}, key=verdicts.id_order)
    head = "| id | quantity | primary | verdict | " + " | ".join(f"{t} | verdict" for t in tags) + " |"
    lines = [head, "|---" * (4 + 2 * len(tags)) + "|"]
    kept = {t: [0, 0] for t in tags}
    missing = {t: [] for t in tags}
    stale = {t: {} for t in tags}  # tag -> {revision: [ids run on that older model]}
    for eid in ids:
        primary = _rows(docs / "results" / eid / "summary.json")
        others = {t: _rows(docs / "sensitivity" / t / eid / "summary.json") if eid in QUEUES[t]["ids"] else None
                  for t in tags}
        for t in tags:
            if others[t] == {}:
                missing[t].append(eid)
            elif others[t] and (old := _stale_revision(docs, t, eid)):
                stale[t].setdefault(old, []).append(eid)
        for q, r in primary.items():
            cells = []
            for t in tags:
                o = others[t]
                if o is None:
                    cells.append("- | not moved")
                elif not o:
                    cells.append("- | not run yet")
                elif q not in o:
                    cells.append("- | row absent")
                else:
                    cells.append(f"{report._fmt(o[q].get('fishjax'))} | {o[q].get('verdict', '-')}")
                    if verdicts.kind(r.get("verdict", "")) in verdicts.SCORED and not verdicts.beyond(eid, r):
                        kept[t][1] += 1
                        kept[t][0] += verdicts.kind(o[q].get("verdict", "")) == verdicts.kind(r.get("verdict", ""))
            lines.append(f"| {eid} | {r.get('quantity', '')} | {report._fmt(r.get('fishjax'))} | {r.get('verdict', '-')} | "
                         + " | ".join(cells) + " |")
    summary = []
    for t in tags:
        done = f"{kept[t][0]} of {kept[t][1]} scored dissertation rows keep their verdict kind"
        todo = f"; not run yet: {', '.join(missing[t])}" if missing[t] else ""
        old = "".join(f"; run on model revision {r}, not the current {revision.MODEL_REVISION} "
                      f"(fishjax/revision.py): {', '.join(e)}" for r, e in sorted(stale[t].items()))
        summary.append(f"- **{t}** ({QUEUES[t]['choice']}): {done}{todo}{old}.")
    return summary + [""] + lines


#: Each relabel multiplies a summary's stiffness-like optima by a factor and returns them with
#: the upper bound of the search box they must stay in.
def _relabel_3_2(s, k):
    s["median_final_modulus_gpa"] *= k
    s["final_modulus_gpa"] = [x * k for x in s["final_modulus_gpa"]]
    return [s["median_final_modulus_gpa"]], float(s["config"]["e_max_gpa"])


def _relabel_3_3(s, k):
    s["median_best_modulus_gpa"] *= k
    s["best_modulus_gpa"] = [x * k for x in s["best_modulus_gpa"]]
    return [s["median_best_modulus_gpa"]], verdicts.E_MAX_3_3_GPA


def _relabel_3_5(s, k):
    for r in s["table"]:
        r["best_spring_n_m"] *= k
    return [r["best_spring_n_m"] for r in s["table"]], float(s["config"]["s_max"])


RELABEL = {"3.2": _relabel_3_2, "3.3": _relabel_3_3, "3.5": _relabel_3_5}


def joint_stiffness_rows(results: Path) -> list[str]:
    lines = ["| id | quantity | ours: K = (N-1) s | verdict | other: K = s | verdict |", "|---|---|---|---|---|---|"]
    for eid, relabel in RELABEL.items():
        s = json.loads((results / eid / "summary.json").read_text())
        n = int(s["config"]["segments"])
        other = copy.deepcopy(s)
        moved, upper = relabel(other, n - 1)
        inside = all(x <= upper for x in moved)
        ours, theirs = verdicts.judge(eid, s), verdicts.judge(eid, other)
        for a, b in zip(ours, theirs):
            if a["fishjax"] == b["fishjax"]:
                continue  # a row the convention does not move (speeds)
            vb = b["verdict"] if inside else "needs a run (outside the search box)"
            fa, fb = report._fmt(a["fishjax"]), report._fmt(b["fishjax"])
            lines.append(f"| {eid} | {a['quantity']} | {fa} | {a['verdict']} | {fb} | {vb} |")
    return lines


READINGS = [("primary: partly within 2 rtol, bound tolerance 0.1 %", dict(PARTLY_BAND="2 rtol", BOUND_TOL=0.001)),
            ("partly within a factor of two", dict(PARTLY_BAND="factor 2", BOUND_TOL=0.001)),
            ("bound tolerance 1 % of the range", dict(PARTLY_BAND="2 rtol", BOUND_TOL=0.01))]


def scoring_rows(results: Path) -> list[str]:
    """The dissertation's counts under each reading of the scoring choices."""
    summaries = [json.loads(p.read_text()) for p in sorted(results.glob("*/summary.json"))]
    saved = {k: getattr(rules, k) for k in READINGS[0][1]}
    lines = ["| reading | " + " | ".join(verdicts.KINDS) + " | scored |", "|---" * (len(verdicts.KINDS) + 2) + "|"]
    try:
        for name, setting in READINGS:
            for k, val in setting.items():
                setattr(rules, k, val)
            c = {k: 0 for k in verdicts.KINDS}
            for s in summaries:
                for r in verdicts.rejudge(s).get("rows", []):
                    if not verdicts.beyond(s.get("id"), r) and verdicts.kind(r["verdict"]) in c:
                        c[verdicts.kind(r["verdict"])] += 1
            lines.append(f"| {name} | " + " | ".join(str(c[k]) for k in verdicts.KINDS) +
                         f" | {sum(c[k] for k in verdicts.SCORED)} |")
    finally:
        for k, val in saved.items():
            setattr(rules, k, val)
    return lines


def model_choice_sections(docs: Path) -> list[str]:
    out = []
    for heading, primary, tags in CHOICES:
        out += [f"### {heading}", "", f"Primary: {primary}. Others: " +
                "; ".join(f"`{t}` ({QUEUES[t]['choice']})" for t in tags) + ".", "", *choice_rows(docs, tags), ""]
    return out


def robustness_rows(docs: Path) -> list[str]:
    """Across every queue run so far on the current model: how many scored published rows keep
    their verdict kind under every reading that ran them, and a table of the rows some reading
    moves (runs on an older model revision are shown in their choice's table, not counted here)."""
    robust, untested, moved, stale = 0, 0, [], set()
    for p in sorted((docs / "results").glob("*/summary.json"), key=lambda p: verdicts.id_order(p.parent.name)):
        eid = p.parent.name
        queues = [t for t in QUEUES if eid in QUEUES[t]["ids"]]
        old = {t for t in queues if _stale_revision(docs, t, eid)}
        stale |= old
        runs = {t: _rows(docs / "sensitivity" / t / eid / "summary.json") for t in queues if t not in old}
        for q, r in _rows(p).items():
            k = verdicts.kind(r.get("verdict", ""))
            if k not in verdicts.SCORED or verdicts.beyond(eid, r):
                continue
            other = {t: verdicts.kind(rows[q].get("verdict", "")) for t, rows in runs.items() if q in rows}
            if not other:
                untested += 1
            elif all(v == k for v in other.values()):
                robust += 1
            else:
                moved.append((eid, r.get("quantity", ""), k, other))
    lines = [f"Of the scored rows that at least one other reading has run, {robust} keep their verdict kind "
             f"under every such reading and {len(moved)} change under at least one; {untested} scored rows "
             "have no other reading run yet (or none that enters them)."
             + (f" Not counted: the runs of {', '.join(sorted(stale))} on an older model revision." if stale else ""), "",
             "| id | quantity | primary | moved by (reading: verdict) | kept by |", "|---|---|---|---|---|"]
    for eid, q, k, other in moved:
        by = "; ".join(f"{t}: {v}" for t, v in other.items() if v != k)
        kept = ", ".join(t for t, v in other.items() if v == k) or "-"
        lines.append(f"| {eid} | {q} | {k} | {by} | {kept} |")
    return lines


def main(argv=None, prog=None):
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--docs", default="docs")
    ap.add_argument("--run", choices=sorted(QUEUES), help="run this queue, then exit")
    ap.add_argument("--only", nargs="+", metavar="ID", help="with --run: only these of the queue's experiments")
    ap.add_argument("--collect", action="store_true", help="copy finished queue runs into docs/sensitivity/")
    args = ap.parse_args(argv)
    docs = Path(args.docs)
    if args.run:
        return run_queue(args.run, args.only)
    if args.collect:
        collect(docs)
    print(write(docs))


def write(docs: Path) -> str:
    """Regenerate ``docs/sensitivity.md`` from the published summaries and the collected
    queues (no simulation); returns its text."""
    text = "\n".join([
        "# Sensitivity of the verdicts to the model's open choices",
        "",
        "Generated by `python scripts/sensitivity.py` from the published summaries (docs/results); the",
        "verdicts are those of `fishjax/verdicts/`. The primary reading of each choice was fixed by an",
        "argument from the text before its verdicts were seen (docs/model.md); the table shows both.",
        "",
        "## Joint-stiffness convention (eq. 3.3 over N - 1 joints)",
        "",
        "Eq. 3.3 gives the whole fin's spring coefficient s. Ours (primary): each of the N - 1 joints",
        "gets K = (N - 1) s, so the chain's compliance under a tip moment equals the beam's, L / (E I),",
        "for every N (docs/model.md; argued and fixed before this table",
        "existed, and not changed after it). The other reading: each joint gets K = s, which makes",
        "the fin softer as it is cut into more segments. The physics depends only on K, so the other reading's",
        "optimum is ours times N - 1 (= 2 for the 3-segment fins of 3.2, 3.3 and 3.5), exactly, while",
        "it stays inside that reading's search box; speeds do not change. A relabelled optimum outside",
        "the box, 3.4 (its relabelled E leaves its 10 GPa box) and 3.6-3.9 (they press the spring on its",
        "bound) need runs: the `joints-s` queue (the `joints_in_series` reading), below.",
        "",
        *joint_stiffness_rows(docs / "results"),
        "",
        "## Scoring choices (docs/REPRODUCTION.md, method section)",
        "",
        "The partly band of a value claim and the tolerance of the gene-bound rule were argued in the",
        "method section (a symmetric band scaled to the row's tolerance; genomes clipped to [0, 1]",
        "end on a pressed bound to float precision). The dissertation's counts under each reading:",
        "",
        *scoring_rows(docs / "results"),
        "",
        f"## The model's open choices (model revision {revision.MODEL_REVISION}, `fishjax/readings.py`)",
        "",
        "Each other reading is run at the dissertation's settings with its own calibrated constants",
        "(scripts/calibrate.py refits every drag coefficient, the coil's rotor and MAX_POWER's rule",
        "under it: a reading is judged as the model it would be, not with constants fitted to another),",
        "by `python scripts/sensitivity.py --run <tag>`. Rows are matched by quantity; \"not moved\": the",
        "choice does not enter that experiment. The primary column is the published reproduction",
        "(docs/REPRODUCTION.md), the same runs.",
        "",
        *model_choice_sections(docs),
        "### Across the choices: which claims depend on them",
        "",
        *robustness_rows(docs),
        "",
    ])
    (docs / "sensitivity.md").write_text(text)
    return text
