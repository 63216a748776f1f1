"""The suite's fixtures and hooks: the repository root, the CLI runner, the Kobuki emulator, the markers.

What tests import (``ROOT``, ``run_cli``, ``start_cli``, ``run_python``, ``reap``,
``wait_until_driving``, ``KOBUKI_VECTORS``, ``free_port``) lives in ``tests/support.py``; this file
keeps what pytest finds by name.

- ``repo_root``: the repository root (``tests.support.ROOT``).
- ``cli``: ``run_cli``, for tests that take it as a fixture.
- ``kobuki_emulator(**kwargs)``: starts ``KobukiEmulator``s on pseudo-terminals (linked from the
  test's ``tmp_path``) and closes them after the test.

Markers (declared in ``pyproject.toml``): ``realtime`` for tests that run on the wall clock or
real processes for seconds, ``audio`` for tests that need the sound-server test bed. Tests that
use the ``audio_testbed`` fixture are marked ``audio`` here, and tests that use
``kobuki_emulator`` (a firmware on a pty streaming in real time) ``realtime``, so neither can be
forgotten. The fast loop: ``python -m pytest -m "not realtime and not audio"``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support import ROOT, run_cli

pytest_plugins = ["tests.audio_plugin"]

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


@pytest.fixture
def cli():
    return run_cli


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
