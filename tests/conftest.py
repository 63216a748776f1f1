"""Shared test helpers: the repository root, the CLI runner, the Kobuki emulator, and the markers.

- ``ROOT`` / the ``repo_root`` fixture: the repository root.
- ``run_cli(*args)`` (also the ``cli`` fixture): ``python -m robot_runtime ARGS`` in a subprocess
  from the repository root, output captured as text; ``start_cli(*args)`` starts one without
  waiting (``subprocess.Popen``, output piped) for commands that run until stopped;
  ``run_python(code)``: ``python -c CODE`` the same way (what a fresh interpreter imports).
- ``kobuki_emulator(**kwargs)``: a fixture that starts ``KobukiEmulator``s on pseudo-terminals
  (linked from the test's ``tmp_path``) and closes them after the test.
- ``KOBUKI_VECTORS``: the byte-exact protocol vectors of ``tests/kobuki_vectors.json``.
- ``free_port()``: a TCP port on loopback that nothing listens on.

Markers (declared in ``pyproject.toml``): ``realtime`` for tests that run on the wall clock or
real processes for seconds, ``audio`` for tests that need the sound-server test bed. Tests that
use the ``audio_testbed`` fixture are marked ``audio`` here, and tests that use
``kobuki_emulator`` (a firmware on a pty streaming in real time) ``realtime``, so neither can be
forgotten. The fast loop: ``python -m pytest -m "not realtime and not audio"``.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytest_plugins = ["tests.audio_plugin"]

ROOT = Path(__file__).resolve().parents[1]
KOBUKI_VECTORS = json.loads((ROOT / "tests" / "kobuki_vectors.json").read_text())

#: Fixtures that make a test one of a marker's kind, whatever the test file says.
_MARKED_BY_FIXTURE = {"audio_testbed": "audio", "kobuki_emulator": "realtime"}


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(items) -> None:
    for item in items:
        for fixture, marker in _MARKED_BY_FIXTURE.items():
            if fixture in getattr(item, "fixturenames", ()):
                item.add_marker(marker)


@pytest.fixture
def repo_root() -> Path:
    return ROOT


def _command(args) -> list[str]:
    return [sys.executable, "-m", "robot_runtime", *map(str, args)]


def run_cli(*args, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    """Run ``python -m robot_runtime ARGS`` from the repository root; capture text output.

    Arguments are passed through ``str`` (paths and numbers are fine); ``kwargs`` go to
    ``subprocess.run`` (``env``, ``input``, ``stdin``, ``cwd``).
    """
    kwargs.setdefault("cwd", ROOT)
    return subprocess.run(_command(args), capture_output=True, text=True, timeout=timeout, **kwargs)


def start_cli(*args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs) -> subprocess.Popen:
    """Start ``python -m robot_runtime ARGS`` from the repository root without waiting for it."""
    kwargs.setdefault("cwd", ROOT)
    return subprocess.Popen(_command(args), stdout=stdout, stderr=stderr, text=True, **kwargs)


def reap(proc: subprocess.Popen) -> None:
    """Kill and wait for a child a test started, if it is still running (a test's ``finally``)."""
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def run_python(code: str, *, timeout: float = 60, **kwargs) -> subprocess.CompletedProcess:
    """Run ``python -c CODE`` from the repository root (a fresh interpreter: what it imports is real)."""
    kwargs.setdefault("cwd", ROOT)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, **kwargs)


@pytest.fixture
def cli():
    return run_cli


def free_port() -> int:
    """A loopback TCP port that was free a moment ago (bound, then closed again)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def kobuki_emulator(tmp_path):
    """``kobuki_emulator(**kwargs)``: a started ``KobukiEmulator`` behind a symlink in ``tmp_path``.

    Every emulator started this way is closed when the test ends (its pty and symlink go away).
    """
    from robot_runtime.drivers.kobuki.emulator import KobukiEmulator

    started = []

    def start(**kwargs) -> KobukiEmulator:
        kwargs.setdefault("link", str(tmp_path / f"kobuki{len(started) or ''}"))
        emu = KobukiEmulator(**kwargs).start()
        started.append(emu)
        return emu

    yield start
    for emu in reversed(started):
        emu.close()


def wait_until_driving(emu, proc, timeout_s: float = 60.0) -> None:
    """Wait until a CLI process drives the emulated base; fail the test if it never does or ends first."""
    if not emu.wait_until(lambda: emu.command[0] != 0 or proc.poll() is not None, timeout_s):
        proc.kill()
        pytest.fail(f"the command never drove the base within {timeout_s:g} s")
    if proc.poll() is not None:
        _, err = proc.communicate()
        pytest.fail(f"the command ended before driving (status {proc.returncode}): {err}")
