"""The runtime's side of the Kobuki guardian (``guardian``): start it, feed it, watch it, end it.

``GuardianClient`` starts ``python -m robot_runtime.drivers.kobuki.guardian`` in a new session
(``start_new_session``: a Ctrl-C or a SIGKILL of the runtime's process group does not take it
down), hands it the open port's file descriptor over a Unix socket pair, and waits for its first
``alive``. The driver's reader thread then calls ``tick(now)`` on every pass: every ``beat_s``
it sends the heartbeat and reads what the guardian said, returning ``GuardianNews`` (stops it
made) or raising ``GuardianLost`` when the guardian is gone (end of file, a broken socket) or
silent for ``dead_man_s``. ``close()`` says ``q`` (the guardian leaves without writing), waits
for it and kills it if it lingers, so no guardian outlives a clean close.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from robot_runtime.core.errors import DeviceStartError
from robot_runtime.drivers.kobuki import guardian as protocol

_MODULE = "robot_runtime.drivers.kobuki.guardian"
#: The directory ``robot_runtime`` was imported from (a source tree, or site-packages).
_IMPORT_ROOT = Path(__file__).resolve().parents[2]


class GuardianLost(Exception):
    """The guardian died or stopped answering (the message says which)."""


@dataclass(frozen=True)
class GuardianNews:
    """What the guardian reported since the last ``tick``."""

    stops: int = 0  # times it stopped the wheels (the runtime had frozen)
    frames: int = 0  # stop frames it wrote

    def __bool__(self) -> bool:
        return bool(self.stops or self.frames)


def _import_path_env() -> dict[str, str]:
    """The environment for the guardian: a runtime started from a source tree (``python -m
    robot_runtime`` in a checkout) has that tree first on its path, and so must the guardian, so
    both run the same code. An installed package is found without help."""
    env = dict(os.environ)
    if (_IMPORT_ROOT / "pyproject.toml").is_file():
        paths = [str(_IMPORT_ROOT), *[p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]]
        env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    return env


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class GuardianClient:
    """One guardian process watching this runtime on behalf of one open port."""

    def __init__(
        self,
        port_fd: int,
        *,
        port: str,
        stop_frame: bytes,
        dead_man_s: float,
        start_timeout_s: float = 5.0,
        repeats: int = 3,
        repeat_gap_s: float = 0.02,
    ) -> None:
        self.dead_man_s = dead_man_s
        self.beat_s = dead_man_s / 6.0  # the trip time does not depend on it: only how early it may come
        self.port = port
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        settings = protocol.GuardianSettings(
            socket_fd=theirs.fileno(),
            dead_man_s=dead_man_s,
            beat_s=self.beat_s,
            stop_frame_hex=stop_frame.hex(),
            repeats=repeats,
            repeat_gap_s=repeat_gap_s,
            port=port,
            runtime_pid=os.getpid(),
        )
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", _MODULE, settings.to_json()],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                start_new_session=True,
                env=_import_path_env(),
            )
        except OSError as err:
            ours.close()
            raise DeviceStartError(f"cannot start the Kobuki guardian process: {err}") from err
        finally:
            theirs.close()
        self._sock = ours
        self._closed = False
        self.pid = self._proc.pid
        self.stops = 0
        self.frames = 0
        now = time.monotonic()
        self._next_beat = now
        self._last_heard = now
        try:
            self.give_port(port_fd)
            self._wait_ready(start_timeout_s)
        except BaseException:
            self.close()
            raise
        self._sock.setblocking(False)

    def _wait_ready(self, timeout_s: float) -> None:
        self._sock.settimeout(timeout_s)
        try:
            first = self._sock.recv(1)
        except (TimeoutError, OSError):
            first = None
        if first != protocol.ALIVE:
            raise DeviceStartError(
                f"the Kobuki guardian process (pid {self.pid}) did not start within "
                f"{timeout_s:g} s ({_describe_exit(self._proc.poll())}); see its message above"
            )
        self._last_heard = time.monotonic()

    # -- what the driver calls --------------------------------------------------------------

    def give_port(self, port_fd: int) -> None:
        """Hand the guardian (a duplicate of) the open port, at start and after a reconnect."""
        socket.send_fds(self._sock, [protocol.PORT], [port_fd])

    def drop_port(self) -> None:
        """The port vanished: the guardian lets go of its copy (the device may come back)."""
        self._send(protocol.DROP_PORT)

    def tick(self, now: float) -> GuardianNews:
        """Every ``beat_s``: send the heartbeat and read the guardian's news; raises ``GuardianLost``.

        Between beats it costs nothing (the reader thread calls it on every pass)."""
        if now < self._next_beat:
            return GuardianNews()
        self._next_beat = now + self.beat_s
        self._send(protocol.HEARTBEAT)
        news = self._read(now)
        if now - self._last_heard > self.dead_man_s:
            raise GuardianLost(
                f"the Kobuki guardian (pid {self.pid}) has not answered for {now - self._last_heard:.2f} s"
            )
        return news

    def _send(self, message: bytes) -> None:
        try:
            self._sock.send(message)
        except BlockingIOError:
            pass  # the guardian is not reading: its silence is noticed by ``tick``
        except OSError as err:
            raise self._lost() from err

    def _read(self, now: float) -> GuardianNews:
        stops = frames = 0
        while True:
            try:
                data = self._sock.recv(4096)
            except BlockingIOError:
                break
            except OSError as err:
                raise self._lost() from err
            if not data:
                raise self._lost()
            self._last_heard = now
            stops += data.count(protocol.TRIPPED)
            frames += data.count(protocol.STOP_FRAME_WRITTEN)
        self.stops += stops
        self.frames += frames
        return GuardianNews(stops, frames)

    def _lost(self) -> GuardianLost:
        try:
            code = self._proc.wait(timeout=0.2)
        except subprocess.TimeoutExpired:
            code = None
        return GuardianLost(f"the Kobuki guardian (pid {self.pid}) is gone ({_describe_exit(code)})")

    @property
    def running(self) -> bool:
        return self._proc.poll() is None

    def close(self, timeout_s: float = 2.0) -> None:
        """Tell the guardian the close is clean, wait for it to leave; kill it if it will not."""
        if self._closed:
            return
        self._closed = True
        try:
            self._sock.settimeout(0.5)  # a frozen guardian's full buffer must not hang the close
            self._sock.send(protocol.QUIT)
        except OSError:
            pass  # gone already: the wait below reaps it
        finally:
            self._sock.close()
        try:
            self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
