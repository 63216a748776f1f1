"""Stop signals (SIGINT, SIGTERM, SIGHUP) for everything that drives a base.

``StopSignals`` is entered by the control loop around every run, so no command can forget it:
the first stop signal calls the loop's ``request_stop`` (the loop ends at the next step boundary
and stops the wheels), a second one raises ``SignalAbort`` at once, for a loop stuck in a call.
Entered without a callback (by a command, around the time it spends outside any loop: opening
devices, asking the operator, closing logs) every stop signal raises ``SignalAbort`` at once,
since nothing is moving then. Scopes nest: leaving one puts back the handlers it found and hands
the signals it received to the enclosing scope, so a signal after a loop was stopped by one is
reported as the second.

A stop signal that raises can land anywhere, also in code that cannot pass an exception on (a
finaliser or a weak-reference callback that the garbage collector runs while modules load: Python
prints "Exception ignored" and goes on), so a scope remembers the aborts it raised: a scope entered
later, while such an abort is not on its way out, acts on it at once (raises, or asks its loop to
stop) instead of letting the command run as if nothing had been sent. A signal that lands while an
interrupt is already being handled is noted but raises nothing more, so the one line and status
130 are written whatever else arrives meanwhile.

``SignalAbort`` is a ``KeyboardInterrupt``, so no ``except Exception`` on the way (an observer
shield, a driver's error translation) can swallow it, and the command line maps it to exit
status 130 as it does Ctrl-C. Signal handlers can only be installed from the main thread; a
loop run in another thread is stopped by its owner through ``request_stop``.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class SignalAbort(KeyboardInterrupt):
    """A stop signal that could not wait for the next step boundary."""

    def __init__(self, signal_name: str, second: bool = True) -> None:
        what = "second stop signal" if second else "stop signal"
        super().__init__(f"{what} {signal_name}: aborted at once")
        self.signal_name = signal_name


class StopSignals:
    """Route the stop signals to ``request_stop(signal_name)`` while entered (see the module doc)."""

    def __init__(self, request_stop: Callable[[str], None] | None = None) -> None:
        self.request_stop = request_stop
        self.received: list[str] = []
        #: The signals this scope raised ``SignalAbort`` for and nobody has acted on yet (module doc).
        self.aborted: list[str] = []
        #: Set while the wheels are being stopped: a signal then is noted but must not interrupt it.
        self.shutting_down = False
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        self.received.append(name)
        if self.request_stop is None or (len(self.received) > 1 and not self.shutting_down):
            if _interrupt_on_its_way():
                return  # already stopping: a second exception would only cut that short
            self.aborted.append(name)
            raise SignalAbort(name, second=len(self.received) > 1 or self.request_stop is not None)
        self.request_stop(name)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            lost = _lost_abort()
            if lost is not None and self.request_stop is None:
                raise SignalAbort(lost, second=False)  # nothing installed yet: nothing to undo
            self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
            _scopes.append(self)
            if lost is not None and self.request_stop is not None:  # (without one it raised above)
                self.received.append(lost)
                self.request_stop(lost)
        return self

    def __exit__(self, *exc_info) -> None:
        previous, self._previous = self._previous, {}
        if not previous:
            return
        for s, handler in previous.items():
            # None: the handler was not set from Python; the default is the closest we can restore.
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        _scopes.remove(self)
        if _scopes:
            _scopes[-1].received.extend(self.received)


#: The entered scopes of the main thread, innermost last.
_scopes: list[StopSignals] = []


def _interrupt_on_its_way() -> bool:
    """A ``KeyboardInterrupt`` is being handled right now (an ``except`` or ``finally`` on the stack)."""
    return isinstance(sys.exc_info()[1], KeyboardInterrupt)


def _lost_abort() -> str | None:
    """The signal of an abort an entered scope raised that never ended the command (it was
    swallowed on the way), once: it is acted on now. None when there is none, or while an
    interrupt is still on its way out (then it is being acted on)."""
    if _interrupt_on_its_way():
        return None
    for scope in _scopes:
        if scope.aborted:
            name = scope.aborted[0]
            scope.aborted.clear()
            return name
    return None
