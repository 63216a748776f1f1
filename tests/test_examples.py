"""The examples run: every script in examples/ and the notebook, as a user runs them (CI too).

As a new user has them: copied out of the package by ``config init examples`` into an empty
directory and run from there, so an example that needs the repository checkout fails here.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from robot_runtime.core import resources
from tests.support import ROOT, run_cli

SCRIPTS = sorted((ROOT / "examples").glob("*.py"))
NOTEBOOKS = sorted((ROOT / "examples").glob("*.ipynb"))


def _env() -> dict:
    # The checkout's package, whatever is installed: the examples must run against this code.
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        "MPLBACKEND": "Agg",
    }


def test_there_are_examples_and_the_package_ships_each():
    assert len(SCRIPTS) >= 2 and len(NOTEBOOKS) >= 1
    assert sorted(resources.EXAMPLE_FILES) == sorted(p.name for p in SCRIPTS + NOTEBOOKS)


def _copied_out(tmp_path) -> Path:
    """``config init examples`` in an empty directory: where a user of the wheel gets the examples."""
    empty = tmp_path / "empty"
    empty.mkdir()
    res = run_cli("config", "init", "examples", str(empty))
    assert res.returncode == 0, res.stderr
    return empty


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_script_runs_from_an_empty_directory(script, tmp_path):
    here = _copied_out(tmp_path)
    assert (here / "examples" / script.name).read_bytes() == script.read_bytes()
    res = subprocess.run(
        [sys.executable, str(Path("examples", script.name)), "out"],
        cwd=here,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip(), "an example should show what it did"
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.name)
def test_example_notebook_executes_in_an_empty_directory(notebook, monkeypatch, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    for key, value in _env().items():
        monkeypatch.setenv(key, value)  # the kernel inherits the environment
    nb = nbformat.read(notebook, as_version=4)
    here = tmp_path / "empty"
    here.mkdir()
    nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(here)}}
    ).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "robots within 14 m" in text and "('dc', 'rep', 'dr')" in text
