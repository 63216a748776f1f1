"""``robot-runtime run`` (an explorer) and ``robot-runtime nest`` (the nest robot).

Both read a configuration file (default the shipped ``sim``: a simulated explorer near a
simulated nest, faster than real time), apply ``--set`` overrides, open the configured backends
and run the control loop; at the end they print a summary ("simulated time" on the sim clock,
"run time" on the wall clock; ``--json`` for the summary as JSON). A long run shows how far it is
(``cli.progress``). Output paths are checked before the robot moves; an existing file is kept
unless ``--force``. The exit status comes from the loop's summary (``exit_status``): 0 only when
the run lasted its whole duration and every output (the ``--log`` CSV, the ``--record`` file)
holds all of it, 130 when a stop signal ended it (the wheels are then at zero), 1 when a device
failed during the run (the summary is printed all the same, and the failure on one line on
stderr) or an output misses data.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import replace

from robot_runtime.app import config as config_mod
from robot_runtime.app.consistency import check_duration
from robot_runtime.app.loop import DURATION, RunFailed
from robot_runtime.app.records import RunObserver
from robot_runtime.cli import checks, logs
from robot_runtime.cli.shared_options import add_json, add_overrides, print_json

#: Exit status of a command that a stop signal (SIGINT, SIGTERM, SIGHUP) ended.
EXIT_INTERRUPTED = 130

RUN_EPILOG = """\
examples:
  robot-runtime run                                   default simulated run (the shipped sim config)
  robot-runtime run --duration 600 --seed 1 --log run.csv
  robot-runtime run --set control.multiplier_M=6 --set nest.motion=line --set nest.speed_fraction=0.125
  robot-runtime run --config turtlebot2               the real explorer (Kobuki + microphone)
  robot-runtime run --config turtlebot2 --set backends.base.backend=sim --set backends.microphone.backend=sim
                                                      the same robot in simulation

the CSV log has one row per control step (and FILE.meta.json its provenance, see docs/outputs.md):
  time_s, utc_s, x_m, y_m, heading_rad (world frame when known), odom_x_m, odom_y_m,
  odom_heading_rad (raw odometry), nest_x_m, nest_y_m, sample, filtered, gradient, probability,
  action, new_turn, speed_m_s, turn_rate_rad_s, bumper, cliff, wheel_drop, stale, lateness_s,
  overruns, events
an existing --log or --record file is kept unless --force is given.
exit status: 0 done, 1 device failure (the Kobuki or its guardian gone: the summary says which),
  cut short, or a --log / --record file that misses data (said on stderr), 2 bad configuration,
  option or output path (checked before the robot moves), 130 stopped by SIGINT, SIGTERM or
  SIGHUP (wheels stopped).
