"""The docs name the library as it is: every ``fishjax.`` dotted name in README.md and docs/*.md
imports (a module, then attributes), every short backticked name that starts with a fishjax
module (`engine.run`, `modes.feasibility.open_loop_swim`) resolves under one, and every
``fishjax/...py`` path exists. A module that moves without its docs fails here."""
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import fishjax

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
DOTTED = re.compile(r"\bfishjax(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
SHORT = re.compile(r"`([a-z_][a-z_0-9]*(?:\.[A-Za-z_][A-Za-z0-9_]*)+)")
PATH = re.compile(r"\bfishjax/[A-Za-z0-9_/]+\.py\b")
FILES = ("py", "md", "json", "npz", "png", "toml", "txt", "cff")


def resolves(name: str) -> bool:
    """Import the longest module prefix of ``name``, then look the rest up as attributes."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _modules_by_leaf() -> dict:
    out = {}
    for m in pkgutil.walk_packages(fishjax.__path__, prefix="fishjax."):
        out.setdefault(m.name.rsplit(".", 1)[-1], []).append(m.name)
    return out


def _mentions(pattern, group=0):
    for page in PAGES:
        for n, line in enumerate(page.read_text().splitlines(), 1):
            for m in pattern.finditer(line):
                yield f"{page.relative_to(ROOT)}:{n}", m.group(group).rstrip(".")


def test_the_checks_can_fail():
    assert resolves("fishjax.loops.swim.evaluate") and resolves("fishjax.engine.member_steps")
    assert not resolves("fishjax.control.response")  # moved to fishjax.experiments.chapter6.response
    assert not resolves("fishjax.loops.swim.no_such_function")


def test_every_fishjax_dotted_name_in_the_docs_resolves():
    bad = sorted({f"{where} {name}" for where, name in _mentions(DOTTED) if not resolves(name)})
    assert not bad, "names that no longer exist:\n" + "\n".join(bad)


def test_every_short_module_name_in_the_docs_resolves():
    """`engine.run`, `loops.swim.swim_loop`: a backticked name whose first part is the last
    part of a fishjax module name must resolve under one of those modules."""
    leaves = _modules_by_leaf()
    bad = []
    for where, name in _mentions(SHORT, 1):
        head, *rest = name.split(".")
        if head == "fishjax" or head not in leaves or rest[-1] in FILES:
            continue
        if not any(resolves(".".join([mod, *rest])) for mod in leaves[head]):
            bad.append(f"{where} {name}")
    assert not bad, "names that no longer exist:\n" + "\n".join(sorted(set(bad)))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_fishjax_path_in_the_docs_exists(page):
    text = page.read_text()
    missing = sorted({p for p in PATH.findall(text) if not (ROOT / p).exists()})
    assert not missing, f"{page.name} names files that do not exist: {missing}"


def test_the_cost_table_of_runs_md_is_that_of_the_published_runs():
    """docs/runs.md's generated block is what `scripts/run_all.py --costs` (and every publish)
    writes from docs/results: a publish that skipped it fails here."""
    from fishjax import report

    published = ROOT / "docs" / "results"
    text = (ROOT / "docs" / "runs.md").read_text()
    block = text[text.index(report.COSTS_BEGIN) + len(report.COSTS_BEGIN) + 1:text.index(report.COSTS_END)]
    summaries = report.load_summaries(published)
    assert block == report.cost_table(summaries, report.load_measured(published))
    assert all(f"| {s['id']} |" in block for s in summaries)


def test_the_readme_headline_is_the_published_count():
    """The README's result line states the counts of docs/REPRODUCTION.md's generated block."""
    table = (ROOT / "docs" / "REPRODUCTION.md").read_text()
    m = re.search(r"\*\*(\d+) independent facts scored: (\d+) reproduced, (\d+) partly, (\d+) not\*\*", table)
    assert m, "REPRODUCTION.md has no headline count"
    facts, rep, partly, no = m.groups()
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"**{facts} independent facts**" in readme
    assert f"**{rep} reproduced, {partly} partly, {no} not**" in readme
