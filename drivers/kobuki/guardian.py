"""The Kobuki guardian: a separate process that stops the wheels when the runtime dies or freezes.

The firmware keeps its last velocity command forever, and the driver's own dead-man timer is a
thread of the runtime, so it dies (or freezes) with it. The driver (``guardian_client``) starts
this process when it opens the base, in a session of its own, so a Ctrl-C or a kill of the
runtime's process group does not reach it. It is joined to the runtime by one Unix socket pair:

- runtime -> guardian: ``h`` heartbeat (the driver's reader thread, every ``beat_s``); ``p`` with
  the port's file descriptor attached (at start and after every reconnect: the guardian writes
  on the runtime's own open port, so no second open and no fight over the exclusive lock);
  ``d`` drop the port (it vanished); ``q`` the driver is closing normally: leave without a word.
- guardian -> runtime: ``a`` alive (every ``beat_s``); ``t`` it stopped the wheels, followed by
  one ``s`` per stop frame written.

End of file (the runtime is gone: killed, crashed) or no heartbeat for ``dead_man_s`` (frozen:
SIGSTOP, the GIL held by a stuck extension) makes it write the stop frame ``repeats`` times and
log one line to stderr (the system log if stderr is gone). After end of file it exits; after a
freeze it stays and watches again once heartbeats return. While heartbeats arrive it never
writes to the port. SIGTERM, SIGINT or SIGHUP sent to the guardian itself stop the wheels too
before it leaves (the runtime then ends its run: it will not drive unguarded).

Run by the driver as ``python -m robot_runtime.drivers.kobuki.guardian SETTINGS_JSON``; the
settings are ``GuardianSettings`` as JSON (no argument parser: only the command line has one).
``Watch`` is the pure decision part, tested with plain times.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from types import FrameType

HEARTBEAT, PORT, DROP_PORT, QUIT = b"h", b"p", b"d", b"q"
ALIVE, TRIPPED, STOP_FRAME_WRITTEN = b"a", b"t", b"s"


@dataclass(frozen=True)
class GuardianSettings:
    socket_fd: int  # the guardian's end of the socket pair, as inherited
    dead_man_s: float  # no heartbeat for this long: stop the wheels
    beat_s: float  # how often each side says it is alive
    stop_frame_hex: str  # the bytes of one stop command (the driver's codec made them)
    repeats: int  # how many times the stop frame is written
    repeat_gap_s: float  # pause between two stop frames
    port: str  # the port's name, for the log line
    runtime_pid: int

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> GuardianSettings:
        return cls(**json.loads(text))


class Watch:
    """When to stop the wheels, from the bytes heard and the time; no I/O."""

    def __init__(self, dead_man_s: float, beat_s: float, now: float) -> None:
        self.dead_man_s = dead_man_s
        self.beat_s = beat_s
        self.last_beat = now
        self.next_alive = now
        self.tripped = False
        self.quit = False

    def heard(self, data: bytes, now: float) -> list[bytes]:
        """Take the runtime's bytes; returns the commands other than heartbeats, in order."""
        commands = []
        for i in range(len(data)):
            byte = data[i : i + 1]
            if byte == HEARTBEAT:
                self.last_beat = now
                self.tripped = False  # the runtime is back: watch it again
            elif byte == QUIT:
                self.quit = True
                commands.append(byte)
            elif byte in (PORT, DROP_PORT):
                commands.append(byte)
        return commands

    def silent_for(self, now: float) -> float:
        return now - self.last_beat

    def trip_due(self, now: float) -> bool:
        return not self.tripped and self.silent_for(now) > self.dead_man_s

    def alive_due(self, now: float) -> bool:
        return now >= self.next_alive

    def said_alive(self, now: float) -> None:
        self.next_alive = now + self.beat_s

    def next_wake(self, now: float) -> float:
        """The latest time to look again: the next alive tick or the trip deadline, whichever first."""
        wake = self.next_alive
        if not self.tripped:
            wake = min(wake, self.last_beat + self.dead_man_s + 1e-3)
        return max(now, wake)


_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


