"""The experiment queue (fishjax.reproduce.queue, scripts/run_all.py): order, skip / stale logic,
moving runs aside."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fishjax import cli, experiments, revision
from fishjax.reproduce import queue as run_all
from fishjax.revision import MODEL_REVISION, UNAFFECTED

#: The queue and the experiments each model revision leaves unchanged as they were listed by
#: hand before both were derived from the registrations (requires=, cost_rank=, model=), and
#: what each experiment read then. 5.3 has read 5.1's output since (our evolved fastest
#: design): the queue now puts it after 5.1 and 5.2.
LISTED_ORDER = ["3.1", "5.3", "6.6", "6.1", "3.2", "5.1", "5.2", "6.2", "3.3", "3.4", "3.6", "3.7", "3.8", "3.9",
                "3.5", "4.1", "4.2", "4.3", "3.10", "7.1", "7.3", "6.3", "6.4", "6.7", "6.5", "7.2", "7.4", "7.5",
                "7.6", "7.7", "8.1", "X.1"]
LISTED_UNAFFECTED = {2: {"7.7"},
                     3: {"3.10", "6.1", "6.2", "6.3", "6.4", "6.5", "6.6", "6.7", "7.1", "7.2", "7.3", "7.4", "7.5",
                         "7.6", "7.7", "8.1", "X.1"}}
LISTED_READS = {"4.2": ("4.1",), "4.3": ("4.1",), "5.2": ("5.1",), "6.3": ("6.2",), "6.4": ("6.3",), "6.5": ("6.3",),
                "6.7": ("6.2", "6.3"), "7.4": ("7.3",), "7.5": ("7.2", "7.4"), "7.6": ("7.4",), "8.1": ("7.4",)}


def test_the_derived_queue_and_unaffected_sets_are_the_listed_ones():
    """On the reads of the time the queue was listed, the derived queue is that list; on
    today's, every experiment after what it reads; the unaffected sets are the listed ones."""
    import dataclasses

    as_listed = [dataclasses.replace(e, requires=LISTED_READS.get(e.id, ())) for e in experiments.list_experiments()]
    assert run_all.queue_order(as_listed) == LISTED_ORDER
    moved = [e for e in LISTED_ORDER if e != "5.3"]
    assert run_all.ORDER == run_all.queue_order() == moved[:moved.index("5.2") + 1] + ["5.3"] + moved[moved.index("5.2") + 1:]
    assert {r: set(ids) for r, ids in UNAFFECTED.items()} == LISTED_UNAFFECTED
    assert {r: set(revision.unaffected(r)) for r in (2, 3)} == LISTED_UNAFFECTED


def test_the_queue_follows_reads_then_cost(monkeypatch):
    """Each experiment after what it reads, otherwise by cost rank (unranked last, ties by id);
    a read of an unregistered experiment or a circle of reads is refused."""
    def fake(*specs):
        reg = {eid: experiments.Experiment(eid, "", None, requires=req, cost_rank=rank) for eid, req, rank in specs}
        monkeypatch.setattr(experiments, "_REGISTRY", reg)

    fake(("9.1", (), 5), ("9.2", ("9.3",), 0), ("9.3", (), 9), ("9.4", (), None), ("9.5", (), 5))
    assert run_all.queue_order() == ["9.1", "9.5", "9.3", "9.2", "9.4"]
    fake(("9.1", ("9.9",), 1))
    with pytest.raises(ValueError, match="unregistered 9.9"):
        run_all.queue_order()
    fake(("9.1", ("9.2",), 1), ("9.2", ("9.1",), 1), ("9.3", (), 1))
    with pytest.raises(ValueError, match="circle: 9.1, 9.2"):
        run_all.queue_order()


def test_a_revision_changes_the_experiments_that_use_a_part_it_changed(monkeypatch):
    """An experiment uses the parts it declares and those of what it reads; a revision that
    names no parts changes every experiment; a register() naming an unknown part is refused."""
    assert revision.parts_of("4.2") >= revision.parts_of("4.1")
    assert revision.parts_of("7.7") == {"aquatic"} and revision.parts_of("9.9") == set(revision.PARTS)
    monkeypatch.setattr(revision, "MODEL_REVISION", 4)
    monkeypatch.setitem(revision.CHANGED, 4, frozenset({"electromagnetic_fish"}))
    assert revision.unaffected(4) == {e.id for e in experiments.list_experiments()} - {"5.1", "5.2", "5.3"}
    on_3 = lambda eid: dict(id=eid, model_revision=3)
    assert revision.is_current(on_3("6.2")) and not revision.is_current(on_3("5.2"))
    monkeypatch.delitem(revision.CHANGED, 4)
    assert not revision.is_current(on_3("7.7")) and revision.is_current(dict(id="7.7", model_revision=4))
    with pytest.raises(ValueError, match="unknown model part"):
        experiments.register("9.9", "x", model=("fin", "gills"))


