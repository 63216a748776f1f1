"""Helpers the tests import: the repository's paths, the CLI runners, the protocol vectors, a free port.

Plain functions and constants, imported as ``from tests.support import ...``; the fixtures and hooks
stay in ``conftest.py`` (which pytest loads itself and which is not meant to be imported).

- ``ROOT``: the repository root (the ``repo_root`` fixture gives it too); ``EMULATOR_CONFIG``: the
  shipped configuration that drives the Kobuki emulator.
- ``run_cli(*args)`` (also the ``cli`` fixture): ``python -m robot_runtime ARGS`` in a subprocess
  from the repository root, output captured as text; ``start_cli(*args)`` starts one without
  waiting (``subprocess.Popen``, output piped) for commands that run until stopped; ``reap(proc)``
  kills what a test started; ``run_python(code)``: ``python -c CODE`` the same way (what a fresh
  interpreter imports).
- ``wait_until_driving(emu, proc)``: wait until a CLI process drives an emulated base (the
  ``kobuki_emulator`` fixture starts the emulators).
- ``KOBUKI_VECTORS``: the byte-exact protocol vectors of ``tests/kobuki_vectors.json``.
- ``run_main(capsys, *argv)``: the CLI's ``main`` in the test's own process, its exit status and
  what it printed.
- ``free_port()``: a TCP port on loopback that nothing listens on.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EMULATOR_CONFIG = ROOT / "configs" / "kobuki-emulator.yaml"
KOBUKI_VECTORS = json.loads((ROOT / "tests" / "kobuki_vectors.json").read_text())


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


def run_main(capsys, *argv) -> tuple[int | str | None, str, str]:
    """Run ``main(ARGV)`` of the CLI in this process: (exit status, stdout, stderr) as ``capsys`` caught them.

    Arguments are passed through ``str``; a ``SystemExit`` (argument errors) gives its code as the status.
    """
    from robot_runtime.cli import main  # here, so importing this module (conftest does) loads no CLI

    capsys.readouterr()
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exit_:
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def free_port() -> int:
    """A loopback TCP port that was free a moment ago (bound, then closed again)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until_driving(emu, proc, timeout_s: float = 60.0) -> None:
    """Wait until a CLI process drives the emulated base; fail the test if it never does or ends first."""
    if not emu.wait_until(lambda: emu.command[0] != 0 or proc.poll() is not None, timeout_s):
        proc.kill()
        pytest.fail(f"the command never drove the base within {timeout_s:g} s")
    if proc.poll() is not None:
        _, err = proc.communicate()
        pytest.fail(f"the command ended before driving (status {proc.returncode}): {err}")
