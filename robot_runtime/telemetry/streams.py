"""Rerun recording streams: open one (connect, spawn, save), close it, and feed it from a worker thread.

``open_stream(options)`` returns a ``rerun.RecordingStream`` with the sinks the options ask for
(a viewer at a URL, a viewer spawned here, an .rrd file), or ``None`` when none is usable;
``close_stream(rec)`` flushes and closes it without ever hanging the process and says whether it
could finish. ``Sender`` is the bounded queue and the one worker thread that opens a stream,
hands it batches and closes it, so that whoever produces the data (the control loop) never waits
for rerun.

Why the checks before opening: rerun 0.41 can stall for seconds there (``connect_grpc`` to a
closed port takes ~5 s and makes the process exit wait ~5 s more; ``spawn`` without a display
waits ~11 s), so the viewer's port is first tried with a plain TCP connection and the display
and the ``rerun`` program are looked for; a missing one gives one warning and the remaining
sinks (or none) are used.
"""

from __future__ import annotations

import logging
import os
import queue
import shutil
import socket
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from robot_runtime.core.errors import OutputError
from robot_runtime.core.extras import install_command
from robot_runtime.telemetry.options import TelemetryOptions, new_recording_id, parse_url

log = logging.getLogger("robot_runtime.telemetry")

CONNECT_TIMEOUT_S = 0.5
#: The most a worker may spend opening its stream (importing rerun, the TCP check, the sinks) before
#: close() gives up on it: local work, which a loaded machine slows down but a viewer cannot hang.
OPEN_TIMEOUT_S = 30.0
BATCH_WINDOW_S = 0.2  # live latency the viewer sees, traded for fewer rerun calls
MAX_BATCH = 512


# ---------------------------------------------------------------------------------------------
# Opening and closing
# ---------------------------------------------------------------------------------------------


