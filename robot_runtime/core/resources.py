"""The files the package ships (configurations, experiments, the udev rule, examples), found wherever it is installed.

They live in ``robot_runtime/configs`` (in the repository a link to the top-level ``configs/``;
in a wheel a real folder) and are found with ``importlib.resources``, so every command works from
any directory after ``pip install``. Names resolve here once for every command:

- ``config_path("turtlebot2")`` -> the shipped ``turtlebot2.yaml``; a path (anything with a
  suffix or a directory part, or a file of that name here) stays the user's own file;
- ``experiment_path("containment")`` -> the shipped experiment file, the same way.

``robot-runtime config init`` copies these files out for editing.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

#: The shipped runtime configurations, by name (``NAME.yaml``).
CONFIG_NAMES = ("sim", "turtlebot2", "nest", "kobuki-emulator")
#: The shipped experiment files, by name (``experiments/NAME.yaml``).
EXPERIMENT_NAMES = ("containment", "heatmap", "search-stationary", "search-moving", "hardware-arena")
#: The shipped examples (``robot_runtime/examples``; ``config init examples`` copies them out).
EXAMPLE_FILES = ("swarm_study.py", "custom_observer.py", "containment_study.ipynb")
#: The udev rule that names a Kobuki base /dev/kobuki with a 1 ms FTDI latency.
UDEV_RULE = "99-kobuki.rules"


def shipped_dir() -> Path:
    """The folder of the shipped files, as a real path (the package is installed as plain files)."""
    return _real_path(resources.files("robot_runtime") / "configs")


def _real_path(folder: object) -> Path:
    # A wheel installs unpacked, so this is a file-system path; a zipped install is not supported.
    if not isinstance(folder, os.PathLike):
        raise TypeError(f"the package's files are not on the file system ({folder!r}): install it unpacked")
    return Path(os.fspath(folder))


def shipped_file(*parts: str) -> Path:
    """One shipped file, e.g. ``shipped_file("sim.yaml")`` or ``shipped_file("experiments", "heatmap.yaml")``."""
    return shipped_dir().joinpath(*parts)


def shipped_example(name: str) -> Path:
    """One shipped example script or notebook."""
    return _real_path(resources.files("robot_runtime") / "examples") / name


def _is_name(text: str) -> bool:
    """A bare name (``turtlebot2``), not a path the user gave (``my.yaml``, ``configs/x``, an existing file)."""
    path = Path(text)
    return not path.suffix and len(path.parts) == 1 and not path.is_file()


def config_path(name_or_path: str | Path | None) -> Path:
    """The configuration file a ``--config`` value means (None: the shipped ``sim.yaml``)."""
    if name_or_path is None:
        return shipped_file("sim.yaml")
    text = str(name_or_path)
    return shipped_file(f"{text}.yaml") if text in CONFIG_NAMES and _is_name(text) else Path(text)


def experiment_path(name_or_path: str | Path) -> Path:
    """The experiment file a ``reproduce`` argument means: a shipped name or the user's file."""
    text = str(name_or_path)
    return shipped_file("experiments", f"{text}.yaml") if _is_name(text) else Path(text)
