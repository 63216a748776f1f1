"""Clocks for the control loop: a wall clock that sleeps to each deadline, a simulated one that jumps.

The loop asks ``now()`` and ``sleep_until(deadline)``; nothing else in the runtime reads time.
Deadlines are absolute (start + k * dt), so sleeping never accumulates drift; a deadline that
has already passed counts as an overrun and the loop carries on at the next one.
"""

from __future__ import annotations

import abc
import time
from collections.abc import Callable


class Clock(abc.ABC):
    """Time source of the control loop, in seconds since the clock started."""

    #: True when time only moves because the loop says so (simulation faster than real time).
    simulated = False

    def __init__(self) -> None:
        self.overruns = 0
        self.worst_lateness_s = 0.0

    @abc.abstractmethod
    def now(self) -> float: ...

    @abc.abstractmethod
    def sleep_until(self, deadline_s: float) -> None: ...


class SimClock(Clock):
    """Simulated time: ``sleep_until`` jumps straight to the deadline, so an hour takes no time."""

    simulated = True

    def __init__(self, start_s: float = 0.0) -> None:
        super().__init__()
        self._t = float(start_s)

    def now(self) -> float:
        return self._t

    def sleep_until(self, deadline_s: float) -> None:
        self._t = max(self._t, float(deadline_s))

    def advance(self, seconds: float) -> None:
        self._t += float(seconds)


class WallClock(Clock):
    """Real time from ``time.monotonic``; counts deadlines missed by more than ``tolerance_s``."""

    def __init__(self, tolerance_s: float = 0.005) -> None:
        super().__init__()
        self._t0 = time.monotonic()
        self.tolerance_s = tolerance_s

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, deadline_s: float) -> None:
        lateness = self.now() - deadline_s
        if lateness > self.tolerance_s:
            self.overruns += 1
            self.worst_lateness_s = max(self.worst_lateness_s, lateness)
            return
        # Sleep in short slices so a signal handler that raises is seen promptly.
        while (left := deadline_s - self.now()) > 0:
            time.sleep(min(left, 0.05))


def wait_until(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.005) -> bool:
    """Poll ``predicate`` on the monotonic clock until it holds or ``timeout_s`` passes; its last value.

    For watching another thread or process (an emulator, a child command), never for the control
    loop's own timing, which sleeps to deadlines.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()
