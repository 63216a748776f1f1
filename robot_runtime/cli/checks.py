"""The command line's checks of what the user typed, shared by every command, applied before any work.

- ``OneLineParser``: argparse with usage errors on one line (what is wrong, then where the help
  is) and exit status 2; every subcommand parser inherits it.
- ``integer(...)`` / ``number(...)``: ``type=`` converters with a range, so ``--reps 0``,
  ``--workers -1`` or ``--duration nan`` are usage errors instead of a traceback or a hang.
- ``output_file(...)`` / ``output_dir(...)``: an output path is tried before the computation
  (its folder exists and takes files; an existing file is kept without ``--force``).
- ``outputs(...)``: all output files of a command at once: each as ``output_file``, none an input
  or another output, each locked (one writer per file).
- ``scheduler(...)``: a Dask scheduler address is well formed and something answers there.
- ``memory(...)``: refuse a job whose estimated memory cannot fit in what this machine has.

All these failures are ``ConfigError`` (or argparse's own exit 2): one line, exit status 2.
``written(write, what)`` is the other side: a write that fails after the work (a full disk)
is an ``OutputError``, one line and exit status 1.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import socket

from robot_runtime.core.errors import ConfigError, OutputError
from robot_runtime.core.files import (
    OutputBusyError,
    collision_problem,
    hold_output,
    output_dir_problem,
    output_file_problem,
)

#: The most worker processes ``--workers`` may start on one machine.
MAX_WORKERS = 256
SCHEDULER_CONNECT_TIMEOUT_S = 2.0


class OneLineParser(argparse.ArgumentParser):
    """``ArgumentParser`` whose usage errors are one line: ``PROG: problem (see PROG --help)``."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _bounds_text(lo, hi, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"between {lo:g} and {hi:g}" if not lo_open else f"above {lo:g} and at most {hi:g}"
    if lo is not None:
        return f"above {lo:g}" if lo_open else f"at least {lo:g}"
    return f"at most {hi:g}"


def integer(lo: int | None = None, hi: int | None = None):
    """An argparse ``type``: a whole number (``1e3`` and ``30.0`` are accepted) within [lo, hi]."""

    def convert(text: str) -> int:
        try:
            value = float(text) if any(c in text for c in ".eE") else int(text, 0)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if isinstance(value, float):
            if not (math.isfinite(value) and value.is_integer()):
                raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
            value = int(value)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(
                f"{text} is out of range: give a whole number {_bounds_text(lo, hi, False)}"
            )
        return value

    convert.__name__ = "integer"  # argparse names the type in some messages
    return convert


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False):
    """An argparse ``type``: a finite number within [lo, hi] (or (lo, hi] with ``lo_open``)."""

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number")
        if (lo is not None and (value < lo or (lo_open and value == lo))) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{text} is out of range: give a number {_bounds_text(lo, hi, lo_open)}")
        return value

    convert.__name__ = "number"
    return convert


#: Seeds of every command: what numpy's SeedSequence takes, and what fits in a result file.
seed = integer(0)


def start_pose(text: str) -> tuple[float, float, float]:
    """An argparse ``type``: ``X,Y,HEADING_DEG``, three finite numbers."""
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y,HEADING_DEG (three numbers, metres and degrees)")
    return values


def output_file(path, option: str, *, force: bool = False) -> None:
    """Refuse an output file that cannot be written, or that exists and ``force`` is off."""
    if path is None:
        return
    problem = output_file_problem(path, force=force)
    if problem:
        raise ConfigError(problem, key=option)


def outputs(files: dict, *, force: bool = False, inputs: dict | None = None) -> None:
    """Every output file of one command, before any work: each can be written (``output_file``),
    none is one of ``inputs`` or another output, and each is locked for this process, so a second
    command writing the same file is refused (one line, exit status 2) instead of mixing into it.

    ``files`` maps each output's option (``--log``, ``--log's sidecar``) to its path (None: not
    given); ``inputs`` maps what each input is (``the configuration file``) to its path.
    """
    for option, path in files.items():
        output_file(path, option, force=force)
    problem = collision_problem(files, inputs)
    if problem:
        raise ConfigError(problem)
    for option, path in files.items():
        if path is not None and os.path.realpath(path) != os.devnull:
            try:
                hold_output(path)
            except OutputBusyError as err:
                raise ConfigError(str(err), key=option) from None