def viewer_unreachable(host: str, port: int, timeout_s: float = CONNECT_TIMEOUT_S) -> str | None:
    """None when something accepts TCP connections at host:port, else why not (one line)."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return None
    except TimeoutError:
        return f"no answer from {host}:{port} within {timeout_s:g} s"
    except OSError as err:
        return f"cannot reach {host}:{port} ({err.strerror or err})"


def find_viewer_executable() -> str | None:
    """The ``rerun`` program: on PATH, or installed beside this Python (a virtualenv not activated)."""
    found = shutil.which("rerun")
    if found:
        return found
    beside = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    return str(beside) if beside.exists() else None


def display_available() -> bool:
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def live_target(options: TelemetryOptions, warn) -> tuple[str | None, str | None]:
    """(url to stream to, viewer executable to spawn first) after the cheap checks; warns once."""
    if options.mode == "connect":
        _, host, port = parse_url(options.url)
        why = viewer_unreachable(host, port)
        if why:
            warn(
                f"no rerun viewer at {options.url}: {why}; running without live telemetry"
                + (f" (still recording to {options.record_path})" if options.record_path else "")
                + ". Start one with: rerun --bind 0.0.0.0"
            )
            return None, None
        return options.url, None
    if options.mode == "spawn":
        exe = find_viewer_executable()
        if exe is None:
            warn(
                "--telemetry spawn: the 'rerun' program is not on PATH (it comes with "
                f"{install_command('telemetry')}); running without a viewer"
            )
            return None, None
        if not display_available():
            warn(
                "--telemetry spawn: no display (DISPLAY/WAYLAND_DISPLAY unset), cannot open a viewer "
                "here; use --telemetry connect to a viewer on another machine, or --record"
            )
            return None, None
        _, _, port = parse_url(options.url)
        return f"rerun+http://127.0.0.1:{port}/proxy", exe
    return None, None


def open_stream(options: TelemetryOptions, *, blueprint=None, warn=None):
    """A rerun ``RecordingStream`` with the sinks the options ask for, or None if none is usable.

    ``blueprint`` is a rerun blueprint or a function returning one (called only once rerun is
    needed). rerun is imported only when there is something to send to.
    """
    warn = warn or log.warning
    url, exe = live_target(options, warn)
    if url is None and options.record_path is None:
        return None
    import rerun as rr

    if callable(blueprint):
        try:
            blueprint = blueprint()
        except Exception as err:  # a layout problem must not cost the data
            warn(f"default viewer layout unavailable: {err}")
            blueprint = None

    rec = rr.RecordingStream(options.application_id, recording_id=options.recording_id or new_recording_id())
    if exe is not None and url is not None:  # (a viewer to spawn always comes with its url)
        port = parse_url(url)[2]
        try:
            rr.spawn(port=port, connect=False, executable_path=exe, hide_welcome_screen=True, recording=rec)
        except Exception as err:  # the viewer could not start: keep the file sink, if any
            warn(f"--telemetry spawn: could not start the rerun viewer ({err}); running without a viewer")
            url = None
            if options.record_path is None:
                return None
    sinks: list[rr.GrpcSink | rr.FileSink] = []
    if url is not None:
        sinks.append(rr.GrpcSink(url))
    if options.record_path is not None:
        sinks.append(rr.FileSink(options.record_path))
    try:
        rec.set_sinks(*sinks, default_blueprint=blueprint)
    except Exception as err:  # rerun creates and starts the file here (missing folder, disk full)
        raise OutputError(f"cannot write the recording {options.record_path}: {err}") from err
    return rec


def close_stream(rec, *, timeout_s: float, warn, what: str, is_file: bool = False) -> str | None:
    """Flush within ``timeout_s`` and close every sink (so the .rrd footer is written).

    Returns ``None``, or why the stream could not be finished: for a file stream (``is_file``)
    that means the file is incomplete (the caller reports it), for a viewer it is also warned
    about here (the live view is incomplete).

    A viewer that accepts the connection but stops reading (hung, or a dead link without a
    reset) makes rerun's ``disconnect`` and its exit handler wait forever. The disconnect runs on
    a helper thread; if it does not finish in time, rerun's exit-time flush is switched off so the
    process can still end.
    """
    error = None
    try:
        rec.flush(timeout_sec=timeout_s)
    except Exception as err:  # rerun raises RuntimeError when a sink fails (viewer gone, disk full)
        error = str(err) or type(err).__name__
        if not is_file:
            warn(
                f"the rerun viewer {what} stopped taking data ({error}); the live view is incomplete "
                "(a --record file is written by its own stream)"
            )
    closer = threading.Thread(target=_disconnect, args=(rec, warn), name="rerun-close", daemon=True)
    closer.start()
    closer.join(timeout=timeout_s if error is None else min(timeout_s, 0.3))
    if closer.is_alive():
        warn(f"the rerun {'file' if is_file else 'viewer ' + what} does not let go of the stream; abandoning it")
        error = error or "closing did not finish"
    if error is not None:
        # rerun's exit handler would flush the failed sink again, and wait for a hung viewer forever.
        release_exit_handler()
    return error


def _disconnect(rec, warn) -> None:
    try:
        rec.disconnect()
    except Exception as err:
        warn(f"closing the rerun stream failed: {err}")


def release_exit_handler() -> None:
    """Stop rerun from flushing (and possibly waiting forever) when the process exits."""
    rr = sys.modules.get("rerun")
    if rr is not None:
        try:
            rr.unregister_shutdown()
        except Exception:  # best effort: never turn a telemetry problem into a crash
            pass


# ---------------------------------------------------------------------------------------------
# The off-thread sender
# ---------------------------------------------------------------------------------------------


class Session(Protocol):
    """What the sender's worker drives once a stream is open."""

    def handle(self, batch: list) -> None:
        """Send one batch of queued items (in the order they were put)."""

    def close(self) -> None:
        """Flush and close the stream (``close_stream``)."""


_STOP = object()


