"""What every command does the same way: --version, -v/-q/--log-level, a closed pipe, progress, --json,
one spelling per idea (the old ones kept with a note), config-keys, and ``--set`` messages."""

from __future__ import annotations

import json
import logging
import os
import pty
import re
import subprocess
import sys
import termios
import threading

import pytest

from robot_runtime import __version__
from robot_runtime.app import config as config_mod
from robot_runtime.app.records import RunInfo, StepRecord
from robot_runtime.cli import build_parser, logs, main, progress
from robot_runtime.cli.config_cmd import all_keys
from robot_runtime.cli.progress import RunProgress
from robot_runtime.core.schema import build
from robot_runtime.drivers import registry
from robot_runtime.swarm import config as swarm_config
from tests.support import ROOT, run_cli, start_cli

STAMP = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3} robot-runtime: ")
#: --set that makes the real explorer's file run in simulation: one backend with settings is switched.
SIMULATE_TURTLEBOT = [
    "--config",
    "turtlebot2",
    "--set",
    "backends.base.backend=sim",
    "--set",
    "backends.microphone.backend=sim",
    "--set",
    "control.turn_mode=instant",
]


def test_version_prints_the_package_version():
    res = run_cli("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"robot-runtime {__version__}"


def test_log_options_work_before_and_after_the_command():
    # The backend switch logs one warning: shown by default, gone with -q, either side of "run".
    plain = run_cli("run", *SIMULATE_TURTLEBOT, "--duration", "1", "--clock", "sim")
    assert plain.returncode == 0, plain.stderr
    assert plain.stderr.count("robot-runtime: warning: --set backends.base.backend=sim") == 1
    for argv in (["-q", "run"], ["run", "-q"], ["--log-level", "ERROR", "run"], ["run", "--log-level", "error"]):
        res = run_cli(*argv, *SIMULATE_TURTLEBOT, "--duration", "1", "--clock", "sim")
        assert res.returncode == 0 and res.stderr == "", (argv, res.stderr)
    # -v before the command is not undone by the subcommand's own (absent) -v.
    assert build_parser().parse_args(["-v", "run"]).verbose == 1
    assert build_parser().parse_args(["run", "-vv"]).verbose == 2
    assert logs.level_from(0, False, None) == logging.WARNING and logs.level_from(1) == logging.INFO
    assert logs.level_from(2) == logging.DEBUG and logs.level_from(quiet=True) == logging.ERROR
    assert logs.level_from(2, True, "warning") == logging.WARNING


def test_logging_is_configured_once_and_python_warnings_use_it(capsys):
    # An earlier in-process main() (tests/test_bad_input.py) left logging's capture switched on
    # under another test's warnings context; start from no capture, as a new process does.
    logging.captureWarnings(False)
    root = logging.getLogger()
    before = list(root.handlers)
    try:
        for _ in range(2):
            assert main(["config", "keys"]) == 0
        ours = [h for h in root.handlers if h not in before]
        assert len(ours) == 1  # a second command in the same process replaced the first's handler
        logging.getLogger("robot_runtime.test").info("hidden at the default level")
        import warnings

        warnings.warn("a library's warning", UserWarning, stacklevel=1)
        err = capsys.readouterr().err
        assert "hidden" not in err and "robot-runtime: warning: " in err and "a library's warning" in err
    finally:
        for h in list(root.handlers):
            if h not in before:
                root.removeHandler(h)
        logging.captureWarnings(False)


def test_wall_clock_runs_stamp_their_log_lines_and_say_run_time():
    # 1 s: one block mean, the shortest run that is accepted
    wall = run_cli("run", *SIMULATE_TURTLEBOT, "--duration", "1", "--clock", "wall")
    sim = run_cli("run", *SIMULATE_TURTLEBOT, "--duration", "1", "--clock", "sim")
    assert wall.returncode == 0 and sim.returncode == 0, (wall.stderr, sim.stderr)
    (wall_line,) = wall.stderr.splitlines()
    (sim_line,) = sim.stderr.splitlines()
    assert STAMP.match(wall_line) and not STAMP.match(sim_line)
    assert "run time" in wall.stdout and "simulated time" not in wall.stdout
    assert "simulated time" in sim.stdout and "run time" not in sim.stdout
    assert json.loads(run_cli("run", "--duration", "1", "--clock", "wall", "--json").stdout)["clock"] == "wall"


@pytest.mark.parametrize("argv", [["config-keys"], ["run", "--duration", "2"], ["run", "--duration", "2", "--json"]])
def test_a_closed_pipe_ends_quietly_with_status_0(argv):
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line, as after `| head -0`
    proc = start_cli(*argv, stdout=write_end, cwd=ROOT)
    os.close(write_end)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and err == "", err


def test_progress_bars_only_on_a_terminal():
    args = ["swarm", "--reps", "2", "--set", "swarm.duration_s=30", "--seed", "3"]
    piped = run_cli(*args)
    assert piped.returncode == 0, piped.stderr
    assert "\r" not in piped.stderr and "chunk" not in piped.stderr
    # The same command with stderr on a terminal (80 columns) draws its bar there.
    main_fd, tty_fd = pty.openpty()
    termios.tcsetwinsize(tty_fd, (24, 80))
    drawn: list[bytes] = []

    def read_terminal() -> None:  # concurrently: what a closed terminal still held may be lost
        try:
            while chunk := os.read(main_fd, 4096):
                drawn.append(chunk)
        except OSError:  # the other end is closed
            pass

    reader = threading.Thread(target=read_terminal, daemon=True)
    reader.start()
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot_runtime", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=tty_fd, text=True
    )
    out, _ = proc.communicate(timeout=120)
    os.close(tty_fd)
    reader.join(10)
    os.close(main_fd)
    assert proc.returncode == 0 and "robots within d_r" in out
    assert b"\r" in b"".join(drawn) and b"run/s" in b"".join(drawn)  # runs done, with a rate and the time left


