"""Markdown of experiment summaries: one summary (``summary.md``), the table of every
``summary.json`` under a directory with per-chapter verdict counts, and the generated block
of ``docs/REPRODUCTION.md``. Below the CLI and the experiments; needs only :mod:`fishjax.verdicts`.
"""
from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from . import verdicts
from .revision import MODEL_REVISION, is_current, revision_of

BEGIN, END = "<!-- fishjax report: begin -->", "<!-- fishjax report: end -->"


def _fmt(v):
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        if v != v:
            return "-"
        return f"{v:.3g}"
    return str(v)


#: Config keys that say how a run was driven, not what it computed: left out of a fingerprint.
DRIVING = ("resume", "progress", "quick_mode")
#: The scale a source record keeps (shown in the provenance table).
SCALE = ("runs", "population", "generations")


def fingerprint(summary: dict) -> str:
    """16 hex digits of the SHA-256 of a summary's settings (id, mode, overrides, config without
    how it was driven or where it read from): equal for runs of the same settings."""
    cfg = {k: v for k, v in (summary.get("config") or {}).items() if k not in DRIVING and not k.startswith("from_")}
    over = {k: v for k, v in (summary.get("overrides") or {}).items() if not k.startswith("from_")}
    text = json.dumps(dict(id=summary.get("id"), mode=summary.get("mode"), overrides=over, config=cfg,
                           **({"readings": summary["readings"]} if summary.get("readings") else {})),
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def source_record(summary: dict) -> dict:
    """What a derived run records of the summary it read: id, mode, settings fingerprint, the
    commit that computed it, and its scale (runs, population, generations)."""
    cfg = summary.get("config") or {}
    return dict(id=summary.get("id"), mode=summary.get("mode"), fingerprint=fingerprint(summary),
                commit=summary.get("commit"), **{k: cfg[k] for k in SCALE if k in cfg})


def agrees(record: dict, published: dict | None) -> bool:
    """Is the source a derived run recorded the published summary of that id (same settings
    fingerprint, same commit)?"""
    return published is not None and record.get("fingerprint") == fingerprint(published) \
        and record.get("commit") == published.get("commit")


def provenance_problems(summary: dict, published_root) -> list[str]:
    """Why a derived ``summary`` must not be published beside the sources under
    ``published_root`` (empty: fine): a recorded source whose fingerprint differs from the
    published summary of that id."""
    out = []
    missing = [r for r in summary.get("requires", []) if r not in (summary.get("sources") or {})]
    if missing:
        out.append(f"{summary.get('id')} did not read the published output of {', '.join(missing)} (it ran its own "
                   f"search or read a directory without a summary): re-run it beside the published source")
    for req, rec in (summary.get("sources") or {}).items():
        path = Path(published_root) / req / "summary.json"
        if not path.exists():
            out.append(f"{summary.get('id')} read {req}, which is not published")
            continue
        pub = json.loads(path.read_text())
        if not agrees(rec, pub):
            out.append(f"{summary.get('id')} was computed on {req} with settings {rec.get('fingerprint')} at commit "
                       f"{rec.get('commit')}; the published {req} has {fingerprint(pub)} at {pub.get('commit')}: re-run "
                       f"{summary.get('id')} on it")
    return out


def provenance_table(summaries) -> str:
    """Each derived run's recorded sources against the published summaries beside it."""
    by = {s.get("id"): s for s in summaries}
    lines = ["| id | reads | recorded source (mode, scale, settings, commit) | published source (settings, commit) | "
             "agrees |", "|---|---|---|---|---|"]
    for s in summaries:
        for req, rec in (s.get("sources") or {}).items():
            pub = by.get(req)
            now = fingerprint(pub) if pub else "-"
            scale = " x ".join(str(rec[k]) for k in SCALE if k in rec)
            lines.append(f"| {s.get('id')} | {req} | {rec.get('mode')} {scale}, {rec.get('fingerprint')}, "
                         f"{str(rec.get('commit') or '-')[:10]} | {now}, {str((pub or {}).get('commit') or '-')[:10]} | "
                         f"{'yes' if agrees(rec, pub) else 'NO'} |")
        for req in s.get("unrecorded_sources", []):
            lines.append(f"| {s.get('id')} | {req} | not recorded (run before sources were recorded) | "
                         f"{fingerprint(by[req]) if req in by else '-'} | unknown |")
    return "\n".join(lines) + "\n"


def markdown_summary(s: dict) -> str:
    """One experiment's summary as markdown: settings line, claims table, files."""
    over = ", ".join(f"{k}={v}" for k, v in (s.get("overrides") or {}).items())
    lines = [f"# {s.get('id', '?')}: {s.get('description', '')}", "",
             f"mode **{s.get('mode', '?')}**" + (f" ({over})" if over else "") +
             f", seed {s.get('seed', '?')}, wall {_fmt(s.get('wall_s', float('nan')))} s", "",
             *_HEADER]
    for r in s.get("rows", []):
        lines.append(_row(r))
    if s.get("files"):
        lines += ["", "files: " + ", ".join(f"`{f}`" for f in s["files"])]
    return "\n".join(lines) + "\n"


def load_summaries(results_dir, rejudge: bool = False) -> list[dict]:
    """Every readable ``summary.json`` under ``results_dir`` (``_dir``: its directory
    relative to it), optionally re-judged by the current verdict functions."""
    root = Path(results_dir)
    out = []
    for p in sorted(root.rglob("summary.json")):
        try:
            s = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if rejudge:
            s = verdicts.rejudge(s)
        s["_dir"] = str(p.parent.relative_to(root)) if p.parent != root else "."
        out.append(s)
    return out


def headline(summaries, part="dissertation") -> str:
    """One line of the counts: the independent facts scored and their verdicts, and the rows
    shown but not counted."""
    total = {k: sum(c[k] for c in verdicts.counts(summaries, part).values()) for k in verdicts.KINDS + ("stale",)}
    scored = sum(total[k] for k in verdicts.SCORED)
    shown = ", ".join(f"{total[k]} {k}" + (" a scored row" if k == verdicts.SAME else "")
                      for k in verdicts.KINDS if k not in verdicts.SCORED)
    return (f"**{scored} independent facts scored: {total[verdicts.REPRODUCED]} reproduced, "
            f"{total[verdicts.PARTLY]} partly, {total[verdicts.NOT]} not**; shown, not counted: {shown}; "
            f"{total['stale']} stale (needs re-run).\n")


def counts_table(summaries, part="dissertation") -> str:
    """Markdown table of verdict counts per chapter (calibrated / definition / same fact shown
    apart: they are not scored, so the scored column counts independent facts); ``part``: the
    dissertation's claims or those "beyond" it."""
    by = verdicts.counts(summaries, part)
    cols = list(verdicts.KINDS) + ["stale"]
    lines = ["| chapter | " + " | ".join(cols) + " | scored (independent facts) |", "|---" * (len(cols) + 2) + "|"]
    total = {k: 0 for k in cols}
    for ch in sorted(by, key=lambda c: (not c.isdigit(), int(c) if c.isdigit() else c)):
        c = by[ch]
        for k in cols:
            total[k] += c[k]
        lines.append(f"| {ch} | " + " | ".join(str(c[k]) for k in cols) + f" | {sum(c[k] for k in verdicts.SCORED)} |")
    lines.append("| all | " + " | ".join(str(total[k]) for k in cols) +
                 f" | {sum(total[k] for k in verdicts.SCORED)} |")
    return "\n".join(lines) + "\n"


def dissertation_figure(filename: str, description: str = "") -> str:
    """The dissertation's figure or table a published figure stands beside: from the file name
    (``fig4_6_front.png`` -> "Fig. 4.6", ``table_7_4.png`` -> "Table 7.4"), else the figures or
    tables the experiment's description names, else "no dissertation figure"."""
    m = re.match(r"(fig|table)_?(\d+)_(\d+)", filename)
    if m:
        return f"{'Fig.' if m.group(1) == 'fig' else 'Table'} {m.group(2)}.{m.group(3)}"
    refs = re.findall(r"((?:Figs?\.?|Tables?)\s*\d+\.\d+(?:\s*(?:,|-|and)\s*\d+\.\d+)*)", description)
    return "; ".join(refs) if refs else "no dissertation figure"


_HEADER = ("| quantity | fishjax | dissertation | verdict | margin | would fail if |", "|---|---|---|---|---|---|")


def _row(r: dict) -> str:
    """One claim as a table row; ``margin``: how far inside (+) or outside (-) its band a scored row lies."""
    return (f"| {r.get('quantity', '')} | {_fmt(r.get('fishjax'))} | {_fmt(r.get('dissertation'))} | "
            f"{r.get('verdict', '-')} | {r.get('margin', '')} | {r.get('fails_if', '')} |")


def rows_table(summaries, part="dissertation", figures="") -> str:
    """Per experiment: a heading (id, description, mode, run directory, wall time), one markdown
    row per claim of ``part`` (:func:`verdicts.beyond`) with what would have failed each scored
    one, then the experiment's published figures (relative links under ``figures``, each with
    the dissertation's figure or table beside it)."""
    lines = []
    for s in sorted(summaries, key=lambda s: verdicts.id_order(s.get("id", "?"))):
        rows = [r for r in s.get("rows") or [] if verdicts.beyond(s.get("id"), r) == (part == "beyond")]
        if not rows:
            continue
        desc = s.get("description", "")
        old = not is_current(s)
        lines += [f"#### {s.get('id', '?')}: {desc}" + (f" (model revision {revision_of(s)}: stale)" if old else ""), "",
                  f"mode **{s.get('mode', '')}**, run dir `{s.get('_dir', '.')}`, wall "
                  f"{_fmt(s.get('wall_s', float('nan')))} s, model revision {revision_of(s)}", "", *_HEADER]
        for r in rows:
            lines.append(_row(r))
        pngs = [f for f in s.get("files") or [] if str(f).endswith(".png")]
        if pngs:
            lines.append("")
        for f in pngs:
            lines.append(f"![{s.get('id')} {f}]({figures}{s.get('_dir', '.')}/{f}) "
                         f"*{f} -- dissertation: {dissertation_figure(f, desc)}*")
        lines.append("")
    return "\n".join(lines) + "\n"


def stale_note(summaries) -> str:
    """A paragraph naming the results computed on an earlier model revision ("" if none)."""
    old = sorted((s.get("id", "?") for s in summaries if not is_current(s)), key=verdicts.id_order)
    if not old:
        return ""
    return (f"**{len(old)} of {len(summaries)} results were computed on an earlier model revision** "
            f"(the model is at revision {MODEL_REVISION}, `fishjax/revision.py`): {', '.join(old)}. Their rows "
            "describe the old model and are counted below until their re-runs are published.\n\n")


def report(results_dir="results", write=True, rejudge=False, figures="") -> str:
    """Markdown report of every ``summary.json`` under ``results_dir``: verdict counts per
    chapter and every experiment's rows and figures for the dissertation's claims, then the
    same for the claims beyond it (our own experiments, rows with no dissertation number), then
    the derived runs' provenance; written to ``<results_dir>/REPORT.md`` when ``write``.
    ``figures``: the figures' path prefix relative to where the report is read
    (``"results/"`` for docs/REPRODUCTION.md)."""
    summaries = load_summaries(results_dir, rejudge)
    text = ("# fishjax experiment report\n\n" + stale_note(summaries) +
            "The dissertation's claims, verdicts per chapter:\n\n" + headline(summaries) + "\n" +
            counts_table(summaries) + "\n" + rows_table(summaries, figures=figures) + "\n" +
            "### Beyond the dissertation\n\nOur own experiments (" + ", ".join(verdicts.BEYOND) +
            ") and rows with no dissertation number: counted apart.\n\n" +
            counts_table(summaries, "beyond") + "\n" + rows_table(summaries, "beyond", figures) + "\n" +
            "### Provenance of the derived runs\n\n" + provenance_table(summaries))
    if write:
        root = Path(results_dir)
        root.mkdir(parents=True, exist_ok=True)
        (root / "REPORT.md").write_text(text)
    return text


def publish(text: str, into) -> None:
    """Replace the block between BEGIN and END in the markdown file ``into`` with the report
    (its own title dropped; appended, with the markers, if the file has none)."""
    path = Path(into)
    doc = path.read_text() if path.exists() else ""
    table = text.split("\n", 2)[2]  # drop the report's own title
    block = f"{BEGIN}\n{table}{END}"
    if BEGIN in doc and END in doc:
        doc = doc[: doc.index(BEGIN)] + block + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip("\n") + "\n\n## Experiment results (generated by `fishjax report`)\n\n" + block + "\n"
    path.write_text(doc)


def is_quick(summary: dict) -> bool:
    """Was the run a smoke-scale one (``fishjax run ID --quick``)? Its ``mode`` says "quick" and
    its config ``quick_mode`` is true."""
    return summary.get("mode") == "quick" or bool((summary.get("config") or {}).get("quick_mode"))


def block_ids(doc: str) -> list[str]:
    """The experiment ids whose rows the generated block of a markdown text holds (its
    ``#### <id>: ...`` headings; empty without a block)."""
    if BEGIN not in doc or END not in doc:
        return []
    return re.findall(r"^#### (\S+): ", doc[doc.index(BEGIN):doc.index(END)], flags=re.M)


def into_problem(into, results_dir, summaries) -> str:
    """Why the table of ``summaries`` (read from ``results_dir``) must not replace the generated
    block of the markdown file ``into`` ("" when it may). A file holds a *published* table when
    every experiment of its block has a summary in the ``results/`` directory beside it (as
    docs/REPRODUCTION.md's rows come from docs/results); such a table is regenerated from those
    published summaries only (``scripts/publish_results.py``), never from another directory's
    runs, which may be quick runs or a few experiments (one quick run would replace the whole
    published table)."""
    path = Path(into)
    ids = block_ids(path.read_text()) if path.is_file() else []
    published = path.resolve().parent / "results"
    if not ids or not all((published / i / "summary.json").is_file() for i in ids):
        return ""
    if Path(results_dir).resolve() == published:
        return ""
    have = {s.get("id") for s in summaries}
    quick = sorted({str(s.get("id", "?")) for s in summaries if is_quick(s)}, key=verdicts.id_order)
    missing = sorted(set(ids) - have, key=verdicts.id_order)
    why = [f"quick runs ({', '.join(quick)})"] if quick else []
    why += [f"no run of {len(missing)} of its {len(ids)} experiments"] if missing else []
    return (f"{into} holds the table of the published runs in {Path(into).parent / 'results'}; {results_dir} is "
            "not that directory" + (f" and has {' and '.join(why)}" if why else "") + ": not written. "
            "Regenerate the published table with `python scripts/publish_results.py` (it publishes the full "
            f"runs of results/ first); without --into, `fishjax report --results {results_dir}` writes "
            f"{Path(results_dir) / 'REPORT.md'}")


def verdict_table(rows) -> str:
    """A run's claims as a compact text table: quantity, ours, dissertation, verdict (its kind,
    the text before any ``:``)."""
    if not rows:
        return "(no claims)\n"
    cells = [("quantity", "ours", "dissertation", "verdict")]
    cells += [(str(r.get("quantity", "")), _fmt(r.get("fishjax")), _fmt(r.get("dissertation")),
               verdicts.kind(r.get("verdict", "-")) or "-") for r in rows]
    width = [min(max(len(c[i]) for c in cells), 56 if i == 0 else 30) for i in range(3)]

    def cut(text, n):
        return text if len(text) <= n else text[:n - 3] + "..."

    out = []
    for q, ours, theirs, verdict in cells:
        out.append(f"{cut(q, width[0]):{width[0]}s}  {cut(ours, width[1]):>{width[1]}s}  "
                   f"{cut(theirs, width[2]):>{width[2]}s}  {verdict}")
    return "\n".join(out) + "\n"


def _value(v) -> str:
    """A setting for a one-line listing (a long list shortened)."""
    if isinstance(v, (list, tuple)) and len(v) > 6:
        return f"[{_fmt(v[0])}, {_fmt(v[1])}, ..., {_fmt(v[-1])}] ({len(v)} values)"
    if isinstance(v, float):
        return f"{v:.6g}"
    return json.dumps(v) if isinstance(v, (list, tuple, str)) else str(v)


def _steps(steps) -> str:
    """Member-steps by loop kind: "swim 3.38e+09", "speed 4.92e+08 + swim 1.11e+07", "0", or "-"."""
    if steps is None:
        return "-"
    return " + ".join(f"{k} {n:.3g}" for k, n in sorted(steps.items())) if steps else "0"


#: Where benchmarks/reproduction_cost.py writes its measured rates (relative to the checkout).
MEASURED = Path("benchmarks") / "results" / "reproduction_cost.json"


def load_measured(published_root="docs/results") -> dict:
    """benchmarks/results/reproduction_cost.json of the checkout that holds ``published_root``
    ({} when absent): member-steps per second by loop kind, and which published runs were
    resumed from checkpoints (by id and commit)."""
    try:
        return json.loads((Path(published_root).resolve().parents[1] / MEASURED).read_text())
    except (OSError, ValueError, IndexError):
        return {}


def resumed(summary: dict, measured: dict | None = None) -> bool:
    """Did the run continue from checkpoints, so that its member_steps and wall cover only the
    part it ran? Its summary says so (``resumed_from_checkpoints``), or the measurement file lists
    that run (same id and commit) as resumed."""
    if summary.get("resumed_from_checkpoints"):
        return True
    return any(e.get("resumed") and e.get("id") == summary.get("id") and e.get("commit") == summary.get("commit")
               for e in (measured or {}).get("experiments", []))


def _wall(s) -> str:
    return "-" if s is None else (f"{s:.1f}" if s < 10 else f"{s:,.0f}")


def show_text(exp, published: dict | None = None, source: str = "", measured: dict | None = None) -> str:
    """``fishjax show ID``: an experiment's settings (full and quick), its cost in member-steps as
    its published run recorded it, and its published verdicts. ``exp``: the registered experiment
    (id, description, full, quick, requires); ``published``: its published summary (None: not
    published) read from ``source``."""
    keys = list(exp.full) + [k for k in exp.quick if k not in exp.full]
    rows = [("setting", "full", "quick")] + [(k, _value(exp.full[k]) if k in exp.full else "-",
                                              _value(exp.quick[k]) if k in exp.quick else "-") for k in keys]
    w = [max(len(r[i]) for r in rows) for i in range(2)]
    lines = [f"{exp.id}: {exp.description}", ""] + [f"  {a:{w[0]}s}  {b:{w[1]}s}  {c}" for a, b, c in rows]
    if exp.requires:
        lines += ["", f"reads the output of {', '.join(exp.requires)} (run first)"]
    lines.append("")
    if published is None:
        return "\n".join(lines + [f"not published ({source} not found): no recorded cost or verdicts", ""])
    steps = published.get("member_steps")
    state = "current" if is_current(published) else f"stale: the model is at revision {MODEL_REVISION}"
    scale = f"{published.get('mode', '?')} run" + (f" ({', '.join(f'{k}={v}' for k, v in over.items())})"
                                                    if (over := published.get("overrides")) else "")
    if steps is None:
        cost = "member-steps not recorded (published before runs counted them)"
    elif not steps and published.get("requires"):
        cost = f"0 member-steps (it analyses the output of {', '.join(published['requires'])})"
    else:
        cost = _steps(steps) + " member-steps" + (" (resumed from checkpoints: only the part it ran)"
                                                  if resumed(published, measured) else "")
    lines += [f"published: {source} ({scale}, model revision {revision_of(published)}, {state})",
              f"cost: {cost}; wall {_wall(published.get('wall_s'))} s as recorded by that run",
              "", "published verdicts:", verdict_table(published.get("rows") or [])]
    return "\n".join(lines)


COSTS_BEGIN, COSTS_END = "<!-- fishjax costs: begin -->", "<!-- fishjax costs: end -->"
#: The settings that set a run's size, shown in the cost table (every setting: ``fishjax show ID``).
SIZE = ("runs", "population", "generations", "evaluations", "iterations", "rounds", "points", "duration", "dt")


def cost_table(summaries, measured: dict | None = None) -> str:
    """Markdown: per published experiment its size settings, model revision, the member-steps and
    wall its summary recorded, and its simulation time at the measured rates
    (``benchmarks/reproduction_cost.py``: member-steps / rate, summed over loop kinds); then the
    totals and where the rates come from."""
    measured = measured or {}
    rates = {k: v["member_steps_per_s"] for k, v in (measured.get("rates") or {}).items()}
    lines = ["| id | size | model revision | member-steps | wall recorded (s) | simulation at the measured rates (s) "
             "| note |", "|---|---|---|---|---|---|---|"]
    wall = steps = est = 0.0
    complete = whole = 0
    summaries = sorted(summaries, key=lambda s: verdicts.id_order(s.get("id", "?")))
    for s in summaries:
        cfg, ms, again = s.get("config") or {}, s.get("member_steps"), resumed(s, measured)
        size = ", ".join(f"{k} {cfg[k]}" + (" s" if k in ("duration", "dt") else "")
                         for k in SIZE if isinstance(cfg.get(k), (int, float)) and not isinstance(cfg.get(k), bool))
        sim = sum(n / rates[k] for k, n in ms.items()) if ms and all(k in rates for k in ms) else None
        notes = [] if s.get("mode") == "full" else [f"{s.get('mode')} run"]
        if ms is None:
            notes.append("published before runs counted member-steps")
        elif again:
            notes.append("re-derived from its final checkpoints: counts only that part")
        elif not ms and s.get("requires"):
            notes.append(f"analyses {', '.join(s['requires'])}'s output")
            size = f"as {', '.join(s['requires'])}"
        if not is_current(s):
            notes.append(f"stale (model revision {revision_of(s)})")
        if ms is not None and not again:
            complete += 1
            steps += sum(ms.values())
            est += sim or 0.0
        if not again:
            whole += 1
            wall += s.get("wall_s") or 0.0
        lines.append(f"| {s.get('id')} | {size or '-'} | {revision_of(s)} | {_steps(ms)} | {_wall(s.get('wall_s'))} | "
                     f"{_wall(sim) if sim is not None else '-'} | {'; '.join(notes)} |")
    lines.append(f"| all {len(summaries)} | | | {steps:.3g} (the {complete} runs that counted all their work) | "
                 f"{_wall(wall)} (the {whole} not re-derived) | {_wall(est)} (those {complete}) | |")
    if rates:
        lines += ["", f"Rates measured by `benchmarks/reproduction_cost.py` on {measured.get('when', '?')} "
                  f"({measured.get('cores', '?')} cores, load average {measured.get('load_average_at_start', 0):.2f} "
                  f"at the start, backend {measured.get('backend', '?')}), member-steps per second: " +
                  ", ".join(f"{k} {r:.3g}" for k, r in rates.items()) + "."]
    return "\n".join(lines) + "\n"


def write_block(text: str, into, begin: str = COSTS_BEGIN, end: str = COSTS_END) -> None:
    """Replace the block between ``begin`` and ``end`` in the markdown file ``into`` with ``text``
    (appended, with the markers, if the file has none)."""
    path = Path(into)
    doc = path.read_text() if path.exists() else ""
    block = f"{begin}\n{text}{end}"
    if begin in doc and end in doc:
        doc = doc[: doc.index(begin)] + block + doc[doc.index(end) + len(end):]
    else:
        doc = doc.rstrip("\n") + ("\n\n" if doc else "") + block + "\n"
    path.write_text(doc)
