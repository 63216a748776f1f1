"""How far a long command is: a bar on a terminal, a line now and then in a log, nothing under ``-q``.

One policy for every command: a progress bar (tqdm, on stderr) only when stderr is a terminal, so
a log file never fills with carriage-return updates; where there is no terminal, a long run
writes one progress line (through the log handler, so a wall-clock run's lines carry the time)
every ``LINE_EVERY_S`` seconds of wall time instead of staying silent.

- ``bar(total, desc)``: a tqdm bar for counted work (swarm runs, with the time left), disabled off
  a terminal; ``initial`` is work an earlier, interrupted start had done (not in the rate);
- ``RunProgress``: a control-loop observer for ``run`` and ``nest``.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from typing import TYPE_CHECKING, Never

from robot_runtime.app.records import RunInfo, RunObserver, StepRecord
from robot_runtime.cli import logs

if TYPE_CHECKING:
    from tqdm import tqdm

log = logging.getLogger(logs.PROGRESS)

#: Wall-time seconds between two progress lines of a run without a terminal.
LINE_EVERY_S = 60.0
#: Shortest run that gets a bar on a terminal: simulated runs are fast, wall-clock ones are not.
BAR_FROM_S = {"sim": 300.0, "wall": 10.0}


def on_terminal() -> bool:
    return sys.stderr.isatty() and logs.progress_allowed()


def bar(total: int, desc: str, unit: str = "run", initial: int = 0):
    """A tqdm bar on stderr, disabled (it then draws nothing) when stderr is not a terminal or under -q."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, initial=initial, leave=False, disable=not on_terminal())


class RunProgress(RunObserver):
    """Progress of one control-loop run of ``duration_s`` on the ``clock`` ("sim" or "wall").

    On a terminal: a bar in run seconds for a run of at least ``BAR_FROM_S[clock]``. Elsewhere: a
    line every ``line_every_s`` of wall time, so a 600 s run in a log says how far it is ten times.
    """

    def __init__(self, duration_s: float, clock: str, *, terminal: bool | None = None,
                 line_every_s: float = LINE_EVERY_S, check_every_steps: int = 40) -> None:
        self.duration_s = duration_s
        self.terminal = on_terminal() if terminal is None else terminal
        self.use_bar = self.terminal and duration_s >= BAR_FROM_S.get(clock, 0.0)
        self.use_lines = not self.terminal and logs.progress_allowed()
        self.line_every_s = line_every_s
        self.check_every = max(1, check_every_steps)
        self.lines = 0
        self._bar: tqdm[Never] | None = None  # no iterable: advanced by hand
        self._shown = 0.0
        self._name = ""
        self._next_line = math.inf

    def on_start(self, info: RunInfo) -> None:
        self._name = info.robot_name
        if self.use_bar:
            from tqdm import tqdm

            fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]"
            self._bar = tqdm(total=round(self.duration_s, 3), desc=info.robot_name, leave=False, bar_format=fmt)
        if self.use_lines:
            self._next_line = time.monotonic() + self.line_every_s

    def on_step(self, record: StepRecord) -> None:
        if record.step % self.check_every:
            return
        if self._bar is not None:
            self._bar.update(record.time_s - self._shown)
            self._shown = record.time_s
        now = time.monotonic()
        if now >= self._next_line:
            self._next_line = now + self.line_every_s
            self.lines += 1
            share = record.time_s / self.duration_s if self.duration_s > 0 else 0.0
            log.info("%s: %.0f s of %.0f s (%.0f%%), %d loop overruns so far", self._name, record.time_s,
                     self.duration_s, 100 * share, record.overruns)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
