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
             "| quantity | fishjax | dissertation | verdict | would fail if |", "|---|---|---|---|---|"]
    for r in s.get("rows", []):
        lines.append(f"| {r.get('quantity', '')} | {_fmt(r.get('fishjax'))} | {_fmt(r.get('dissertation'))} | "
                     f"{r.get('verdict', '-')} | {r.get('fails_if', '')} |")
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


def counts_table(summaries, part="dissertation") -> str:
    """Markdown table of verdict counts per chapter (calibrated / definition shown apart:
    they are not scored); ``part``: the dissertation's claims or those "beyond" it."""
    by = verdicts.counts(summaries, part)
    cols = list(verdicts.KINDS) + ["stale"]
    lines = ["| chapter | " + " | ".join(cols) + " | scored |", "|---" * (len(cols) + 2) + "|"]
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


_HEADER = ("| quantity | fishjax | dissertation | verdict | would fail if |", "|---|---|---|---|---|")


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
            lines.append(f"| {r.get('quantity', '')} | {_fmt(r.get('fishjax'))} | {_fmt(r.get('dissertation'))} | "
                         f"{r.get('verdict', '-')} | {r.get('fails_if', '')} |")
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
            "The dissertation's claims, verdicts per chapter:\n\n" +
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
