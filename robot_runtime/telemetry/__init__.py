"""Live telemetry of robot runs in the rerun viewer, and .rrd recordings to scrub through later.

Public API:

- ``make_options(...)`` / ``TelemetryOptions`` / ``observer_for(options)``: where telemetry goes and
  the ``RunObserver`` that sends it (``None`` when telemetry is off); the command-line options
  live in ``robot_runtime.cli.telemetry_args``.
- ``RerunObserver``: the observer itself (``rerun_sink``), for callers that build options in code.
- ``log_swarm_run(...)``: one run of the swarm simulator, all robots at once (``swarm``).

Inside: ``streams`` opens and closes rerun recordings (connect, spawn, save) and runs the
off-thread sender; ``layout`` says which entity paths carry what; ``blueprint`` is the default
viewer layout; ``readback`` reads a ``.rrd`` recording back into pandas (``read_recording``,
``scalar_table``).

Importing this package does not import rerun; that happens on the telemetry thread, and only
when there is a viewer or a file to send to.
"""

from robot_runtime.telemetry.options import DEFAULT_URL, TelemetryOptions, make_options
from robot_runtime.telemetry.rerun_sink import RerunObserver, observer_for
from robot_runtime.telemetry.swarm import log_swarm_run

__all__ = ["DEFAULT_URL", "RerunObserver", "TelemetryOptions", "log_swarm_run", "make_options", "observer_for"]
