"""Live telemetry of robot runs in the rerun viewer, and .rrd recordings to scrub through later.

Public API:

- ``add_arguments(parser)`` / ``observer_from_args(args)``: the ``--telemetry``, ``--telemetry-url``,
  ``--record``, ``--recording-id`` and ``--robot-name`` options of ``run`` and ``nest``, and the
  ``RunObserver`` they ask for (``None`` when telemetry is off).
- ``make_options(...)`` / ``TelemetryOptions``: the same from Python.
- ``RerunObserver``: the observer itself (``rerun_sink``), for callers that build options in code.
- ``log_swarm_run(...)``: one run of the swarm simulator, all robots at once (``swarm``).

Importing this package does not import rerun; that happens on the telemetry thread, and only
when there is a viewer or a file to send to.
"""

from robot_runtime.telemetry.options import (
    DEFAULT_URL,
    TelemetryOptions,
    add_arguments,
    make_options,
    observer_from_args,
    options_from_args,
)
from robot_runtime.telemetry.rerun_sink import RerunObserver
from robot_runtime.telemetry.swarm import log_swarm_run

__all__ = ["DEFAULT_URL", "RerunObserver", "TelemetryOptions", "add_arguments", "log_swarm_run",
           "make_options", "observer_from_args", "options_from_args"]
