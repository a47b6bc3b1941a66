"""The experiment queue (scripts/run_all.py): order, skip / stale logic, moving runs aside."""
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import run_all

from fishjax import experiments
from fishjax.revision import MODEL_REVISION, UNAFFECTED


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
    run_all.main(["--list", "--chapter", "5", "--out", str(tmp_path)])
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == ["5.3", "5.1", "5.2"] and all("to do" in ln for ln in lines)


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
