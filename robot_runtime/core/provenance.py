"""Provenance: how an output was made, as one JSON-ready mapping that every output carries.

``collect`` gathers the package version, the git commit (only when the package runs from a
checkout of this repository, with a ``dirty`` flag for uncommitted changes), the seed, the
repetitions, the fully resolved configuration, the command line, the start time (UTC) and the
machine (CPU model, logical cores, OS, Python and the numeric libraries' versions). JSON outputs
embed it as a ``provenance`` object (``write_json``); CSV outputs get it in a sidecar ``NAME.meta.json``
(``write_sidecar``) so plain ``pandas.read_csv`` still reads the table.

Nothing here raises for a missing fact: an unknown value is ``None`` (no git, no /proc).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # robot_runtime/
DISTRIBUTION = "robot-runtime"
SCHEMA = 1  # bump when a key changes meaning
_LIBRARIES = ("numpy", "scipy", "numba", "matplotlib")


def package_version() -> str | None:
    try:
        return metadata.version(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        from robot_runtime import __version__

        return __version__


def git_commit(root: Path | None = None) -> dict[str, Any] | None:
    """{"commit", "dirty"} when ``root`` (default: the package's parent) is a git checkout's top."""
    top = (root or PACKAGE_ROOT.parent).resolve()
    if not (top / ".git").exists():  # an installed copy, or a tree exported without git
        return None

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", "-C", str(top), *args], capture_output=True, text=True, timeout=5)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if not commit:
        return None
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def cpu_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.lower().startswith(("model name", "hardware", "cpu model")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def machine() -> dict[str, Any]:
    libraries: dict[str, str | None] = {}
    for name in _LIBRARIES:
        try:
            libraries[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libraries[name] = None
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "libraries": libraries,
    }


def command_line(argv: list[str] | None = None) -> list[str]:
    """The command as typed, without the machine's paths (``robot-runtime ...`` or ``python -m ...``)."""
    argv = list(sys.argv if argv is None else argv)
    if not argv:
        return []
    first = Path(argv[0]).name
    if first == "__main__.py" and Path(argv[0]).parent.name == "robot_runtime":
        head = ["python", "-m", "robot_runtime"]
    else:
        head = [first]
    return [*head, *argv[1:]]


def portable_source(source: str | Path | None) -> str | None:
    """Where a configuration came from, without this machine's paths: a shipped file as
    ``shipped:NAME`` (``shipped:sim.yaml``, ``shipped:experiments/heatmap.yaml``), anything else
    relative to the working directory; labels that are no path (``(mapping)``) stay as they are."""
    if source is None:
        return None
    text = str(source)
    if text.startswith("("):
        return text
    from robot_runtime.core import resources

    path = Path(text)
    try:
        full = path.resolve()
        return f"shipped:{full.relative_to(resources.shipped_dir().resolve()).as_posix()}"
    except (OSError, ValueError):
        pass
    if not path.is_absolute():
        return path.as_posix()
    try:
        return Path(os.path.relpath(full, Path.cwd())).as_posix()
    except (OSError, ValueError):  # another drive, or no working directory
        return path.name


def portable_config(data: Any) -> Any:
    """``data`` with every ``source`` entry made portable (``portable_source``), at any depth."""
    if isinstance(data, dict):
        return {
            k: portable_source(v) if k == "source" and isinstance(v, str | Path) else portable_config(v)
            for k, v in data.items()
        }
    if isinstance(data, list | tuple):
        return [portable_config(v) for v in data]
    return data


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def json_safe(value: Any) -> Any:
    """Plain JSON data: dataclasses become mappings, tuples lists, NaN and infinity None, numpy
    scalars and arrays numbers and lists, paths text (every JSON output and ``--json`` use it)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: json_safe(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy arrays and scalars
        return json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def collect(
    *,
    seed: int | None = None,
    reps: int | None = None,
    config: Any = None,
    command: list[str] | None = None,
    started: str | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The provenance of one output; ``config`` is the resolved configuration (a mapping or a list).

    ``extra`` adds keys of the caller's (the experiment file, the engine, the dpi...).
    """
    out = {
        "schema": SCHEMA,
        "package": DISTRIBUTION,
        "version": package_version(),
        "git": git_commit(),
        "seed": seed,
        "reps": reps,
        "command": command_line(command),
        "started_utc": started or now_utc(),
        "machine": machine(),
    }
    out.update(extra)
    out["config"] = portable_config(json_safe(config))  # no machine paths in a result that is shared
    safe: dict[str, Any] = json_safe(out)
    return safe


def sidecar_path(path: str | Path) -> Path:
    """``run.csv`` -> ``run.meta.json`` (beside the table it describes)."""
    p = Path(path)
    return p.with_name(f"{p.stem}.meta.json")


def write_json(path: str | Path, data: dict[str, Any], provenance: dict[str, Any] | None = None) -> Path:
    """Write a JSON output: ``data`` and, when given, its ``provenance`` last (``json_safe``, indent 1)."""
    path = Path(path)
    doc = data if provenance is None else {**data, "provenance": provenance}
    path.write_text(json.dumps(json_safe(doc), indent=1) + "\n", encoding="utf-8")
    return path


def write_sidecar(path: str | Path, provenance: dict[str, Any], **more: Any) -> Path:
    """Write ``NAME.meta.json`` beside ``path``: ``{"provenance": ..., **more}``; returns its path."""
    meta = sidecar_path(path)
    meta.parent.mkdir(parents=True, exist_ok=True)
    return write_json(meta, {"file": Path(path).name, **more}, provenance)