"""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        metavar="FILE|NAME",
        help="configuration file, or a shipped one by name: sim (default), turtlebot2, nest, kobuki-emulator",
    )
    p.add_argument(
        "--duration",
        type=checks.number(0, config_mod.MAX_DURATION_S, lo_open=True),
        metavar="SECONDS",
        help="run length (default: run.duration_s)",
    )
    p.add_argument("--seed", type=checks.seed, metavar="N", help="seed of every random stream (default: run.seed)")
    add_overrides(p)
    p.add_argument("--clock", choices=("sim", "wall"), help="sim: as fast as possible; wall: real time")
    add_json(p)
    p.add_argument("--force", action="store_true", help="overwrite existing --log / --record files")
    p.add_argument("--log", metavar="FILE.csv", help="write one CSV row per control step")
    _telemetry_arguments(p)


def _telemetry_arguments(p: argparse.ArgumentParser) -> None:
    from robot_runtime.cli.telemetry_args import add_arguments

    add_arguments(p)


def _telemetry_observer(args):
    from robot_runtime.cli.telemetry_args import observer_from_args

    return observer_from_args(args)


def _require_telemetry(args) -> None:
    from robot_runtime.cli.telemetry_args import require_telemetry

    require_telemetry(args, args.command)


def add_start_pose(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--start-pose",
        type=checks.start_pose,
        metavar="X,Y,HEADING_DEG",
        help="where the operator put the explorer, measured from the nest (m, m, degrees "
        "from the nest frame's x axis): places the odometry in the world frame, so "
        "distances from a stationary nest are known (sets world.start_pose)",
    )


def start_pose_override(cfg_nest_xy: tuple[float, float], pose: tuple[float, float, float]) -> str:
    """The ``world.start_pose`` override of a start pose given relative to the nest."""
    x, y, h = pose
    return f"world.start_pose=[{cfg_nest_xy[0] + x!r}, {cfg_nest_xy[1] + y!r}, {h!r}]"


def command_overrides(args) -> list[str]:
    """``--set`` and the options that are shorthands for keys (duration, seed, clock), in that order."""
    overrides = list(args.overrides)
    if args.duration is not None:
        overrides.append(f"run.duration_s={args.duration}")
    if args.seed is not None:
        overrides.append(f"run.seed={args.seed}")
    if args.clock is not None:
        overrides.append(f"run.clock={args.clock}")
    return overrides


def load_config(args) -> config_mod.RuntimeConfig:
    overrides = command_overrides(args)
    cfg = config_mod.load(args.config, overrides)
    if getattr(args, "start_pose", None) is not None:
        cfg = config_mod.load(args.config, [*overrides, start_pose_override(cfg.nest.start_xy_m, args.start_pose)])
    return cfg


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="run one explorer robot (simulated by default)",
        description="Run one explorer with the configured backends: it keeps near the nest "
        "by climbing the nest's sound gradient (chemotaxis).",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _common(p)
    add_start_pose(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "nest",
        help="run the nest robot (speaker on, motion per its config)",
        description="Run the nest robot: play white noise and move along the configured "
        "path (stationary, line or sweep), pausing while its front is blocked.",
    )
    _common(p)
    p.set_defaults(func=cmd_nest)


def _print_summary(title: str, summary: dict, as_json: bool, clock: str) -> None:
    if as_json:
        print_json({**summary, "clock": clock})
        return
    print(title)
    # On the wall clock the loop's time is the run's own length, not a simulation's.
    loop_time = "run time" if clock == "wall" else "simulated time"
    labels = [
        ("sim_time_s", loop_time, "{:.1f} s"),
        ("wall_time_s", "wall time", "{:.2f} s"),
        ("share_inside_dc", "time inside d_c", "{:.1%}"),
        ("share_within_dc_plus_4", "time within d_c + 4 m", "{:.1%}"),
        ("mean_distance_m", "mean distance from nest", "{:.2f} m"),
        ("max_distance_m", "max distance from nest", "{:.2f} m"),
        ("turns", "turns", "{}"),
        ("bumps", "bumper contacts", "{}"),
        ("overruns", "loop overruns", "{}"),
        ("stale_steps", "steps with a stale microphone", "{}"),
        ("invalid_samples", "impossible microphone levels", "{}"),
        ("stale_feedback_steps", "steps with stale base feedback", "{}"),
        ("nest_travelled_m", "nest travelled", "{:.1f} m"),
        ("nest_paused_s", "nest paused", "{:.1f} s"),
    ]
    if "frame" in summary:
        print(f"  {'poses in the frame':<32} {summary['frame']}")
    for key, label, fmt in labels:
        if key in summary:
            value = summary[key]  # a distance the run cannot know is said as such ("unknown")
            print(f"  {label:<32} {value if isinstance(value, str) else fmt.format(value)}")
    if "distance_note" in summary:
        print(f"  ({summary['distance_note']})")
    if summary.get("interrupted"):
        print(f"  interrupted by {summary.get('stop_reason')}: the wheels were stopped")
    elif summary.get("stop_reason") not in (None, DURATION):
        print(f"  stopped early: {summary['stop_reason']}")


def _run_loop(run) -> tuple[dict, RunFailed | None]:
    """The summary of ``run()``, and the device failure that ended it early, if one did."""
    from robot_runtime.app.signals import StopSignals

    try:
        with StopSignals():  # before and after the loop nothing moves: a stop signal ends it at once
            return run(), None
    except RunFailed as failed:
        return failed.summary, failed


def _report_failure(failure: RunFailed | None) -> int | None:
    if failure is None:
        return None
    print(f"robot-runtime: {failure}", file=sys.stderr)
    return 1


def exit_status(summary: dict, losses: Sequence[str] = ()) -> int:
    """0 for a run that lasted its duration with every output complete, 130 after a stop signal,
    1 for any other early end or an output that misses data (``losses``, printed on stderr)."""
    for line in losses:
        print(f"robot-runtime: {line}", file=sys.stderr)
    if summary.get("interrupted"):
        return EXIT_INTERRUPTED
    return 0 if summary.get("stop_reason") == DURATION and not losses else 1


def _losses(log, tel) -> list[str]:
    """What the outputs of a run are missing, one line each (after they were closed)."""
    lines = []
    if log is not None and log.loss():
        lines.append(log.loss())
    problem = getattr(tel, "recording_problem", None)
    if problem is not None and problem():
        lines.append(problem())
    return lines


def _start(args) -> config_mod.RuntimeConfig:
    """What both commands check and set up before any device opens."""
    _require_telemetry(args)
    with logs.held():  # what loading says is stamped like the rest of a wall-clock run's lines
        cfg = load_config(args)
        if cfg.run.clock == "wall":
            logs.wall_clock()
    return cfg


def _check_outputs(args, cfg, log=None) -> None:
    """The log, its sidecar and the recording: writable, none an input or another, each locked."""
    from robot_runtime.core.provenance import sidecar_path

    files = {
        "--log": log,
        "--log's sidecar": sidecar_path(log) if log else None,
        "--record": getattr(args, "record", None),
    }
    inputs = {"the configuration file": cfg.source if cfg.source and os.path.isfile(cfg.source) else None}
    checks.outputs(files, force=args.force, inputs=inputs)


def cmd_run(args) -> int:
    from robot_runtime.app.explorer import run_explorer
    from robot_runtime.app.observers import CsvLog
    from robot_runtime.cli.progress import RunProgress

    cfg = _start(args)
    # An explorer that never completes a block mean never hears the gradient.
    check_duration(cfg.run.duration_s, cfg.control, cfg.source, "run.duration_s")
    _check_outputs(args, cfg, log=args.log)  # before anything moves
    tel = _telemetry_observer(args)
    observers: list[RunObserver] = [RunProgress(cfg.run.duration_s, cfg.run.clock)]
    log = CsvLog(args.log) if args.log else None
    if log is not None:
        observers.append(log)
    if tel is not None:
        observers.append(tel)
    summary, failure = _run_loop(lambda: run_explorer(cfg, observers))
    if log is not None:
        summary["log_rows"] = log.rows  # what the file holds, not what was attempted
    title = (
        f"explorer {cfg.robot.name!r}: d_c = {cfg.work_area_radius_m:.2f} m "
        f"(A_th = {cfg.threshold_level:.2f}), M = {cfg.control.multiplier_M:g}, "
        f"D = {cfg.control.divisor_D:g}, seed {cfg.run.seed}"
    )
    _print_summary(title, summary, args.json, cfg.run.clock)
    if log is not None and not args.json:
        print(f"  log: {args.log} ({log.rows} rows)")
    losses = _losses(log, tel)
    status = exit_status(summary, losses)  # prints what an output misses
    return _report_failure(failure) or status


def cmd_nest(args) -> int:
    from robot_runtime.app.nest_robot import run_nest
    from robot_runtime.app.observers import CsvLog
    from robot_runtime.cli.progress import RunProgress

    cfg = _start(args)
    if cfg.robot.name == "explorer":  # the default name: a nest must not share an explorer's telemetry path
        cfg = replace(cfg, robot=replace(cfg.robot, name="nest"))
    _check_outputs(args, cfg, log=args.log)  # before anything moves
    observers: list[RunObserver] = [RunProgress(cfg.run.duration_s, cfg.run.clock)]
    tel = _telemetry_observer(args)
    if tel is not None:
        observers.append(tel)
    log = CsvLog(args.log) if args.log else None
    if log is not None:
        observers.append(log)
    summary, failure = _run_loop(lambda: run_nest(cfg, observers))
    if log is not None:
        summary["log_rows"] = log.rows
    _print_summary(
        f"nest {cfg.robot.name!r}: {cfg.nest.motion}, v_n = {cfg.nest.speed_fraction:g}",
        summary,
        args.json,
        cfg.run.clock,
    )
    status = exit_status(summary, _losses(log, tel))
    return _report_failure(failure) or status
