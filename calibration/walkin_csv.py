"""The CSV file of one walk-in run: what ``calibrate record`` writes and ``calibrate fit`` reads.

Format (plain text, one file per run)::

    # robot-runtime walk-in run
    # date: 2026-05-01T10:12:03+00:00
    # software: robot-runtime 0.1.0 (git 1a0cdfc2a7b4)
    # command: robot-runtime calibrate record --reps 5 --out walkin
    # config: configs/sim.yaml
    # base: sim
    # microphone: sim
    # start_distance_m: 15
    # speed_m_s: 0.1
    # run: 1 of 5
    time_s,distance_m,level
    0.000,15.0000,52.31
    ...
    # stopped: min_distance

Lines starting with ``#`` are ``key: value`` metadata and may appear anywhere (the stop reason is
written last, once it is known). The one column header line is required before the first data
row; every data row has three finite numbers: time in seconds since the run started, distance
to the speaker in metres, raw microphone level (linear units, not dB). The reader names the file
and the line of the first malformed row.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_runtime.calibration.errors import CalibrationError
from robot_runtime.core.errors import InputError, OutputError
from robot_runtime.core.files import read_limited

COLUMNS = ("time_s", "distance_m", "level")
#: The largest walk-in file read (a 40 Hz run of 15 m at 0.1 m/s is about 150 kB).
MAX_WALKIN_BYTES = 64 << 20
TITLE = "robot-runtime walk-in run"
#: No sound model is fitted over more than this: a larger distance is a unit mix-up or a broken file.
MAX_DISTANCE_M = 1000.0


@dataclass(frozen=True)
class WalkinRun:
    path: str
    metadata: dict = field(default_factory=dict)
    time_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    distance_m: np.ndarray = field(default_factory=lambda: np.empty(0))
    level: np.ndarray = field(default_factory=lambda: np.empty(0))

    def __len__(self) -> int:
        return int(self.level.size)


class WalkinWriter:
    """Writes one run; rows are flushed as they come so an interrupted run keeps its data.

    A write error raises ``OutputError`` from the row that failed, which ends the walk-in (the
    loop stops the wheels) and the command with exit status 1.
    """

    def __init__(self, path, metadata: dict, flush_every: int = 40) -> None:
        self.path = Path(path)
        self.rows = 0
        self.flushed_rows = 0  # rows known to be in the file (at the last successful flush)
        self._flush_every = flush_every
        with self._failing("the header"):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "w", encoding="utf-8", newline="\n")  # noqa: SIM115 - closed in close()
            self._file.write(f"# {TITLE}\n")
            for key, value in metadata.items():
                self.comment(key, value)
            self._file.write(",".join(COLUMNS) + "\n")

    @contextlib.contextmanager
    def _failing(self, what: str):
        """A write error (a full disk, a removed stick) is an ``OutputError`` that stops the run:
        a walk-in whose rows cannot be kept is not worth driving."""
        try:
            yield
        except OSError as err:
            raise OutputError(
                f"could not write {what} of the walk-in file {self.path} ({err.strerror or err}); "
                f"it holds at most the first {self.flushed_rows} of {self.rows} rows"
            ) from None

    def comment(self, key: str, value) -> None:
        text = " ".join(str(value).split())  # one line, whatever the value
        self._file.write(f"# {key}: {text}\n")

    def write(self, time_s: float, distance_m: float, level: float) -> None:
        with self._failing(f"row {self.rows + 1}"):
            self._file.write(f"{time_s:.3f},{distance_m:.4f},{level:.6g}\n")
            if (self.rows + 1) % self._flush_every == 0:
                self._file.flush()
                self.flushed_rows = self.rows + 1
        self.rows += 1

    def close(self, **trailer) -> None:
        if self._file.closed:
            return
        try:
            with self._failing("the end"):
                for key, value in trailer.items():
                    self.comment(key, value)
                self._file.close()
        finally:
            if not self._file.closed:
                with contextlib.suppress(OSError):
                    self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_walkin(path) -> WalkinRun:
    """Read one run; ``CalibrationError`` names the file and line of malformed input."""
    p = Path(path)
    try:
        text = read_limited(p, "walk-in file", MAX_WALKIN_BYTES).decode("utf-8")
    except InputError as err:  # missing, a folder, a device, too large
        raise CalibrationError(str(err)) from None
    except UnicodeDecodeError as err:
        raise CalibrationError(f"{p}: cannot read the walk-in file ({err})") from None
    metadata: dict = {}
    rows: list[tuple[float, float, float]] = []
    header_seen = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        where = f"{p}, line {lineno}"
        if line.startswith("#"):
            key, sep, value = line[1:].partition(":")
            if sep and key.strip():
                metadata[key.strip()] = value.strip()
            continue
        fields = [f.strip() for f in line.split(",")]
        if not header_seen:
            if tuple(fields) != COLUMNS:
                raise CalibrationError(
                    f"{where}: expected the column header {','.join(COLUMNS)!r}, "
                    f"got {line[:60]!r} (is this a walk-in CSV from calibrate record?)"
                )
            header_seen = True
            continue
        rows.append(_data_row(fields, line, where))
    if not header_seen:
        raise CalibrationError(f"{p}: no column header {','.join(COLUMNS)!r}: not a walk-in CSV (or an empty file)")
    arr = np.array(rows, float).reshape(-1, 3)
    return WalkinRun(path=str(p), metadata=metadata, time_s=arr[:, 0], distance_m=arr[:, 1], level=arr[:, 2])


def _data_row(fields: list[str], line: str, where: str) -> tuple[float, float, float]:
    """One data line's (time, distance, level), each a finite number, the distance a plausible one."""
    if len(fields) != len(COLUMNS):
        raise CalibrationError(
            f"{where}: expected {len(COLUMNS)} values ({','.join(COLUMNS)}), got {len(fields)}: {line[:60]!r}"
        )
    values = [_number(name, f, where) for name, f in zip(COLUMNS, fields, strict=True)]
    if values[1] < 0:
        raise CalibrationError(f"{where}: distance_m {fields[1]} is negative")
    if values[1] > MAX_DISTANCE_M:
        raise CalibrationError(
            f"{where}: distance_m {fields[1][:20]} is beyond {MAX_DISTANCE_M:g} m: a walk-in "
            "covers metres to tens of metres (is the column in millimetres?)"
        )
    return values[0], values[1], values[2]


def _number(name: str, f: str, where: str) -> float:
    try:
        if "_" in f:  # float() takes 1_000; no tool writes it, and a CSV reader elsewhere would not
            raise ValueError
        v = float(f)
    except ValueError:
        raise CalibrationError(f"{where}: {name} {f!r} is not a number") from None
    if not math.isfinite(v):
        raise CalibrationError(f"{where}: {name} {f!r} is not a finite number")
    return v


def read_walkins(paths) -> list[WalkinRun]:
    paths = list(paths)
    if not paths:
        raise CalibrationError("no walk-in files given: pass the CSV files written by calibrate record")
    return [read_walkin(p) for p in paths]