def test_every_module_of_the_experiments_registers_whatever_its_name():
    """Registration is the decorator's alone: every module of the experiments packages is
    imported, and what registers is what fishjax.revision reads from the source."""
    import pkgutil

    names = [m.name for m in pkgutil.walk_packages(experiments.__path__, prefix="fishjax.experiments.")]
    assert all(n in sys.modules for n in names) and "fishjax.experiments.chapter6.response" in names
    declared = revision.declarations()
    assert {e.id: (e.model, e.requires) for e in experiments.list_experiments()} == declared


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_the_commands_are_the_package_modules(tmp_path, capsys):
    """`fishjax queue` and scripts/run_all.py are fishjax.reproduce.queue (the same output)."""
    args = ["--list", "--chapter", "5", "--out", str(tmp_path), "--published", str(tmp_path / "none")]
    script = Path(__file__).resolve().parents[1] / "scripts" / "run_all.py"
    out = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, check=True).stdout
    assert [ln.split()[0] for ln in out.splitlines()] == ["5.1", "5.2", "5.3"]
    assert cli.main(["queue", *args]) == 0 and capsys.readouterr().out == out


def _write(root, name, mode="full", overrides=None, mtime=None):
    d = root / name
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(json.dumps(dict(id=name.split("-")[0], mode=mode, overrides=overrides or {},
                                                    model_revision=MODEL_REVISION)))
    if mtime is not None:
        os.utime(d / "summary.json", (mtime, mtime))
    return d


def test_queue_covers_the_registry_and_puts_prerequisites_first():
    assert sorted(run_all.ORDER) == sorted(e.id for e in experiments.list_experiments())
    pos = {e: i for i, e in enumerate(run_all.ORDER)}
    for e in experiments.list_experiments():
        for req in e.requires:
            assert pos[req] < pos[e.id], f"{e.id} reads {req}, which comes later"
    assert set(experiments.get("6.7").requires) == {"6.2", "6.3"}


def test_status_done_stale_other_mode(tmp_path):
    assert run_all.status("6.3", tmp_path, "full", {}) == "to do"
    _write(tmp_path, "6.3", mtime=1000)
    _write(tmp_path, "6.4", mtime=2000)
    assert run_all.status("6.4", tmp_path, "full", {}) == "done"
    _write(tmp_path, "6.3", mtime=3000)  # the controller 6.4 reads was re-evolved after 6.4 ran
    assert run_all.status("6.4", tmp_path, "full", {}) == "stale"
    _write(tmp_path, "6.2", mode="reduced", overrides=dict(runs=2, generations=100))
    assert run_all.status("6.2", tmp_path, "full", {}) == "other mode"
    assert run_all.status("6.2", tmp_path, "reduced", dict(runs=2, generations=100)) == "done"
    assert run_all.status("6.2", tmp_path, "reduced", dict(runs=2, generations=150)) == "other settings"
    _write(tmp_path, "3.1-quick", mode="quick")
    assert run_all.status("3.1", tmp_path, "quick", {}) == "done"


def test_a_run_on_an_older_model_is_moved_aside_and_rerun(tmp_path, monkeypatch):
    old = MODEL_REVISION - 1
    changed = next(e for e in run_all.ORDER if e not in UNAFFECTED.get(MODEL_REVISION, ()))
    kept = next(iter(UNAFFECTED[MODEL_REVISION]))
    for eid in (changed, kept):
        d = _write(tmp_path, eid)
        s = json.loads((d / "summary.json").read_text())
        (d / "summary.json").write_text(json.dumps(dict(s, model_revision=old)))
        (d / "checkpoint_x.npz").write_bytes(b"old")
    assert run_all.status(changed, tmp_path, "full", {}) == "old model"
    assert run_all.status(kept, tmp_path, "full", {}) == "done"  # the new revision leaves it unchanged
    ran = []
    monkeypatch.setattr(run_all.experiments, "run_experiment",
                        lambda eid, out, **kw: ran.append((eid, sorted(p.name for p in Path(out).glob("*")))) or {})
    run_all.main(["--only", changed, kept, "--out", str(tmp_path)])
    assert ran == [(changed, [])]  # run afresh: no old checkpoint seeds it
    assert (tmp_path / f"{changed}-revision{old}" / "checkpoint_x.npz").exists()
    d = _write(tmp_path, f"{changed}-quick", mode="quick")  # a quick run moves aside under its own name
    (d / "summary.json").write_text(json.dumps(dict(json.loads((d / "summary.json").read_text()), model_revision=old)))
    run_all.main(["--quick", "--only", changed, "--out", str(tmp_path)])
    assert (tmp_path / f"{changed}-quick-revision{old}").exists()