class _Stop(Exception):
    """A stop signal sent to the guardian itself."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    raise _Stop(signum)


class Guardian:
    """The process's state: the socket, the port it may write to, and what it has written."""

    def __init__(self, settings: GuardianSettings, clock: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings
        self.clock = clock
        self.sock = socket.socket(fileno=settings.socket_fd)
        self.port_fd: int | None = None
        self.stop_frame = bytes.fromhex(settings.stop_frame_hex)
        self.watch = Watch(settings.dead_man_s, settings.beat_s, clock())

    def serve(self, first_port_timeout_s: float = 10.0) -> int:
        """Watch until the runtime leaves; returns the exit status (0: left cleanly or stopped it)."""
        for s in _SIGNALS:
            signal.signal(s, _on_signal)
        try:
            # Not a word before it holds the port: the runtime takes the first "alive" as "guarded".
            ready, _, _ = select.select([self.sock], [], [], first_port_timeout_s)
            if not ready or not self._receive(self.clock()) or self.port_fd is None:
                _log("robot-runtime kobuki guardian: the runtime did not hand over its port; leaving")
                return 2
            while True:
                now = self.clock()
                timeout = self.watch.next_wake(now) - now
                ready, _, _ = select.select([self.sock], [], [], timeout)
                now = self.clock()
                if ready and not self._receive(now):
                    self._stop_wheels(f"the runtime (pid {self.settings.runtime_pid}) is gone")
                    return 0
                if self.watch.quit:
                    return 0
                if self.watch.trip_due(now):
                    silent = self.watch.silent_for(now)
                    written = self._stop_wheels(
                        f"no heartbeat from the runtime (pid {self.settings.runtime_pid}) for {silent:.2f} s (frozen?)"
                    )
                    self.watch.tripped = True
                    self._tell(TRIPPED + STOP_FRAME_WRITTEN * written)
                if self.watch.alive_due(now):
                    self.watch.said_alive(now)
                    if not self._tell(ALIVE):
                        self._stop_wheels(f"the runtime (pid {self.settings.runtime_pid}) is gone")
                        return 0
        except _Stop as stop:
            signum: int = stop.args[0]
            for s in _SIGNALS:
                signal.signal(s, signal.SIG_IGN)  # a second signal must not cut the stop short
            self._stop_wheels(f"{signal.Signals(signum).name} received")
            # Then die of it, as a signalled process does: the runtime reports "killed by SIGTERM".
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return 128 + signum

    def _receive(self, now: float) -> bool:
        """Read what the runtime sent; False at end of file (the runtime is gone)."""
        try:
            data, fds, _, _ = socket.recv_fds(self.sock, 4096, 4)
        except BlockingIOError:
            return True
        except OSError:
            return False
        for command in self.watch.heard(data, now):
            if command == DROP_PORT:
                self._set_port(None)
        if fds:
            for extra in fds[:-1]:
                os.close(extra)
            self._set_port(fds[-1])
        return bool(data)

    def _set_port(self, fd: int | None) -> None:
        if self.port_fd is not None:
            try:
                os.close(self.port_fd)
            except OSError:
                pass
        self.port_fd = fd

    def _tell(self, message: bytes) -> bool:
        """Send to the runtime; False once it cannot hear any more."""
        try:
            self.sock.send(message, socket.MSG_DONTWAIT)
        except BlockingIOError:
            pass  # the runtime is not reading (frozen): it is told when it reads again, or not at all
        except OSError:
            return False
        return True

    def _stop_wheels(self, why: str) -> int:
        """Write the stop frame ``repeats`` times; log one line; returns the frames written."""
        s = self.settings
        written, error = 0, None
        fd = self.port_fd
        if fd is None:
            error = "no port (the base was unplugged)"
        for k in range(s.repeats if fd is not None else 0):
            if k:
                time.sleep(s.repeat_gap_s)
            try:
                if fd is not None and _write_all(fd, self.stop_frame):
                    written += 1
            except OSError as err:
                error = err.strerror or str(err)
                break
        outcome = f"wrote {written} stop frame{'s' if written != 1 else ''} to {s.port}"
        if error:
            outcome += f" ({error})"
        _log(f"robot-runtime kobuki guardian: {why}: {outcome}")
        return written


def _write_all(fd: int, data: bytes, timeout_s: float = 0.1) -> bool:
    """Write ``data`` whole on a possibly non-blocking port; False if it would not go in time."""
    deadline = time.monotonic() + timeout_s
    done = 0
    while done < len(data):
        try:
            done += os.write(fd, data[done:])
        except BlockingIOError:
            if time.monotonic() > deadline:
                return False
            select.select([], [fd], [], 0.01)
    return True


def _log(line: str) -> None:
    try:
        os.write(2, (line + "\n").encode())
    except OSError:
        import syslog  # stderr is gone with the runtime's terminal: the system log keeps the line

        syslog.syslog(syslog.LOG_WARNING, line)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        _log("robot-runtime kobuki guardian: started by the Kobuki driver only (one settings argument)")
        return 2
    return Guardian(GuardianSettings.from_json(argv[0])).serve()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
