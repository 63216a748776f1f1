"""The ``robot-runtime`` command line: one entry point, one module per group of subcommands.

Each module listed in ``COMMAND_MODULES`` exposes ``register(subparsers)``, adding its
subcommands with ``parser.set_defaults(func=handler)``; a handler takes the parsed arguments and
returns the exit status. Modules are imported when the CLI starts, so they must import their
heavy libraries (serial, sounddevice, rerun, dask) inside the handlers, not at the top.

Conventions every command shares, set up here once: ``--version``; ``-v`` / ``-q`` /
``--log-level``, before or after the command name, configuring logging once (``cli.logs``); a
closed stdout (``robot-runtime config-keys | head -2``) ends the command quietly with status 0;
usage errors are one line (``checks.OneLineParser``).

Exit status: 0 success, 1 runtime failure or an incomplete output, 2 bad input (usage, a
configuration, a file, a path, a device that cannot be opened, a missing extra: one line, checked
before the work), 130 interrupted (the study commands ``reproduce``, ``swarm`` and ``design``:
128 + the signal's number, 143 for SIGTERM, with one line saying what is kept; the commands that
run until stopped, ``kobuki monitor`` and ``emulate``, ``audio level`` and ``noise``: 0; the table
is in docs/architecture.md). No exception reaches the user as a traceback except a programming error.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import select
import signal
import sys
import threading

from robot_runtime import __version__
from robot_runtime.cli import logs
from robot_runtime.cli.checks import OneLineParser
from robot_runtime.core.errors import (
    ConfigError,
    DeviceStartError,
    InputError,
    MissingDependencyError,
    RobotRuntimeError,
)

COMMAND_MODULES = [
    "robot_runtime.cli.run",
    "robot_runtime.cli.calibrate",
    "robot_runtime.cli.kobuki",
    "robot_runtime.cli.audio",
    "robot_runtime.cli.swarm",
    "robot_runtime.cli.config_cmd",
    "robot_runtime.cli.trials",
]

EPILOG = """\
examples:
  robot-runtime run                         simulated explorer near a simulated nest (the shipped sim config)
  robot-runtime run --duration 600 --seed 1 --log run.csv
  robot-runtime run --config turtlebot2     the real explorer robot (a shipped config by name, or a file)
  robot-runtime nest --config nest          the real nest robot (speaker on)
  robot-runtime config init turtlebot2      an editable copy of a shipped config, in this directory
  robot-runtime trials --config my.yaml --reps 5 --out trials/arena-1
                                            the paper's robot experiment as a trial series (docs/trials.md)
  robot-runtime COMMAND --help              details of one command