def test_a_finished_run_is_skipped_and_list_prints_the_queue(tmp_path, capsys):
    _write(tmp_path, "3.1")
    run_all.main(["--only", "3.1", "--out", str(tmp_path)])
    assert "done, skipped" in capsys.readouterr().out
    run_all.main(["--list", "--chapter", "5", "--out", str(tmp_path), "--published", str(tmp_path / "none")])
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == ["5.1", "5.2", "5.3"] and all("to do" in ln for ln in lines)


def test_list_shows_what_is_published_and_on_which_model_revision(tmp_path, capsys):
    """A fresh clone (no results/) lists the published runs, not 'to do': 'published (rev N)'
    when the model since leaves the experiment unchanged, 'stale (rev N)' when a later revision
    changes it; a run here takes precedence; a quick queue has nothing published."""
    old = MODEL_REVISION - 1
    changed = next(e for e in run_all.ORDER if e not in UNAFFECTED.get(MODEL_REVISION, ()))
    kept = next(e for e in run_all.ORDER if e in UNAFFECTED.get(MODEL_REVISION, ()))
    here, published = tmp_path / "results", tmp_path / "docs" / "results"
    for eid in (changed, kept):
        d = _write(published, eid)
        (d / "summary.json").write_text(json.dumps(dict(json.loads((d / "summary.json").read_text()), model_revision=old)))
    done = next(e for e in run_all.ORDER if e not in (changed, kept))
    _write(here, done)
    _write(published, done)

    def listed(*extra):
        run_all.main(["--list", "--only", changed, kept, done, "--out", str(here), "--published", str(published), *extra])
        return {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines()}

    lines = listed()
    assert f"stale (rev {old})" in lines[changed] and f"published (rev {old})" in lines[kept]
    assert " done " in lines[done]
    assert all("to do" in ln for ln in listed("--quick").values())
    (published / kept / "summary.json").unlink()
    assert "to do" in listed()[kept]
    # the real checkout: every published experiment is listed as published or stale, none 'to do'
    docs = Path(run_all.PUBLISHED)
    for eid in run_all.ORDER:
        if (docs / eid / "summary.json").exists():
            assert run_all.published_status(eid, "full").split()[0] in ("published", "stale")


def test_unfinished_checkpoints_are_saved_and_seed_a_fresh_results_dir(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(run_all, "SAVED", tmp_path / "checkpoints")
    old, fresh = tmp_path / "old", tmp_path / "fresh"
    unfinished = old / "3.3"
    unfinished.mkdir(parents=True)
    (unfinished / "checkpoint_modulus.npz").write_bytes(b"generation 40")
    finished = _write(old, "3.4")
    (finished / "checkpoint_shape.npz").write_bytes(b"generation 100")
    run_all.main(["--save-progress", "--chapter", "3", "--out", str(old)])
    assert "[3.3] saved 1 checkpoint" in capsys.readouterr().out
    assert [p.name for p in (tmp_path / "checkpoints").iterdir()] == ["3.3-full"]  # the finished 3.4 is not saved
    assert run_all.restore_progress("3.3", fresh / "3.3", "quick") == 0  # another mode's checkpoints are not used
    assert run_all.restore_progress("3.3", fresh / "3.3", "full") == 1
    assert (fresh / "3.3" / "checkpoint_modulus.npz").read_bytes() == b"generation 40"
    (fresh / "3.3" / "checkpoint_modulus.npz").write_bytes(b"generation 60")
    assert run_all.restore_progress("3.3", fresh / "3.3", "full") == 0  # never overwrites a newer local run
    assert (fresh / "3.3" / "checkpoint_modulus.npz").read_bytes() == b"generation 60"
