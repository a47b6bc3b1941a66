"""Experiment registry and CLI: list, quick end-to-end runs of 3.2 and 3.5, report."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from quick_runs import check_quick_outputs, run_quick

from fishjax import cli, experiments

pytestmark = pytest.mark.slow  # quick experiments: the fast tier (-m 'not slow') leaves them out


def test_list_cli():
    out = subprocess.run([sys.executable, "-m", "fishjax.cli", "list"], capture_output=True, text=True, check=True).stdout
    ids = [line.split()[0] for line in out.splitlines() if line.strip()]
    assert "3.2" in ids and "3.5" in ids
    assert all(e.full and e.quick for e in experiments.list_experiments())


def test_registry_settings():
    e = experiments.get("3.2")
    assert e.full["runs"] == 100 and e.full["evaluations"] == 100 and e.full["duration"] == 10.0
    assert e.settings(True, runs=2)["runs"] == 2 and e.settings(True, runs=None)["runs"] == e.quick["runs"]
    s = experiments.get("3.5").full
    assert (s["population"], s["generations"], s["runs"], s["duration"], s["window_start"]) == (125, 100, 30, 15.0, 5.0)
    with pytest.raises(KeyError):
        experiments.get("9.9")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run_quick(tmp_path_factory.mktemp("results"), ("3.2", "3.5"))


@pytest.mark.parametrize("eid", ["3.2", "3.5"])
def test_quick_run_outputs(results, eid):
    d = results / eid
    s = check_quick_outputs(d, eid)
    md = (d / "summary.md").read_text()
    assert md.startswith(f"# {eid}: ") and md.count("\n| ") == len(s["rows"]) + 1  # header + one line per claim
    with np.load(d / "data.npz") as z:
        assert len(z.files) > 0
    if eid == "3.2":
        assert len(s["final_modulus_gpa"]) == experiments.get("3.2").quick["runs"]
        assert 0.0 <= s["median_final_modulus_gpa"] <= 5.0 and s["median_final_speed_cm_s"] > 0
    else:
        assert [r["frequency_hz"] for r in s["table"]] == [0.3, 0.6, 0.9]
        assert all(0.0 <= r["best_spring_n_m"] <= 1.8e-2 for r in s["table"])


def test_plot_redraws_the_figures_from_data_and_names_what_it_cannot(results, tmp_path, capsys, monkeypatch):
    """`fishjax plot 3.2` redraws modulus_cloud.png from data.npz + summary.json byte for byte;
    every registered experiment draws its figures from data; one that did not (a new one), and a
    directory without data, are one-line errors naming the experiment and the file."""
    assert all(experiments.has_figures(e.id) for e in experiments.list_experiments())
    assert cli.main(["plot", "3.2", "--from", str(results / "3.2"), "--out", str(tmp_path / "redrawn")]) == 0
    assert (tmp_path / "redrawn" / "modulus_cloud.png").read_bytes() == (results / "3.2" / "modulus_cloud.png").read_bytes()
    monkeypatch.delitem(experiments._FIGURES, "3.5")  # as if 3.5 still drew its figures inside its run
    assert cli.main(["plot", "3.5", "--from", str(results / "3.5")]) == 1
    assert "3.5's figures are still drawn inside its run" in capsys.readouterr().err
    assert cli.main(["plot", "3.2", "--from", str(tmp_path / "nothing")]) == 1
    assert "data.npz not found" in capsys.readouterr().err


def test_every_published_run_carries_the_data_its_figures_are_drawn_from():
    """`fishjax plot ID` redraws each published run's figures from docs/results/ID: every
    published experiment draws from data, and its data.npz holds the arrays its figures read
    (one drawn here, 3.2's, into a temporary directory)."""
    import tempfile

    docs = Path(__file__).resolve().parents[1] / "docs" / "results"
    published = sorted(p.name for p in docs.iterdir() if (p / "summary.json").exists())
    assert published and all(experiments.has_figures(e) and (docs / e / "data.npz").exists() for e in published)
    with tempfile.TemporaryDirectory() as out:
        assert experiments.redraw("3.2", docs / "3.2", out) == ["modulus_cloud.png"]
        assert (Path(out) / "modulus_cloud.png").read_bytes() == (docs / "3.2" / "modulus_cloud.png").read_bytes()


def test_report(results, capsys):
    assert cli.main(["report", "--results", str(results)]) == 0
    text = capsys.readouterr().out
    assert "#### 3.2: " in text and "#### 3.5: " in text
    assert (results / "REPORT.md").read_text() == text


def test_resume_matches_uninterrupted(results, tmp_path):
    """3.2 quick stopped after 3 evaluations and resumed to the full 6 = the uninterrupted run."""
    n = experiments.get("3.2").quick["evaluations"]
    part = experiments.run_experiment("3.2", tmp_path, quick=True, progress=False, evaluations=n // 2)
    assert part["mode"] == "quick" and part["overrides"] == {"evaluations": n // 2}
    s = experiments.run_experiment("3.2", tmp_path, quick=True, progress=False, resume=True)
    ref = json.loads((results / "3.2" / "summary.json").read_text())
    np.testing.assert_array_equal(s["final_modulus_gpa"], ref["final_modulus_gpa"])
    with np.load(tmp_path / "data.npz") as a, np.load(results / "3.2" / "data.npz") as b:
        np.testing.assert_array_equal(a["evaluated_speed_cm_s"], b["evaluated_speed_cm_s"])


def test_report_into_replaces_only_its_block(tmp_path):
    res = tmp_path / "res" / "9.1"
    res.mkdir(parents=True)
    row = dict(quantity="speed (cm/s)", fishjax=1.0, dissertation=2.0, verdict="partly")
    (res / "summary.json").write_text(json.dumps(dict(id="9.1", description="d (Fig. 9.2)", mode="full", rows=[row],
                                                      files=["summary.json", "a.png"])))
    doc = tmp_path / "REPRODUCTION.md"
    doc.write_text("# title\n\nhand-written row\n")
    for _ in range(2):  # idempotent: the second call replaces the block written by the first
        assert cli.main(["report", "--results", str(tmp_path / "res"), "--into", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# title\n\nhand-written row\n")
    assert text.count(cli.BEGIN) == 1 and sum(l.startswith("#### 9.1: ") for l in text.splitlines()) == 1
    assert "| 2 | partly |" in text and "| 9 | 0 | 1 | 0 |" in text  # the row and the chapter's counts
    assert "](res/9.1/a.png) *a.png -- dissertation: Fig. 9.2*" in text  # the figure, linked from the doc
    row["verdict"] = "reproduced"
    (res / "summary.json").write_text(json.dumps(dict(id="9.1", description="d", mode="full", rows=[row])))
    cli.main(["report", "--results", str(tmp_path / "res"), "--into", str(doc)])
    assert "| 2 | reproduced |" in doc.read_text() and "| 2 | partly |" not in doc.read_text()


def test_run_prints_its_verdicts(results, tmp_path, capsys):
    """`fishjax run` ends with the run's claims: quantity, ours, dissertation, verdict (its kind),
    and for a quick run a line saying its verdicts are not the reproduction's."""
    n = experiments.get("3.2").quick["evaluations"] // 2  # the partial run of the resume test: same compile
    assert cli.main(["run", "3.2", "--quick", "--no-progress", "--out", str(tmp_path), "--set", f"evaluations={n}"]) == 0
    out = capsys.readouterr().out.splitlines()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert out[0].split() == ["quantity", "ours", "dissertation", "verdict"]
    assert len(out) == len(s["rows"]) + 3 and out[-1].startswith(f"wrote {tmp_path}/summary.json")
    assert out[-2].startswith("(a quick run at smoke scale: its verdicts are not the reproduction's")
    for line, r in zip(out[1:], s["rows"]):
        assert line.startswith(r["quantity"]) and line.split()[-1] == r["verdict"].split(":")[0]
        assert cli._fmt(r["fishjax"]) in line and cli._fmt(r["dissertation"]) in line


def test_show_prints_settings_cost_and_published_verdicts(capsys):
    docs = Path(__file__).resolve().parents[1] / "docs" / "results"
    assert cli.main(["show", "3.5", "--published", str(docs)]) == 0
    text = capsys.readouterr().out
    e, s = experiments.get("3.5"), json.loads((docs / "3.5" / "summary.json").read_text())
    lines = text.splitlines()
    assert lines[0] == f"3.5: {e.description}" and lines[2].split() == ["setting", "full", "quick"]
    runs = next(ln.split() for ln in lines if ln.split()[:1] == ["runs"])
    assert runs == ["runs", str(e.full["runs"]), str(e.quick["runs"])]
    assert f"swim {s['member_steps']['swim']:.3g} member-steps" in text and "published verdicts:" in text
    assert all(r["quantity"][:40] in text for r in s["rows"])
    assert cli.main(["show", "3.5", "--published", str(docs.parent / "nothing")]) == 0
    assert "not published" in capsys.readouterr().out
    assert cli.main(["show", "9.9"]) == 2 and "unknown experiment" in capsys.readouterr().err


def test_report_refuses_to_replace_a_published_table_with_other_runs(results, tmp_path, capsys):
    """The published table (its experiments all in results/ beside it, as docs/REPRODUCTION.md's
    in docs/results) is rewritten only from those published runs; a quick run or a few
    experiments from elsewhere is refused with the command that regenerates it, the file
    untouched. The real docs/REPRODUCTION.md is such a table (checked without writing)."""
    from fishjax import report

    root = Path(__file__).resolve().parents[1]
    assert "publish_results.py" in report.into_problem(root / "docs" / "REPRODUCTION.md", results,
                                                       report.load_summaries(results))
    docs = tmp_path / "docs"
    for eid in ("3.2", "3.5"):
        s = json.loads((results / eid / "summary.json").read_text())
        (docs / "results" / eid).mkdir(parents=True)
        (docs / "results" / eid / "summary.json").write_text(json.dumps(dict(s, mode="full", config={})))
    doc = docs / "REPRODUCTION.md"
    doc.write_text("# title\n")
    assert cli.main(["report", "--results", str(docs / "results"), "--into", str(doc)]) == 0  # the published runs
    published = doc.read_text()
    assert "#### 3.2: " in published and "#### 3.5: " in published
    capsys.readouterr()
    assert cli.main(["report", "--results", str(results), "--into", str(doc)]) == 2  # quick runs
    err = capsys.readouterr().err
    assert "quick runs (3.2, 3.5)" in err and "python scripts/publish_results.py" in err
    only = tmp_path / "only"
    (only / "3.2").mkdir(parents=True)
    (only / "3.2" / "summary.json").write_text((docs / "results" / "3.2" / "summary.json").read_text())
    assert cli.main(["report", "--results", str(only), "--into", str(doc)]) == 2  # one of its two experiments
    assert "no run of 1 of its 2 experiments" in capsys.readouterr().err
    assert doc.read_text() == published
