"""The rerun telemetry observer: one robot's run, step by step, into a viewer and/or an .rrd file.

``RerunObserver`` is the ``RunObserver`` the control loop feeds. It never makes the loop wait
for rerun: ``on_step`` only queues the record on ``streams.Sender``s, whose worker threads open
the streams (``streams.open_stream``), turn batches of records into rerun calls
(``layout.StepLogger``, the entity layout) and close the streams at the end. ``observer_for``
is the observer a ``TelemetryOptions`` asks for (``None`` when telemetry is off).

The ``--record`` file and the live viewer are two separate rerun streams with a worker each
(same recording id, same data): a viewer that accepts the connection and never reads stalls
only its own stream, so it cannot cost the file a single step, and it is given up on quickly
(``viewer_close_timeout_s``) while the file is always drained to the end. A viewer problem is
one logged warning; a file that misses anything is a ``recording_problem()``, which the command
line turns into a non-zero exit status.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import threading

from robot_runtime.app.records import RunInfo, RunObserver, StepRecord
from robot_runtime.telemetry.layout import StepLogger
from robot_runtime.telemetry.options import TelemetryOptions, entity_name
from robot_runtime.telemetry.streams import Sender, close_stream, open_stream, release_exit_handler

log = logging.getLogger("robot_runtime.telemetry")

FILE, VIEWER = "file", "viewer"


def observer_for(options: TelemetryOptions):
    """The telemetry observer these options ask for, or ``None`` when telemetry is off.

    Returns a ``robot_runtime.app.records.RunObserver``. rerun is not imported here; the observer
    imports it on its own thread once the run starts.
    """
    if not options.enabled:
        return None
    return RerunObserver(options)


#: How long ``on_step`` may wait for the file's queue on the simulated clock (see ``on_start``).
SIM_CLOCK_FILE_BLOCK_S = 2.0


class RerunObserver(RunObserver):
    """Streams a run to rerun without ever making the control loop wait for more than a moment.

    ``queue_size`` records are buffered per stream; when a worker falls behind (a simulated run
    faster than rerun can take it) ``on_step`` waits at most ``max_block_s`` for room; if a
    worker is stuck its records are dropped, with one warning, and the run goes on. ``close()``
    waits while the file's worker makes progress (at most ``close_timeout_s`` without any) and
    gives a stuck viewer ``viewer_close_timeout_s``.
    """

    def __init__(
        self,
        options: TelemetryOptions,
        *,
        queue_size: int = 20000,
        max_block_s: float = 0.05,
        close_timeout_s: float = 2.0,
        flush_timeout_s: float = 5.0,
        viewer_close_timeout_s: float = 0.8,
        viewer_flush_timeout_s: float = 2.0,
        sim_clock_file_block_s: float = SIM_CLOCK_FILE_BLOCK_S,
    ):
        self.options = options
        self.sim_clock_file_block_s = sim_clock_file_block_s
        self.warnings: list[str] = []
        self._lock = threading.Lock()
        self._flush_timeout = {FILE: flush_timeout_s, VIEWER: viewer_flush_timeout_s}
        self._senders: dict[str, Sender] = {}
        self._sessions: dict[str, _RunSession] = {}
        self._file_error: str | None = None
        self.steps = 0  # records the run produced
        if options.record_path is not None:
            self._senders[FILE] = Sender(
                warn=self._warn,
                queue_size=queue_size,
                max_block_s=max_block_s,
                close_timeout_s=close_timeout_s,
                name="rerun-file",
                what="file",
            )
        if options.streams:
            self._senders[VIEWER] = Sender(
                warn=self._warn,
                queue_size=queue_size,
                max_block_s=max_block_s,
                close_timeout_s=viewer_close_timeout_s,
                name="rerun-viewer",
                what="viewer",
            )
            # The final flush and disconnect are bounded in close_stream (each viewer_flush_timeout_s);
            # close() waits for them, and a little more for a loaded machine to get round to it.
            self._senders[VIEWER].closing_timeout_s = 2 * viewer_flush_timeout_s + viewer_close_timeout_s
        if FILE in self._senders:
            self._senders[FILE].closing_timeout_s = 2 * flush_timeout_s + close_timeout_s

    @property
    def dropped(self) -> int:
        """Records thrown away because a worker was stuck (file and viewer together)."""
        return sum(s.dropped for s in self._senders.values())

    def _warn(self, message: str) -> None:
        """At most one telemetry warning per run: the operator needs to know once, not every step."""
        with self._lock:
            self.warnings.append(message)
            first = len(self.warnings) == 1
        if first:
            log.warning("telemetry: %s", message)
        else:
            log.debug("telemetry: %s", message)

    def recording_problem(self) -> str | None:
        """One line on what the ``--record`` file is missing, or ``None`` when it is complete.

        Meaningful after ``close()``; ``None`` also when no file was asked for.
        """
        sender = self._senders.get(FILE)
        if sender is None or not sender.started:
            return None
        path = self.options.record_path
        session = self._sessions.get(FILE)
        if self._file_error is not None or session is None:
            return f"the recording {path} could not be written ({self._file_error or 'rerun did not start'})"
        missing = []
        if sender.dropped:
            missing.append(f"{sender.dropped} of {self.steps} steps were dropped (rerun fell behind)")
        if session.failures:
            missing.append(f"{session.failures} batch(es) failed to log ({session.first_failure})")
        if session.close_error:
            missing.append(f"rerun could not finish the file ({session.close_error})")
        if sender.abandoned:
            missing.append("rerun made no progress while closing, so the end of the run is missing")
        if self.steps and not missing and path is not None and _holds_nothing(path):
            return f"the recording {path} holds nothing: rerun wrote no data for the {self.steps} steps of the run"

        if not missing:
            return None
        return f"the recording {path} is incomplete: " + "; ".join(missing)

    # --- RunObserver ------------------------------------------------------------------------
    def on_start(self, info: RunInfo) -> None:
        name = self.options.robot_name or entity_name(info.robot_name)
        file_sender = self._senders.get(FILE)
        if file_sender is not None and info.clock == "sim":
            # On the simulated clock nothing moves while the loop waits, so a file writer that is
            # slower than the simulation is waited for instead of losing steps; on the wall clock the
            # loop must never wait long, and a stuck writer still costs steps (reported at the end).
            file_sender.max_block_s = self.sim_clock_file_block_s
        for kind, sender in self._senders.items():
            if not sender.started:
                sender.start(functools.partial(self._open, info, name, kind))

    def on_step(self, record: StepRecord) -> None:
        self.steps += 1
        for sender in self._senders.values():
            sender.put(("step", record))

    def on_finish(self, summary: dict) -> None:
        for sender in self._senders.values():
            sender.put(("finish", dict(summary)))

    def close(self) -> None:
        """Close both streams together: the viewer within its short timeout, the file to its end."""
        for sender in self._senders.values():
            sender.begin_close()
        for kind in (VIEWER, FILE):
            if kind in self._senders:
                self._senders[kind].finish_close()
        if VIEWER in self._senders:
            # Both streams are closed by now; rerun's exit handler could only wait again for a viewer
            # that stopped reading (it has nothing of ours left to flush).
            release_exit_handler()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- on the worker threads --------------------------------------------------------------
    def _open(self, info: RunInfo, name: str, kind: str) -> _RunSession | None:
        from robot_runtime.telemetry.blueprint import robot_blueprint

        # One sink per stream: the file without the viewer, the viewer without the file.
        if kind == FILE:
            options = dataclasses.replace(self.options, mode="none")
        else:
            options = dataclasses.replace(self.options, record_path=None)
        try:
            rec = open_stream(
                options,
                blueprint=lambda: robot_blueprint([name], max_turn_probability=info.max_turn_probability),
                warn=self._warn,
            )
        except Exception as err:  # rerun could not create or write the file
            if kind == FILE:
                self._file_error = str(err)
            raise
        if rec is None:
            return None
        import rerun as rr

        what = self.options.url if kind == VIEWER else "file"
        session = _RunSession(
            StepLogger(rr, rec, name, info),
            rec,
            warn=self._warn,
            flush_timeout_s=self._flush_timeout[kind],
            what=what,
            kind=kind,
        )
        self._sessions[kind] = session
        session.attempt(session.logger.start)
        return session


def _holds_nothing(path: str) -> bool:
    """The file is missing or empty (rerun switched off behind our back, a sink that never wrote)."""
    import os

    try:
        return os.path.getsize(path) == 0
    except OSError:
        return True


class _RunSession:
    """The open stream of one run: batches of ("step", record) / ("finish", summary) to the logger."""

    def __init__(self, logger: StepLogger, rec, *, warn, flush_timeout_s: float, what: str, kind: str):
        self.logger = logger
        self.rec = rec
        self.warn = warn
        self.flush_timeout_s = flush_timeout_s
        self.what = what
        self.kind = kind
        self.failures = 0
        self.first_failure: str | None = None
        self.close_error: str | None = None

    def attempt(self, action, *args) -> None:
        try:
            action(*args)
        except Exception as err:  # one bad batch must not end the telemetry
            self.failures += 1
            if self.failures == 1:
                self.first_failure = f"{type(err).__name__}: {err}"
                self.warn(f"logging failed ({self.first_failure}); skipping what failed")

    def handle(self, batch: list) -> None:
        steps: list[StepRecord] = []
        for kind, payload in batch:
            if kind == "step":
                steps.append(payload)
                continue
            self.attempt(self.logger.steps, steps)  # what came before the summary goes first
            steps = []
            self.attempt(self.logger.finish, payload)
        self.attempt(self.logger.steps, steps)

    def close(self) -> None:
        self.close_error = close_stream(
            self.rec, timeout_s=self.flush_timeout_s, warn=self.warn, what=self.what, is_file=self.kind == FILE
        )
