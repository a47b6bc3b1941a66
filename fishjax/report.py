"""Markdown of experiment summaries: one summary (``summary.md``), the table of every
``summary.json`` under a directory with per-chapter verdict counts, and the generated block
of ``docs/REPRODUCTION.md``. Below the CLI and the experiments; needs only :mod:`fishjax.verdicts`.
"""
from __future__ import annotations

import json
from pathlib import Path

from . import verdicts

BEGIN, END = "<!-- fishjax report: begin -->", "<!-- fishjax report: end -->"


def _fmt(v):
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, (int, float)):
        if v != v:
            return "-"
        return f"{v:.3g}"
    return str(v)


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


def rows_table(summaries, part="dissertation") -> str:
    """One markdown row per claim of ``part`` (:func:`verdicts.beyond`), with what would have
    failed each scored one."""
    lines = ["| id | experiment | mode | run dir | quantity | fishjax | dissertation | verdict | would fail if | "
             "wall (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        rows = [r for r in s.get("rows") or [] if verdicts.beyond(s.get("id"), r) == (part == "beyond")]
        for i, r in enumerate(rows):  # the experiment's description on its first row only
            desc = s.get("description", "") if i == 0 else ""
            lines.append(f"| {s.get('id', '?')} | {desc} | {s.get('mode', '')} | {s.get('_dir', '.')} | "
                         f"{r.get('quantity', '')} | {_fmt(r.get('fishjax'))} | {_fmt(r.get('dissertation'))} | "
                         f"{r.get('verdict', '-')} | {r.get('fails_if', '')} | {_fmt(s.get('wall_s', float('nan')))} |")
    return "\n".join(lines) + "\n"


def report(results_dir="results", write=True, rejudge=False) -> str:
    """Markdown report of every ``summary.json`` under ``results_dir``: verdict counts per
    chapter and every row of the dissertation's claims, then the same for the claims beyond
    it (our own experiments, rows with no dissertation number); written to
    ``<results_dir>/REPORT.md`` when ``write``."""
    summaries = load_summaries(results_dir, rejudge)
    text = ("# fishjax experiment report\n\n" + "The dissertation's claims, verdicts per chapter:\n\n" +
            counts_table(summaries) + "\n" + rows_table(summaries) + "\n" +
            "### Beyond the dissertation\n\nOur own experiments (" + ", ".join(verdicts.BEYOND) +
            ") and rows with no dissertation number: counted apart.\n\n" +
            counts_table(summaries, "beyond") + "\n" + rows_table(summaries, "beyond"))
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
