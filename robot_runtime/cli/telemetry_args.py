"""The telemetry options of ``run``, ``nest`` and the simulators: ``--telemetry``, ``--record``, ...

The values are checked by ``telemetry.options.make_options`` before the robot moves, so a typo in
a URL is a one-line configuration error instead of a silent run without a viewer, and a
``--record`` file that exists is kept unless the command's ``--force`` is given.
"""

from __future__ import annotations

import argparse

from robot_runtime.core import extras
from robot_runtime.telemetry.options import DEFAULT_URL, MODES, TelemetryOptions, make_options
from robot_runtime.telemetry.rerun_sink import observer_for


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the telemetry options to a subcommand's parser (as their own help group)."""
    group = parser.add_argument_group(
        "telemetry (rerun viewer)", "watch the run live in the rerun viewer and/or save it for scrubbing through later"
    )
    group.add_argument(
        "--telemetry",
        choices=MODES,
        default="none",
        help="none (default); spawn: start a viewer on this machine; connect: stream to "
        "the viewer at --telemetry-url (e.g. on the operator's laptop)",
    )
    group.add_argument(
        "--telemetry-url",
        default=DEFAULT_URL,
        metavar="URL",
        help=f"viewer address for --telemetry connect (default {DEFAULT_URL}); "
        "on the viewer machine run: rerun --bind 0.0.0.0",
    )
    group.add_argument(
        "--record",
        default=None,
        metavar="FILE.rrd",
        help="also save the telemetry to FILE.rrd (works with any --telemetry mode); "
        "open it later with: rerun FILE.rrd",
    )
    group.add_argument(
        "--recording-id",
        default=None,
        metavar="ID",
        help="recording id shared by several robots so they appear in one recording (default: a fresh id per run)",
    )
    group.add_argument(
        "--robot-name",
        default=None,
        metavar="NAME",
        help="entity prefix robots/NAME in the viewer (default: robot.name of the config)",
    )


def require_telemetry(args: argparse.Namespace, command: str) -> None:
    """Fail now, naming the extra, when telemetry is asked for and rerun is not installed.

    Without this the run would go ahead and the recording would silently never be written.
    """
    if getattr(args, "telemetry", "none") != "none" or getattr(args, "record", None):
        flag = "--record" if getattr(args, "record", None) else "--telemetry"
        extras.require("telemetry", f"{command} {flag}")


def options_from_args(args: argparse.Namespace) -> TelemetryOptions:
    return make_options(
        mode=getattr(args, "telemetry", "none") or "none",
        url=getattr(args, "telemetry_url", DEFAULT_URL) or DEFAULT_URL,
        record_path=getattr(args, "record", None),
        recording_id=getattr(args, "recording_id", None),
        robot_name=getattr(args, "robot_name", None),
        overwrite=bool(getattr(args, "force", False)),
    )


def observer_from_args(args: argparse.Namespace):
    """The telemetry observer asked for on the command line, or ``None`` when telemetry is off.

    Returns a ``robot_runtime.app.records.RunObserver``. rerun is not imported here; the observer
    imports it on its own thread once the run starts.
    """
    return observer_for(options_from_args(args))
