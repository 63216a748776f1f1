"""``robot-runtime trials``: a trial series on the robot, a tracker's truth added, the series analysed.

``trials run`` (also spelled ``trials --config ...``) runs a plan: ``--reps`` repetitions of each
``--condition`` (built in: ``chemotaxis``, ``random-walk``; a ``--plan`` file defines more), in a
random or fixed order, each trial with its own seed, into ``--out/ROBOT/``. Between trials the
operator is asked to put the robot back (the prompt says where); ``--yes`` goes on after
``--pause`` seconds instead. Ctrl-C during a trial stops the wheels at the next step and keeps every
finished trial; between trials it ends the command at once (exit 130). The same command again
continues where the series stopped and never overwrites a finished trial. Everything that can be
checked is checked first (one line, exit 2): every condition's configuration, the folder's plan,
and that an operator can answer (a terminal on stdin, or ``--yes``).

``trials import-track`` and ``trials analyze`` are in ``cli.trials_track`` and ``cli.trials_analyze``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

from robot_runtime.app import config as config_mod
from robot_runtime.app.consistency import check_duration
from robot_runtime.cli import checks, logs, progress
from robot_runtime.cli.run import EXIT_INTERRUPTED, add_start_pose, command_overrides, load_config
from robot_runtime.cli.shared_options import add_json, add_overrides, print_json
from robot_runtime.core.errors import ConfigError

RUN_EPILOG = """\
examples:
  robot-runtime trials --config my-explorer.yaml --reps 5 --condition chemotaxis --condition random-walk \\
      --duration 600 --start-pose 1.0,0,180 --out trials/arena-1
  robot-runtime trials run --reps 3 --duration 60 --yes --out trials/sim-1     (the simulator, unattended)
  robot-runtime trials import-track trials/arena-1 camera.csv --robot-id 3 --robot explorer
  robot-runtime trials analyze trials/arena-1

the folder: OUT/ROBOT/plan.json (the plan, the configuration, provenance), OUT/ROBOT/manifest.csv
(one row per trial attempt: trial, condition, rep, seed, attempt, log, start and end UTC, status
done | stopped | fault | running) and one step log per attempt (docs/trials.md).
exit status: 0 every trial done, 1 a device failed or a log misses data, or the operator stopped
  the series (run the same command to continue), 2 bad input (checked before the robot moves),
  130 stopped by a stop signal (the wheels stopped, finished trials kept).