def _records(n_steps: int, every: int = 40):
    for step in range(0, n_steps, every):
        yield StepRecord(
            step=step,
            time_s=step * 0.025,
            x_m=0,
            y_m=0,
            heading_rad=0,
            sample=1,
            filtered=1,
            gradient=0,
            probability=0,
            action="forward",
            overruns=step // 400,
        )


def test_a_long_run_without_a_terminal_writes_progress_lines(caplog):
    info = RunInfo(robot_name="explorer", role="explorer", dt_s=0.025, threshold_level=1, work_area_radius_m=1)
    logs.configure(logging.WARNING)
    try:
        lines = RunProgress(600, "wall", terminal=False, line_every_s=0.0)
        with caplog.at_level(logging.INFO, logger=logs.PROGRESS):
            lines.on_start(info)
            for record in _records(1200):
                lines.on_step(record)
            lines.close()
        assert lines.lines == 30 and lines._bar is None
        assert "explorer: 10 s of 600 s (2%), 1 loop overruns so far" in caplog.text
        # On a terminal: a bar for a long run, nothing for a short one; -q: neither bar nor lines.
        assert RunProgress(600, "wall", terminal=True).use_bar and not RunProgress(5, "wall", terminal=True).use_bar
        assert RunProgress(60, "sim", terminal=True).use_bar is False
        # Counted work (the swarm commands) follows the same policy: lines without a terminal.
        counted = progress.bar(40, "reproduce", initial=4, terminal=False, line_every_s=0.0)
        with caplog.at_level(logging.INFO, logger=logs.PROGRESS):
            counted.update(8)
            progress.bar(None, "design", terminal=False, line_every_s=0.0).update(3)
        assert "reproduce: 12 of 40 runs done (30%)" in caplog.text and "design: 3 runs done" in caplog.text
        assert counted.lines.count == 1
        logs.configure(logging.ERROR)
        quiet = RunProgress(600, "wall", terminal=False, line_every_s=0.0)
        assert not quiet.use_lines and not quiet.use_bar
        assert not progress.bar(40, "swarm", terminal=False, line_every_s=0.0).lines.enabled
    finally:
        logs.configure(logging.WARNING)
        for h in list(logging.getLogger().handlers):
            if isinstance(h.formatter, type(logs._formatter)):
                logging.getLogger().removeHandler(h)
        logging.captureWarnings(False)


#: Commands that print no summary: tools whose output is already the data, or that stream.
NO_SUMMARY = {"kobuki decode", "kobuki encode", "kobuki monitor", "kobuki emulate"}


