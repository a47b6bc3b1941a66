"""Packaging: the version, ``python -m fishjax``, ``fishjax --version``, the type-hint marker,
the install extras, and evosax imported only by ``EvosaxStrategy`` (an optional extra)."""
import importlib.metadata
import os
import subprocess
import sys
import tomllib

import pytest

import fishjax
from fishjax import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _python(code_or_args, **kw):
    args = ["-c", code_or_args] if isinstance(code_or_args, str) else code_or_args
    env = dict(os.environ, FISHJAX_HOST_DEVICES="1")
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=120, env=env, cwd=ROOT,
                          **kw)


def _pyproject():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        return tomllib.load(fh)["project"]


def test_version_is_the_installed_distributions():
    assert fishjax.__version__ == importlib.metadata.version("fishjax")


def test_cli_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"fishjax {fishjax.__version__}"


def test_python_m_fishjax():
    """``python -m fishjax`` is the command line: --version, and a usage error without a command."""
    out = _python(["-m", "fishjax", "--version"])
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"fishjax {fishjax.__version__}"
    out = _python(["-m", "fishjax"])
    assert out.returncode == 2 and "usage: fishjax" in out.stderr


def test_importing_fishjax_and_search_imports_no_evosax():
    out = _python("import sys, fishjax, fishjax.search\n"
                  "from fishjax.search import EvosaxStrategy\n"
                  "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'evosax', 'flax', 'orbax', 'moocore'})\n"
                  "print(heavy)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_evosax_strategy_without_evosax_names_the_extra(monkeypatch):
    for name in [m for m in sys.modules if m == "evosax" or m.startswith("evosax.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "evosax", None)  # as if not installed: its import fails
    with pytest.raises(ImportError, match=r'pip install "fishjax\[evosax\]"'):
        fishjax.search.EvosaxStrategy("CMA_ES", population_size=8, num_dims=3)


def test_extras_and_metadata():
    project = _pyproject()
    deps = [d.split(">")[0].split("=")[0].strip() for d in project["dependencies"]]
    assert "evosax" not in deps and "moocore" not in deps
    extras = project["optional-dependencies"]
    assert any(d.startswith("evosax") for d in extras["evosax"])
    assert any(d.startswith("evosax") for d in extras["test"])  # the suite and benchmarks use it
    assert any(d.startswith("moocore") for d in extras["test"])  # the hypervolume oracle
    assert any(d.startswith("distributed") for d in extras["distributed"])
    assert project["license"] == "MIT" and os.path.exists(os.path.join(ROOT, "LICENSE"))
    assert project["authors"] == [{"name": "fishjax developers"}]
    assert project["scripts"]["fishjax"] == "fishjax.cli:main"


def test_py_typed_is_shipped():
    assert os.path.exists(os.path.join(os.path.dirname(fishjax.__file__), "py.typed"))
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        package_data = tomllib.load(fh)["tool"]["setuptools"]["package-data"]
    assert "py.typed" in package_data["fishjax"]
