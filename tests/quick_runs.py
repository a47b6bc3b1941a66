"""Shared by the experiment tests: run experiments in --quick mode, check what every run writes."""
import json


def run_quick(root, ids, suffix=""):
    """``fishjax run ID --quick`` for each id into ``root/<id><suffix>`` (the CLI path users take)."""
    from fishjax import cli

    for eid in ids:
        assert cli.main(["run", eid, "--quick", "--no-progress", "--out", str(root / f"{eid}{suffix}")]) == 0
    return root


def check_quick_outputs(d, eid, verdicts=None):
    """summary.json / summary.md / data.npz / a figure / every listed file exist; every
    verdict is a known kind (none stale: a fresh run has every number); returns the summary."""
    from fishjax.verdicts import INFO, KINDS

    verdicts = verdicts or KINDS + (INFO,)
    s = json.loads((d / "summary.json").read_text())
    assert s["id"] == eid and s["mode"] == "quick" and s["rows"]
    assert all(str(r.get("verdict", "-")).split(":")[0] in verdicts for r in s["rows"]), s["rows"]
    assert (d / "summary.md").exists() and (d / "data.npz").exists() and list(d.glob("*.png"))
    assert all((d / f).exists() for f in s.get("files", [])), s.get("files")
    return s