"""


def register(sub) -> None:
    p = sub.add_parser(
        "trials",
        help="hardware trials: run a series, import a tracker, analyse",
        description="Run the paper's robot experiment as a trial series on the robot (or "
        "the emulator, or the simulator), add an external tracker's truth, and "
        "analyse it beside the same set-up simulated.",
    )
    tsub = p.add_subparsers(dest="trials_command", metavar="ACTION")
    r = tsub.add_parser(
        "run",
        help="run a trial plan (the default action)",
        epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run repetitions of each condition on the configured robot, asking "
        "the operator to put it back between trials.",
    )
    r.add_argument("--config", metavar="FILE|NAME", help="the robot's configuration (default the shipped sim)")
    add_overrides(r)
    r.add_argument("--out", required=True, metavar="DIR", help="the series folder (the robot's own subfolder)")
    r.add_argument(
        "--reps",
        type=checks.integer(1, 1000),
        metavar="N",
        help="repetitions of each condition (default: the plan file's, else 5)",
    )
    r.add_argument(
        "--condition",
        action="append",
        default=[],
        metavar="NAME",
        help="a condition to run (repeatable; default: the plan file's, else chemotaxis and random-walk)",
    )
    r.add_argument(
        "--plan",
        metavar="FILE.yaml",
        help="a plan file: conditions (name: {key: value}), and optionally reps, order, duration_s",
    )
    r.add_argument("--order", choices=("random", "fixed"), help="trial order (default random, by the seed)")
    r.add_argument(
        "--duration",
        type=checks.number(0, config_mod.MAX_DURATION_S, lo_open=True),
        metavar="SECONDS",
        help="each trial's length (default run.duration_s)",
    )
    r.add_argument(
        "--seed",
        type=checks.seed,
        metavar="N",
        help="the series' seed: trial k runs with seed N + k (default run.seed)",
    )
    r.add_argument("--clock", choices=("sim", "wall"), help="sim: as fast as possible; wall: real time")
    add_start_pose(r)
    r.add_argument("--yes", action="store_true", help="no prompt between trials: go on after --pause")
    r.add_argument(
        "--pause",
        type=checks.number(0, 3600),
        metavar="SECONDS",
        help="with --yes, the wait before each trial (default 10 s on the wall clock, 0 simulated)",
    )
    add_json(r, "the series' manifest")
    r.set_defaults(func=cmd_run)
    from robot_runtime.cli import trials_analyze, trials_track

    trials_track.register(tsub)
    trials_analyze.register(tsub)


def default_action(argv: list[str]) -> list[str]:
    """``trials --config ...`` means ``trials run --config ...`` (the issue's spelling)."""
    argv = list(argv)
    if "trials" in argv:
        i = argv.index("trials")
        if i + 1 >= len(argv) or (argv[i + 1].startswith("-") and argv[i + 1] not in ("-h", "--help")):
            argv.insert(i + 1, "run")
    return argv


def _plan_file(path: str | None) -> dict:
    if path is None:
        return {}
    from robot_runtime.core.yaml_io import read_yaml

    data = read_yaml(path, "plan file")
    if not isinstance(data, dict):
        raise ConfigError("a plan file is a mapping (conditions, reps, order, duration_s)", source=str(path))
    unknown = set(data) - {"conditions", "reps", "order", "duration_s"}
    if unknown:
        raise ConfigError(
            f"unknown plan key {sorted(unknown)[0]!r}: a plan has conditions, reps, order, duration_s", source=str(path)
        )
    return data


def prepare(args):
    """Plan, configurations and series, all checked before anything moves."""
    from robot_runtime.app import trial_plan as tp
    from robot_runtime.app.trials import open_series
    from robot_runtime.core import provenance

    if not args.yes and not sys.stdin.isatty():
        raise ConfigError(
            "trials asks the operator between trials, but stdin is not a terminal: "
            "run it in a terminal, or give --yes (and --pause) to go on unattended",
            key="--yes",
        )
    checks.output_dir(args.out, "--out")
    plan_data = _plan_file(args.plan)
    args.overrides = list(args.overrides)
    args.duration = args.duration if args.duration is not None else plan_data.get("duration_s")
    base = load_config(args)
    conditions = tp.conditions_from(plan_data, args.condition, args.plan)
    reps = args.reps or int(plan_data.get("reps") or 5)
    order = args.order or plan_data.get("order") or "random"
    if order not in tp.ORDERS:
        raise ConfigError(f"order must be one of {', '.join(tp.ORDERS)}", source=args.plan, key="order")
    plan = tp.make_plan(base.robot.name, conditions, reps, order, base.run.seed, base.run.duration_s, args.start_pose)
    configs = {}
    common = [*command_overrides(args), *_start_override(base, args)]
    logging.disable(logging.WARNING)  # loading the base configuration said it all once
    try:
        for trial in plan.trials:  # every condition's configuration, before the robot moves
            cfg = config_mod.load(args.config, [*common, *plan.overrides(trial)])
            check_duration(cfg.run.duration_s, cfg.control, cfg.source, "run.duration_s")
            configs[trial.index] = cfg
    finally:
        logging.disable(logging.NOTSET)
    prov = provenance.collect(seed=plan.seed, reps=plan.reps, config=provenance.json_safe(plan.to_dict()))
    series = open_series(args.out, plan, base, prov)
    return plan, configs, series


def _start_override(base, args) -> list[str]:
    from robot_runtime.cli.run import start_pose_override

    return [] if args.start_pose is None else [start_pose_override(base.nest.start_xy_m, args.start_pose)]


def where_text(plan, cfg) -> str:
    """Where the operator puts the robot back, as the prompt says it."""
    if plan.start_pose is not None:
        x, y, h = plan.start_pose
        return f"at x = {x:g} m, y = {y:g} m from the nest, heading {h:g} deg"
    if any(getattr(cfg.backends, role).name == "sim" for role in ("base", "microphone")):
        return "(simulated: the simulated world sets its start)"
    if cfg.world.start_pose is not None:
        x, y, h = cfg.world.start_pose
        return f"at world.start_pose x = {x:g} m, y = {y:g} m, heading {h:g} deg"
    return "at its start (no --start-pose: distances will come from a tracker only)"


def series_parser(tsub, name: str, help: str, description: str):
    """A ``trials`` step that works on a series folder: its parser, with ``FOLDER`` added."""
    p = tsub.add_parser(name, help=help, description=description)
    p.add_argument("folder", metavar="FOLDER", help="the series folder (trials run --out)")
    return p


def cmd_run(args) -> int:
    from robot_runtime.app.signals import StopSignals
    from robot_runtime.app.trials import run_series

    with logs.held():
        plan, configs, series = prepare(args)
        first = configs[plan.trials[0].index]
        if first.run.clock == "wall":
            logs.wall_clock()
    pending = series.pending()
    total = len(plan.trials)
    out = sys.stderr if args.json else sys.stdout  # with --json, stdout holds the JSON document only

    def say(text: str, **kw) -> None:
        print(text, file=kw.pop("file", out), **kw)

    say(
        f"trial series of {plan.robot!r} in {series.folder}: {len(plan.conditions)} conditions "
        f"({', '.join(plan.conditions)}) x {plan.reps} reps, {plan.order} order, {plan.duration_s:g} s each; "
        f"{total - len(pending)} of {total} done"
    )
    if not pending:
        say("the series is complete; nothing to run")
        if args.json:
            print_json({"folder": str(series.folder), "ended": "complete", "trials": series.rows})
        return 0
    pause = args.pause if args.pause is not None else (10.0 if first.run.clock == "wall" else 0.0)

    def before(trial, position: int) -> bool:
        cfg = configs[trial.index]
        head = (
            f"trial {trial.index} of {total} ({trial.condition}, rep {trial.rep}, seed {trial.seed}, "
            f"{plan.duration_s:g} s)"
        )
        with StopSignals():  # nothing moves here: a stop signal ends the command at once
            if args.yes:
                say(f"{head}: robot {where_text(plan, cfg)}; starting in {pause:g} s", flush=True)
                if pause > 0:
                    time.sleep(pause)
                return True
            question = (
                f"{head}: put the robot back {where_text(plan, cfg)}, then press Enter "
                "(q then Enter stops the series): "
            )
            try:
                if args.json:  # the question on stderr: stdout holds the JSON document only
                    say(question, end="", flush=True)
                answer = input("" if args.json else question)
            except EOFError:
                print("\nno operator input (stdin closed): stopping", file=sys.stderr)
                return False
            return answer.strip().lower() not in ("q", "quit", "n", "no", "stop")

    def observers_for(trial) -> tuple:  # each trial's progress, as ``run`` shows a run's
        cfg = configs[trial.index]
        return (progress.RunProgress(cfg.run.duration_s, cfg.run.clock),)

    ended = run_series(series, configs, before, observers_for)
    done = sum(1 for t in plan.trials if t.index in {r["trial"] for r in series.rows if r["status"] == "done"})
    last = series.rows[-1] if series.rows else None
    say(f"{done} of {total} trials done ({series.manifest_path})")
    if args.json:
        print_json({"folder": str(series.folder), "ended": ended, "trials": series.rows})
    if ended == "complete":
        return 0
    if last is not None and last["status"] == "stopped" and _signal(last["stop_reason"]):
        print(
            f"trial {last['trial']} stopped by {last['stop_reason']}: the wheels were stopped; "
            "run the same command to continue",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if ended == "fault" and last is not None:  # (a fault ends the series on its last trial)
        print(
            f"robot-runtime: trial {last['trial']} ended on a fault ({last['stop_reason']}); it is marked "
            "'fault' in the manifest and left out of the analysis",
            file=sys.stderr,
        )
        return 1
    print("the series was stopped before it was complete: run the same command to continue", file=sys.stderr)
    return 1


def _signal(reason: str) -> bool:
    return reason.startswith("SIG")