def _leaf_parsers(parser, prefix=""):
    import argparse

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix.strip(), parser
        return
    for name, sub in subs[0].choices.items():
        if f"{prefix} {name}".strip().startswith("kobuki encode"):
            yield "kobuki encode", sub
            continue
        yield from _leaf_parsers(sub, f"{prefix} {name}")


def test_every_command_with_a_summary_takes_json_and_old_spellings_are_hidden():
    leaves = dict(_leaf_parsers(build_parser()))
    assert {
        "run",
        "nest",
        "swarm",
        "reproduce",
        "design",
        "calibrate record",
        "calibrate fit",
        "calibrate threshold",
        "audio level",
        "config init",
        "config-keys",
    } <= set(leaves)
    for name, parser in leaves.items():
        options = {o for a in parser._actions for o in a.option_strings}
        assert ("--json" in options) != (name in NO_SUMMARY), name
        assert {"-v", "-q", "--log-level"} <= options, name
        shown = parser.format_help()
        for old in ("--telemetry-record", "--telemetry-run", "--runs "):
            assert old not in shown, (name, old)
    # The same idea, the same flag: repetitions are --reps, a telemetry recording is --record.
    for name in ("swarm", "reproduce", "design", "calibrate record"):
        assert "--reps" in leaves[name].format_help()
    for name in ("run", "nest", "swarm"):
        assert "--record FILE.rrd" in leaves[name].format_help()


def test_old_spellings_still_work_with_one_deprecation_note(tmp_path):
    new = run_cli("calibrate", "record", "--reps", "2", "--yes", "--start-distance", "3", "--out", tmp_path / "new")
    old = run_cli("calibrate", "record", "--runs", "2", "--yes", "--start-distance", "3", "--out", tmp_path / "old")
    assert new.returncode == 0 and old.returncode == 0, old.stderr
    assert len(list((tmp_path / "old").glob("walkin_*.csv"))) == 2 == len(list((tmp_path / "new").glob("*.csv")))
    assert old.stderr.count("robot-runtime: warning: --runs is deprecated") == 1 and "use --reps" in old.stderr
    assert "deprecated" not in new.stderr
    args = swarm_args = build_parser().parse_args(["swarm", "--telemetry-record", "x.rrd", "--telemetry-run", "1"])
    assert (args.record, args.record_run) == ("x.rrd", 1) and swarm_args.command == "swarm"


def test_json_results_of_the_summary_commands(tmp_path):
    cases = {
        "run": ["run", "--duration", "3", "--json"],
        "nest": ["nest", "--duration", "3", "--json"],
        "swarm": ["swarm", "--reps", "2", "--set", "swarm.duration_s=20", "--json"],
        "record": [
            "calibrate",
            "record",
            "--reps",
            "2",
            "--yes",
            "--start-distance",
            "8",
            "--out",
            tmp_path / "walkin",
            "--json",
        ],
        "keys": ["config-keys", "--json"],
        "init": ["config", "init", "nest", tmp_path, "--json"],
    }
    out = {}
    for name, argv in cases.items():
        res = run_cli(*argv)
        assert res.returncode == 0, (name, res.stderr)
        out[name] = json.loads(res.stdout)  # stdout is one JSON document, nothing else
    assert out["run"]["steps"] == 120 and out["run"]["clock"] == "sim" and "share_inside_dc" in out["run"]
    assert out["nest"]["steps"] == 120
    assert out["swarm"]["runs"] == 2 and len(out["swarm"]["within"]["mean"]) == len(out["swarm"]["within"]["dr"])
    assert len(out["record"]["runs"]) == 2 and out["record"]["status"] == 0
    assert all(r["rows"] > 100 and r["fault"] is None for r in out["record"]["runs"])
    assert {"key": "control.work_area_radius_m", "default": 10.0}.items() <= next(
        r for r in out["keys"] if r["key"] == "control.work_area_radius_m"
    ).items()
    assert out["init"]["written"] == [str(tmp_path / "nest.yaml")]
    fit = run_cli("calibrate", "fit", tmp_path / "walkin", "--out", tmp_path / "m.yaml", "--json")
    assert fit.returncode == 0, fit.stderr
    fitted = json.loads(fit.stdout)
    assert fitted["written"] == [str(tmp_path / "m.yaml")] and fitted["model"]["A0"] > 0
    thr = run_cli("calibrate", "threshold", "--model", tmp_path / "m.yaml", "--dc", "2", "--json")
    assert thr.returncode == 0, thr.stderr
    result = json.loads(thr.stdout)
    assert result["dc_m"] == 2 and result["key"] == "control.threshold_level" and result["threshold_level"] > 0