"""


class CommandParser(OneLineParser):
    """Every parser of the CLI: the global options work before and after a command's name.

    Usage errors are one line with exit status 2 (``checks.OneLineParser``).

    Subcommand parsers are made by ``add_subparsers`` with this class too; there the options have
    no defaults of their own, so a value given before the command name is not reset after it.
    """

    def __init__(self, *args, top_level: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        default = (lambda value: value) if top_level else (lambda value: argparse.SUPPRESS)
        group = self.add_argument_group("output and logging (any command)")
        group.add_argument(
            "-v", "--verbose", action="count", default=default(0), help="more messages: -v info, -vv debug"
        )
        group.add_argument(
            "-q", "--quiet", action="store_true", default=default(False), help="errors only, no progress"
        )
        group.add_argument(
            "--log-level",
            choices=logs.LEVELS,
            default=default(None),
            type=str.lower,
            help="the log level itself (overrides -v and -q)",
        )


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(  # its subcommand parsers are CommandParsers too (argparse's parser_class)
        prog="robot-runtime",
        top_level=True,
        description="Chemotaxis virtual fence for TurtleBot2 swarms: a nest robot plays white noise, "
        "explorers climb its sound gradient and stay near it without any fence.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"robot-runtime {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def interrupt_on_stop_signals() -> dict:
    """Make SIGTERM and SIGHUP interrupt as SIGINT does (``KeyboardInterrupt``), so a stop signal
    that lands while modules load or arguments are parsed is one line and 130 too; returns the
    handlers replaced (``python -m robot_runtime`` calls it before it imports anything heavy)."""
    replaced = {}
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGTERM, signal.SIGHUP):
            if signal.getsignal(s) in (signal.SIG_DFL, None):
                replaced[s] = signal.signal(s, signal.default_int_handler)
    return replaced


def _printable_streams() -> None:
    """Under LANG=C (ASCII) a ± or an em dash in a message would be a UnicodeEncodeError: print
    what cannot be encoded as an escape instead of failing the command."""
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream.encoding and stream.encoding.lower().replace("-", "") not in ("utf8", "utf16", "utf32"):
                stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]  # AttributeError below
        except (AttributeError, ValueError):  # not a text stream that can be reconfigured
            pass


def caused_by_interrupt(err: BaseException) -> bool:
    """``err`` was raised because of a ``KeyboardInterrupt`` (its cause or context, at any depth)."""
    seen = set()
    at: BaseException | None = err
    while at is not None and id(at) not in seen:
        if isinstance(at, KeyboardInterrupt):
            return True
        seen.add(id(at))
        at = at.__cause__ or at.__context__
    return False


def main(argv: list[str] | None = None) -> int:
    replaced: dict = {}
    try:  # from the first line on: an interrupt anywhere before the command is one line and 130 too
        _printable_streams()
        replaced.update(interrupt_on_stop_signals())
        return _main_quiet_pipe(argv)
    except KeyboardInterrupt as err:  # before or after the command's own handling (loading, parsing)
        detail = f" ({err})" if str(err) else ""
        print(f"robot-runtime: interrupted{detail}", file=sys.stderr)
        return 130
    except RuntimeError as err:
        if not caused_by_interrupt(err):
            raise
        # Python wraps an interrupt that lands while a class is being made (a module loading) in
        # a RuntimeError ("Error calling __set_name__"): still a stop signal.
        print("robot-runtime: interrupted", file=sys.stderr)
        return 130
    finally:
        if argv is None:  # the process's own entry: ignored first, so nothing can raise past here
            _ignore_stop_signals_while_exiting()
        else:
            for s, handler in replaced.items():  # an in-process caller gets its own handlers back
                signal.signal(s, handler)


def _ignore_stop_signals_while_exiting() -> None:
    """The command is over (the process's own entry, not an in-process call): a stop signal now
    finds nothing to stop. The interpreter's finalisation puts Python-set handlers back to the
    default (die of the signal: status -15 after a finished job), but leaves ignored ones alone."""
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN)


def _main_quiet_pipe(argv):
    try:
        return _main(argv)
    except BrokenPipeError:
        if not _stdout_closed():
            raise  # some other pipe broke: not the reader going away
        # The reader went away (| head): stop quietly like standard tools. stdout is pointed at
        # /dev/null so the interpreter's own flush at exit does not report the pipe again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def _stdout_closed() -> bool:
    """True when nobody reads stdout any more (a pipe's writing end then polls as an error)."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll() here, or stdout is no real file
        return True


def _main(argv: list[str] | None) -> int:
    from robot_runtime.cli.trials import default_action

    parser = build_parser()
    args = parser.parse_args(default_action(sys.argv[1:] if argv is None else [str(a) for a in argv]))
    logs.configure(logs.level_from(args.verbose, args.quiet, args.log_level))
    for note in getattr(args, "deprecation_notes", []):
        logging.getLogger("robot_runtime.cli").warning("%s", note)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from robot_runtime.app.signals import StopSignals
    from robot_runtime.core.files import release_all_outputs

    try:
        # Every command, whatever it is doing: SIGTERM and SIGHUP end it as Ctrl-C does (one
        # line, status 130); the control loop's own scope turns them into a stop at a step boundary.
        with StopSignals():
            status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handling above, not at exit
        return status
    except ConfigError as err:
        print(f"robot-runtime: configuration error: {err}", file=sys.stderr)
        return 2
    except InputError as err:
        print(f"robot-runtime: {err}", file=sys.stderr)
        return 2
    except MissingDependencyError as err:
        print(f"robot-runtime: {err}", file=sys.stderr)
        return 2
    except DeviceStartError as err:  # the device named cannot be opened: fix it or the setting, then retry
        print(f"robot-runtime: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # Ctrl-C, or a stop signal that aborted at once (app.signals)
        detail = f" ({err})" if str(err) else ""
        print(f"robot-runtime: interrupted{detail}", file=sys.stderr)
        return 130
    except RobotRuntimeError as err:
        print(f"robot-runtime: {err}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader of our output went away (| head): main() ends quietly
        raise
    except OSError as err:  # a file or device failed outside the checks: one line, not a traceback
        where = f" ({err.filename})" if err.filename else ""
        print(f"robot-runtime: {err.strerror or err}{where}", file=sys.stderr)
        return 1
    finally:
        release_all_outputs()  # the command's output locks (in-process callers run several commands)


if __name__ == "__main__":
    sys.exit(main())