class Sender:
    """A bounded queue in front of one worker thread that owns a stream.

    ``start(open_session)`` runs ``open_session()`` on the worker (opening can take a moment);
    it returns a ``Session``, or ``None`` when there is nowhere to send to, after which items are
    thrown away without ever blocking ``put``. The worker takes whatever has queued up within
    ``BATCH_WINDOW_S`` (at most ``MAX_BATCH`` items) and hands it to ``Session.handle``.

    ``put`` waits at most ``max_block_s`` for room, so a backlog (a simulated run faster than
    rerun) still reaches the file; when the worker is stuck the items are dropped, with one
    warning, until the queue has drained to half. ``close()`` waits while the worker makes
    progress: a stream still opening (local work, at most ``OPEN_TIMEOUT_S``), a batch sent, the
    final flush under way (``closing_timeout_s``, which covers ``close_stream``'s own bounds);
    at most ``close_timeout_s`` between two batches.
    """

    def __init__(
        self,
        *,
        warn: Callable[[str], None],
        queue_size: int = 20000,
        max_block_s: float = 0.05,
        close_timeout_s: float = 2.0,
        name: str = "rerun-telemetry",
        what: str = "viewer or file",
    ):
        self.warn = warn
        self.max_block_s = max_block_s
        self.close_timeout_s = close_timeout_s
        self.name = name
        self.what = what  # where the items go, for the messages
        self.handled = 0  # queue items the worker has taken (progress, for close())
        self.dropped = 0
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._thread: threading.Thread | None = None
        self._active = True  # False once the worker knows there is nowhere to send to
        self._degraded = False
        self._closed = False
        self._stop_sent = False
        self._finished = False
        self.abandoned = False  # close() gave up on a worker that made no progress
        # What the worker is doing, for close(): "opening" (importing rerun, connecting: local
        # work, bounded by open_timeout_s), "sending" (batches: each one is progress), "closing"
        # (the final flush and disconnect, bounded by their own timeouts in close_stream).
        self.phase = "idle"
        self.open_timeout_s = OPEN_TIMEOUT_S
        self.closing_timeout_s = close_timeout_s

    @property
    def started(self) -> bool:
        return self._thread is not None

    def start(self, open_session: Callable[[], Session | None]) -> None:
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._work, args=(open_session,), name=self.name, daemon=True)
        self._thread.start()

    def put(self, item) -> None:
        if not self._active or self._closed or self._thread is None:
            return
        try:
            if self._degraded:
                self._queue.put_nowait(item)
                if self._queue.qsize() < self._queue.maxsize // 2:
                    self._degraded = False
            else:
                self._queue.put(item, timeout=self.max_block_s)
        except queue.Full:
            self.dropped += 1
            if not self._degraded:
                self._degraded = True
                self.warn(
                    f"telemetry is falling behind; dropping steps from the {self.what} "
                    "(the control loop is not affected)"
                )

    def close(self) -> None:
        """Let the worker drain and close its session; give up after ``close_timeout_s`` without progress.

        A live run has no backlog, so this returns at once; a simulated run that outran rerun
        waits while the backlog shrinks (its file should be complete), but a stuck viewer or
        sink cannot hold the process for more than ``close_timeout_s``.
        """
        self.begin_close()
        self.finish_close()

    def begin_close(self) -> None:
        """Ask the worker to finish (no more items are taken); ``finish_close`` waits for it.

        Several senders are closed together by asking all of them first, so their waits overlap.
        """
        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            try:
                self._queue.put_nowait(_STOP)
                self._stop_sent = True
            except queue.Full:
                pass

    def finish_close(self) -> None:
        """Wait while the worker makes progress, at most ``close_timeout_s`` without any."""
        self.begin_close()
        if self._thread is None or self._finished:
            return
        last = None
        deadline = allowed = 0.0
        while self._thread.is_alive():
            progress = (self.handled, self.phase)
            if progress != last:  # progress: a batch went out, or the worker moved to its next phase
                last = progress
                allowed = self._allowed(self.phase)
                deadline = time.monotonic() + allowed
            if time.monotonic() >= deadline:
                break
            if not self._stop_sent:
                try:
                    self._queue.put(_STOP, timeout=0.05)
                    self._stop_sent = True
                except queue.Full:
                    pass
            self._thread.join(timeout=0.05)
        self._finished = True
        if self._thread.is_alive():
            self.abandoned = True
            self.warn(
                f"telemetry made no progress for {allowed:g} s while {self.phase}; "
                f"the end of the run may be missing from the {self.what}"
            )
            release_exit_handler()

    def _allowed(self, phase: str) -> float:
        """How long the worker may take in ``phase`` without progress before close() gives up on it."""
        if phase in ("idle", "opening"):
            return self.open_timeout_s  # local work (rerun's import, a TCP check): slow on a busy machine
        if phase == "closing":
            return self.closing_timeout_s
        return self.close_timeout_s

    def _work(self, open_session: Callable[[], Session | None]) -> None:
        self.phase = "opening"
        try:
            session = open_session()
        except Exception as err:
            self.warn(f"could not start telemetry: {err}")
            session = None
        if session is None:
            self._active = False
            self._drain()
            return
        self.phase = "sending"
        stop = False
        while not stop:
            batch: list = [self._queue.get()]
            deadline = time.monotonic() + BATCH_WINDOW_S
            while len(batch) < MAX_BATCH and batch[-1] is not _STOP:
                try:
                    batch.append(self._queue.get(timeout=max(0.0, deadline - time.monotonic())))
                except queue.Empty:
                    break
            stop = batch[-1] is _STOP
            self._guarded(session.handle, batch[:-1] if stop else batch)
            self.handled += len(batch)
        self.phase = "closing"
        self._guarded(session.close)
        self.phase = "closed"

    def _guarded(self, action, *args) -> None:
        # A session handles its own failures; this is the last resort that keeps the worker
        # alive, because a dead worker would make every later put() wait max_block_s.
        try:
            action(*args)
        except Exception as err:
            self.warn(f"telemetry failed ({type(err).__name__}: {err})")

    def _drain(self) -> None:
        """Nothing to send to: empty the queue until close() so producers never block."""
        while True:
            try:
                item = self._queue.get(timeout=0.5)
            except queue.Empty:
                if self._closed:
                    return
                continue
            if item is _STOP:
                return
