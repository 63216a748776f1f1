"""How far a long command is: a bar on a terminal, a line now and then in a log, nothing under ``-q``.

One policy for every long command (``run``, ``nest``, ``trials run``, ``reproduce``, ``swarm``,
``design``): a progress bar (tqdm, on stderr) only when stderr is a terminal, so a log file never
fills with carriage-return updates; where there is no terminal, one progress line (through the log
handler, so a wall-clock run's lines carry the time) every ``LINE_EVERY_S`` seconds of wall time
instead of silence; under ``-q`` neither. ``Lines`` is that timing, shared by both kinds:

- ``bar(total, desc)``: counted work (swarm runs, with the time left on a terminal; ``total`` None
  when it is not known beforehand); ``initial`` is work an earlier, interrupted start had done (not
  in the rate);
- ``RunProgress``: a control-loop observer, in run seconds.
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


class Lines:
    """When the next progress line is due: every ``every_s`` of wall time once ``start`` is called,
    never when ``enabled`` is false (a terminal has a bar, ``-q`` wants silence)."""

    def __init__(self, enabled: bool, every_s: float = LINE_EVERY_S) -> None:
        self.enabled = enabled
        self.every_s = every_s
        self.count = 0
        self._next = math.inf

    def start(self) -> None:
        if self.enabled:
            self._next = time.monotonic() + self.every_s

    def due(self) -> bool:
        """True (and the line counted) when a line is due now."""
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.every_s
        self.count += 1
        return True


class _CountLines:
    """``bar``'s stand-in off a terminal: the tqdm calls a command makes, as a line now and then."""

    def __init__(self, total: int | None, desc: str, unit: str, initial: int, lines: Lines) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.lines = lines
        lines.start()

    def update(self, n: int = 1) -> None:
        self.n += n
        if not self.lines.due():
            return
        if self.total:
            log.info(
                "%s: %d of %d %ss done (%.0f%%)", self.desc, self.n, self.total, self.unit, 100 * self.n / self.total
            )
        else:  # a search whose length depends on its results
            log.info("%s: %d %ss done", self.desc, self.n, self.unit)

    def set_description(self, desc: str) -> None:
        self.desc = desc

    @staticmethod
    def write(line: str) -> None:
        print(line)  # what tqdm.write does: the line on stdout

    def close(self) -> None:
        pass


def bar(
    total: int | None,
    desc: str,
    unit: str = "run",
    initial: int = 0,
    *,
    terminal: bool | None = None,
    line_every_s: float = LINE_EVERY_S,
):
    """Progress of counted work: a tqdm bar on a terminal, else a line every ``line_every_s`` (see the module doc)."""
    terminal = on_terminal() if terminal is None else terminal
    if not terminal:
        return _CountLines(total, desc, unit, initial, Lines(logs.progress_allowed(), line_every_s))
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, initial=initial, leave=False)


class RunProgress(RunObserver):
    """Progress of one control-loop run of ``duration_s`` on the ``clock`` ("sim" or "wall").

    On a terminal: a bar in run seconds for a run of at least ``BAR_FROM_S[clock]``. Elsewhere: a
    line every ``line_every_s`` of wall time, so a 600 s run in a log says how far it is ten times.
    """

    def __init__(
        self,
        duration_s: float,
        clock: str,
        *,
        terminal: bool | None = None,
        line_every_s: float = LINE_EVERY_S,
        check_every_steps: int = 40,
    ) -> None:
        self.duration_s = duration_s
        self.terminal = on_terminal() if terminal is None else terminal
        self.use_bar = self.terminal and duration_s >= BAR_FROM_S.get(clock, 0.0)
        self.use_lines = not self.terminal and logs.progress_allowed()
        self.line_every_s = line_every_s
        self.check_every = max(1, check_every_steps)
        self._lines = Lines(self.use_lines, line_every_s)
        self._bar: tqdm[Never] | None = None  # no iterable: advanced by hand
        self._shown = 0.0
        self._name = ""

    @property
    def lines(self) -> int:
        """How many progress lines were written."""
        return self._lines.count

    def on_start(self, info: RunInfo) -> None:
        self._name = info.robot_name
        if self.use_bar:
            from tqdm import tqdm

            fmt = "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]"
            self._bar = tqdm(total=round(self.duration_s, 3), desc=info.robot_name, leave=False, bar_format=fmt)
        self._lines.start()

    def on_step(self, record: StepRecord) -> None:
        if record.step % self.check_every:
            return
        if self._bar is not None:
            self._bar.update(record.time_s - self._shown)
            self._shown = record.time_s
        if self._lines.due():
            share = record.time_s / self.duration_s if self.duration_s > 0 else 0.0
            log.info(
                "%s: %.0f s of %.0f s (%.0f%%), %d loop overruns so far",
                self._name,
                record.time_s,
                self.duration_s,
                100 * share,
                record.overruns,
            )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