def _dig(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def test_config_keys_lists_every_key_with_the_default_a_run_really_uses():
    rows = all_keys()
    keys = {r["key"] for r in rows}
    defaults = config_mod.from_mapping({})
    swarm_defaults = swarm_config.load_config({"swarm": {"duration_s": 10}})
    for r in rows:
        key, default = r["key"], r["default"]
        if "backend" in r:
            settings = build(registry.config_class(key.split(".")[1], r["backend"]), {})
            assert getattr(settings, key.rsplit(".", 1)[1]) == default, key
        elif key.startswith("swarm."):
            if key != "swarm.duration_s":  # given above: it has no default of its own
                assert _dig(swarm_defaults, key) == default, key
        elif key.endswith(".backend"):
            assert _dig(defaults, key.rsplit(".", 1)[0]).name == default
        elif key != "sound_model.include":
            assert _dig(defaults, key) == default, key
    assert defaults.work_area_radius_m == 10.0 and {"swarm.robots", "swarm.targets.count"} <= keys
    assert {"backends.base.port", "backends.microphone.gain", "backends.microphone.dropouts"} <= keys
    # Every section's every field is listed (nothing of the loader is missing from the list).
    from robot_runtime.core.schema import describe

    assert {k.key for k in describe(config_mod.RobotSections())} <= keys
    assert {k.key for k in describe(swarm_config.SwarmSection, "swarm")} <= keys


def test_a_bad_set_names_the_command_line_and_a_bad_file_names_the_file(tmp_path):
    res = run_cli("run", "--set", "control.multiplier_M=0.5", "--duration", "1")
    assert res.returncode == 2
    assert res.stderr.strip() == (
        "robot-runtime: configuration error: command line (--set control.multiplier_M=0.5): "
        "control.multiplier_M: 0.5 is out of range: must be >= 1"
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text("control:\n  multiplier_M: 0.5\n")
    res = run_cli("run", "--config", bad, "--set", "robot.speed_m_s=0.3", "--duration", "1")
    assert res.returncode == 2 and f"{bad}: control.multiplier_M: 0.5" in res.stderr
    # A section-wide rule broken by a --set names both.
    res = run_cli("swarm", "--config", "sim", "--set", "control.threshold_level=150", "--reps", "2")
    assert res.returncode == 2 and "with --set control.threshold_level=150: control:" in res.stderr


def test_switching_a_backend_drops_the_old_backends_keys_with_one_note(caplog):
    data = {
        "backends": {
            "base": {"backend": "kobuki", "port": "/dev/kobuki", "use_gyro": False},
            "microphone": "sounddevice",
        }
    }
    with caplog.at_level(logging.WARNING, logger="robot_runtime.app.config"):
        out = config_mod.apply_overrides(
            data, ["backends.base.max_speed_m_s=1.5", "backends.base.backend=sim", "backends.microphone.backend=sim"]
        )
    assert out["backends"] == {"base": {"backend": "sim", "max_speed_m_s": 1.5}, "microphone": {"backend": "sim"}}
    assert len(caplog.records) == 1 and "port, use_gyro" in caplog.text and "kobuki" in caplog.text
    assert data["backends"]["base"]["port"] == "/dev/kobuki"  # the file's data is not changed
    cfg = config_mod.from_mapping(out)
    assert cfg.backends.base.name == "sim" and cfg.backends.base.settings.max_speed_m_s == 1.5
    caplog.clear()
    same = config_mod.apply_overrides(data, ["backends.base.backend=kobuki", "backends.base.port=/tmp/k"])
    assert same["backends"]["base"] == {"backend": "kobuki", "port": "/tmp/k", "use_gyro": False}
    assert not caplog.records  # the same backend again: nothing dropped, nothing said
