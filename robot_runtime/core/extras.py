"""Which optional extra a feature needs, checked before a command does any work.

The base install runs the simulated robot; ``pyproject.toml`` adds the rest as extras. This
table says, for each extra, the import names of the libraries the project's own code imports
from it, and the distribution that provides each (``tests/test_packaging.py`` checks both
against ``pyproject.toml``). ``require(extra, what)`` raises ``MissingDependencyError`` with one
line naming the extra to install, so a command fails at its start instead of half-way (or
silently, as a telemetry recording that never gets written). Nothing is imported to check:
``importlib.util.find_spec`` only looks.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

from robot_runtime.core.errors import MissingDependencyError

#: extra -> the import names the project's code needs from it.
EXTRAS: dict[str, tuple[str, ...]] = {
    "robot": ("serial", "sounddevice", "scipy"),
    "telemetry": ("rerun",),
    "swarm": ("numba", "scipy", "matplotlib"),
    "calibration": ("scipy", "matplotlib"),
    "cluster": ("dask", "distributed"),
}

#: import name -> the distribution to install, where the two differ.
DISTRIBUTIONS = {"serial": "pyserial", "rerun": "rerun-sdk", "distributed": "dask[distributed]"}


def install_command(extra: str) -> str:
    return f"pip install 'robot-runtime[{extra}]'"


def missing(modules: Iterable[str]) -> list[str]:
    """The import names in ``modules`` that cannot be found (nothing is imported)."""
    absent = []
    for name in modules:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a broken parent package, or a module set to None
            found = False
        if not found:
            absent.append(name)
    return absent


def require(extra: str, what: str, modules: Iterable[str] | None = None) -> None:
    """Raise ``MissingDependencyError`` unless ``modules`` (default: all of ``extra``'s) are installed.

    ``what`` names the feature in the message, e.g. ``"run --record"`` or ``"the kobuki backend"``.
    """
    absent = missing(EXTRAS[extra] if modules is None else modules)
    if absent:
        names = ", ".join(DISTRIBUTIONS.get(m, m) for m in absent)
        verb = "is" if len(absent) == 1 else "are"
        raise MissingDependencyError(
            f"{what} needs the {extra!r} extra ({names} {verb} not installed): {install_command(extra)}"
        )