def output_dir(path, option: str) -> None:
    """Refuse an output folder that cannot be created or written to."""
    if path is None:
        return
    problem = output_dir_problem(path)
    if problem:
        raise ConfigError(problem, key=option)


_ADDRESS = re.compile(r"^(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[^\]]+\]|[^:/\[\]]+):(?P<port>\d{1,5})/?$")


def scheduler(address: str | None, workers: int) -> None:
    """``--scheduler`` must be ``tcp://HOST:PORT`` (or ``HOST:PORT``) with something listening there."""
    if address is None:
        return
    if workers:
        raise ConfigError("give --workers N (a local cluster) or --scheduler ADDRESS, not both", key="--scheduler")
    m = _ADDRESS.match(address.strip())
    hint = "expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786"
    if not m or (m["scheme"] or "tcp") not in ("tcp", "tls") or not 0 < int(m["port"]) < 65536:
        raise ConfigError(f"{address!r} is not a scheduler address; {hint}", key="--scheduler")
    host = m["host"].strip("[]")
    try:
        with socket.create_connection((host, int(m["port"])), timeout=SCHEDULER_CONNECT_TIMEOUT_S):
            pass
    except OSError as err:
        why = "no answer" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        raise ConfigError(
            f"no Dask scheduler at {address} ({why}); start one with: dask scheduler, or drop --scheduler to run here",
            key="--scheduler",
        ) from None


def numba_threads() -> None:
    """``NUMBA_NUM_THREADS``, when set, must be a whole number from 1: Numba fails deep inside the
    first compiled call on 0 (and ignores other text silently)."""
    value = os.environ.get("NUMBA_NUM_THREADS")
    if value is None:
        return
    text = value.strip()
    if not text.isdigit() or int(text) < 1:
        raise ConfigError(
            f"the environment sets NUMBA_NUM_THREADS={value!r}: give a whole number of threads from 1 "
            "(at most this machine's cores), or unset it"
        )


def available_memory_bytes() -> int | None:
    """What this process may still allocate: the smaller of free RAM and its cgroup's limit."""
    found = []
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
                    break
    except OSError:
        pass
    for path, used in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        try:
            with open(path, encoding="ascii") as fh:
                limit = fh.read().strip()
            if limit.isdigit() and int(limit) < 1 << 60:
                with open(used, encoding="ascii") as fh:
                    found.append(int(limit) - int(fh.read().strip()))
            break
        except (OSError, ValueError):
            continue
    if not found and hasattr(os, "sysconf"):
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError):
            pass
    return min(found) if found else None


def _gb(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9)):
        if n >= scale / 10:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 1e6:.3g} MB"


def memory(estimate_bytes: float, what: str, hint: str) -> None:
    """Refuse ``what`` when its estimated memory is more than this machine has available."""
    available = available_memory_bytes()
    if available is None or estimate_bytes <= available:
        return
    raise ConfigError(
        f"{what} needs about {_gb(estimate_bytes)} of memory, but only {_gb(available)} is available here; {hint}"
    )


def written(write, what: str, path=None):
    """``write()``'s result; an ``OSError`` (disk full, folder removed) becomes an ``OutputError``
    naming ``what``, so a failed output is one line and exit status 1, never a traceback or 0.
    ``path``, when given, is the file being written: a failed write removes what it left (an
    empty or cut file must not pass for a result)."""
    try:
        return write()
    except OSError as err:
        kept = ""
        if path is not None and os.path.isfile(path):
            try:
                os.unlink(path)
            except OSError:
                kept = f"; the incomplete {path} could not be removed"
        raise OutputError(f"could not write {what}: {err.strerror or err}{kept}") from None
