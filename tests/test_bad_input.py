"""Every command, walked with bad input: one line on stderr, exit status 2, no traceback, nothing lost.

The walk is built from the parser itself, so a new command or option is covered as soon as it
exists (and ``test_every_option_is_walked`` fails until it is classified here):

- usage: an unknown option for every command;
- numbers: every numeric option and argument given ``nan``, ``1e999``, a word and (for whole
  numbers) ``1.5``; the message names the option;
- input files: every option that reads a file given a missing file, a folder, ``/dev/zero``,
  text that is not UTF-8, a file over the size limit, YAML nested too deeply and an alias bomb;
- output paths: every option that writes given a folder that takes no files, a path below a
  file and, for files, an existing file without ``--force`` (which must be left as it was);
- ``--set``: every numeric configuration key of ``run`` and ``swarm`` given ``nan``, ``1e999``
  and a word;
- representative cases of issue 14: physically impossible settings, sizes that cannot fit in
  memory, resources that are not there, and numbers such as ``1e5`` that must be accepted.

Commands run in-process (``robot_runtime.cli.main``), so the module takes seconds; an exception
escaping ``main`` is exactly the traceback a user would have seen.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import typing

import pytest

from robot_runtime.app import config as config_mod
from robot_runtime.cli import build_parser, main
from robot_runtime.cli.shared_options import _Deprecated
from robot_runtime.core.schema import describe
from robot_runtime.swarm.config import SwarmSection

pytestmark = pytest.mark.timeout(60)  # a bad value that is accepted may start a run that never ends


def _leaves(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
        return
    for action in subs:
        for name, sub in action.choices.items():
            yield from _leaves(sub, (*path, name))


COMMANDS = dict((" ".join(path), parser) for path, parser in _leaves(build_parser()))

#: A valid command line per command: the walk changes one option of it at a time.
BASE = {
    "run": ["--duration", "1"],
    "nest": ["--duration", "1"],
    "config-keys": [],
    "config keys": [],
    "config init": ["sim", "{tmp}/init"],
    "calibrate record": ["--out", "{tmp}/walk", "--reps", "1", "--yes", "--start-distance", "1"],
    "calibrate fit": ["{tmp}/walkin.csv", "--out", "{tmp}/fitted.yaml"],
    "calibrate threshold": ["--model", "{tmp}/model.yaml", "--dc", "5"],
    "kobuki decode": ["AA", "55", "03", "04", "01", "03", "05"],
    "kobuki encode base-control": ["200", "0"],
    "kobuki encode twist": ["0.3", "0.5"],
    "kobuki encode sound": ["440", "100"],
    "kobuki encode sequence": ["1"],
    "kobuki encode request-extra": ["0x01"],
    "kobuki encode gp-output": ["0x00F0"],
    "kobuki encode get-gain": [],
    "kobuki encode set-gain": ["1", "100000", "100", "2000"],
    "kobuki monitor": ["loop://", "--count", "1"],
    "kobuki emulate": ["--duration", "0.1"],
    "audio devices": [],
    "audio level": ["--duration", "0.1"],
    "audio noise": ["--duration", "0.1"],
    "reproduce": ["containment", "--reps", "2", "--out", "{tmp}/results"],
    "swarm": ["--reps", "2", "--set", "swarm.duration_s=10"],
    "design": ["--dw", "14", "--reps", "2", "--duration", "10"],
    "trials run": ["--out", "{tmp}/trials", "--reps", "1", "--duration", "1", "--yes", "--pause", "0"],
    "trials import-track": ["{tmp}/no-series", "{tmp}/walkin.csv", "--robot-id", "1", "--nest", "0,0"],
    "trials analyze": ["{tmp}/no-series"],
}

#: Options that read a file, by command (a positional argument by its name).
INPUTS = {
    ("run", "--config"),
    ("nest", "--config"),
    ("swarm", "--config"),
    ("calibrate record", "--config"),
    ("calibrate threshold", "--model"),
    ("calibrate fit", "files"),
    ("reproduce", "name"),
    ("kobuki decode", "--file"),
    ("trials run", "--plan"),
    ("trials run", "--config"),
    ("trials import-track", "file"),
    ("trials import-track", "--layout"),
    ("trials analyze", "--sim"),
    ("design", "--config"),
}
#: Options that write a file (a folder: OUTPUT_DIRS); "force" when an existing file needs --force,
#: "kept" when it is never replaced.
OUTPUT_FILES = {
    ("run", "--log"): "force",
    ("run", "--record"): "force",
    ("nest", "--record"): "force",
    ("nest", "--log"): "force",
    ("calibrate fit", "--out"): "force",
    ("calibrate fit", "--plot"): "force",
    ("swarm", "--record"): "force",
    ("kobuki emulate", "--link"): "kept",
}
OUTPUT_DIRS = {
    ("calibrate record", "--out"),
    ("reproduce", "--out"),
    ("swarm", "--out"),
    ("design", "--out"),
    ("config init", "dir"),
    ("trials run", "--out"),
    ("trials analyze", "--out"),
}
#: Arguments taken as text but read as numbers by the command.
NUMERIC_TEXT = {
    ("kobuki encode sequence", "number"),
    ("kobuki encode request-extra", "flags"),
    ("kobuki encode gp-output", "bits"),
    *(("kobuki encode set-gain", n) for n in ("type", "p", "i", "d")),
}
#: Everything else: flags, choices (argparse checks them), --set (walked below) and text options
#: with their own cases in REPRESENTATIVE.
OTHER = {
    "--json",
    "--force",
    "--resume",
    "--yes",
    "--commands",
    "--note",
    "--clock",
    "--telemetry",
    "--loss",
    "--weighting",
    "--set",
    "--telemetry-url",
    "--recording-id",
    "--robot-name",
    "--scheduler",
    "--initial",
    "--device",
    "--distribution",
    "--firmware",
    "hex",
    "port",
    "--format",
    "name",
    "-v",
    "-q",
    "--log-level",
    "--start-pose",
    "--condition",
    "--order",
    "folder",
    "--robot",
    "--robot-id",
    "--nest-id",
    "--nest",
    "--preset",
    "--time-col",
    "--id-col",
    "--x-col",
    "--y-col",
    "--heading-col",
    "--length-unit",
    "--time-unit",
    "--heading-unit",
}


def _name(action: argparse.Action) -> str:
    return action.option_strings[0] if action.option_strings else action.dest


def _actions(command: str):
    """The options of ``command``; a deprecated alias is walked under its new name."""
    for action in COMMANDS[command]._actions:
        if not isinstance(action, argparse._HelpAction | argparse._VersionAction | _Deprecated):
            yield action


def _is_number(command: str, action: argparse.Action) -> bool:
    return (
        action.type in (int, float)
        or getattr(action.type, "__name__", "") in ("integer", "number")
        or (command, _name(action)) in NUMERIC_TEXT
    )


def _is_integer(command: str, action: argparse.Action) -> bool:
    return (
        action.type is int
        or getattr(action.type, "__name__", "") == "integer"
        or (command, _name(action)) in NUMERIC_TEXT
    )


#: Options that replace the base's input rather than join it.
ALONE = {("kobuki decode", "--file")}


def _with(command: str, option: str, value: str) -> list[str]:
    """BASE of ``command`` with ``option`` (a flag or a positional's name) set to ``value``."""
    if (command, option) in ALONE:
        return [option, value]
    argv = list(BASE[command])
    positionals = [a.dest for a in _actions(command) if not a.option_strings]
    if not option.startswith("-"):
        if option in ("files", "name"):  # the first positional of the base
            return [value, *argv[1:]]
        argv[positionals.index(option)] = value
        return argv
    if option in argv:
        argv[argv.index(option) + 1] = value
        return argv
    return [*argv, option, value]


# ---------------------------------------------------------------------------------------------
# Running a command in-process
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The base's valid files and the bad inputs, in one folder per module."""
    from robot_runtime.calibration.walkin_csv import WalkinWriter
    from robot_runtime.model.sound_model import SoundModel

    tmp = tmp_path_factory.mktemp("bad_input")
    (tmp / "model.yaml").write_text("A0: 140.5\nalpha_per_m: 0.12\nAe: 48.2\nsigma: 0.06\n")
    model = SoundModel()
    with WalkinWriter(tmp / "walkin.csv", {"run": "1 of 1"}) as writer:
        for k in range(200):
            d = 15.0 - 0.07 * k
            writer.write(0.025 * k, d, float(model.level(d)))
    (tmp / "latin1.yaml").write_bytes(b"robot: {name: caf\xe9}\n")
    (tmp / "deep.yaml").write_text("run: " + "[" * 5000 + "]" * 5000 + "\n")
    bomb = ['a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, 10):
        name, prev = chr(ord("a") + i), chr(ord("a") + i - 1)
        bomb.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    (tmp / "bomb.yaml").write_text("\n".join(bomb) + "\n")
    (tmp / "big.yaml").write_text("# padding\n" * 200_000)  # 2 MB of comments: valid YAML, far too large
    (tmp / "include-zero.yaml").write_text("sound_model: {include: /dev/zero}\n")
    (tmp / "experiment-include-zero.yaml").write_text(
        "name: x\nreport: containment\nbase: {sound_model: {include: /dev/zero}, swarm: {duration_s: 10}}\n"
    )
    (tmp / "afolder").mkdir()
    (tmp / "existing.out").write_text("keep me\n")
    return tmp


def run_main(capsys, argv, files):
    """(exit status, stdout, stderr) of ``robot-runtime ARGV``; ``{tmp}`` is the files folder."""
    argv = [str(a).replace("{tmp}", str(files)) for a in argv]
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exit_:  # argparse's usage errors
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def assert_refused(result, *names: str) -> str:
    status, out, err = result
    assert "Traceback" not in err, err
    assert status == 2, (status, out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    if names:
        assert any(n in lines[0] for n in names), (names, lines[0])
    return lines[0]


# ---------------------------------------------------------------------------------------------
# The walk
# ---------------------------------------------------------------------------------------------


def test_every_command_and_option_is_walked():
    """A new command needs a BASE line, a new option a class here: then the walk covers it."""
    assert set(COMMANDS) == set(BASE), set(COMMANDS) ^ set(BASE)
    unclassified = []
    for command in COMMANDS:
        for action in _actions(command):
            name = _name(action)
            known = (
                _is_number(command, action)
                or (command, name) in INPUTS
                or (command, name) in OUTPUT_FILES
                or (command, name) in OUTPUT_DIRS
                or name in OTHER
            )
            if not known:
                unclassified.append((command, name))
    assert not unclassified, f"classify these options in tests/test_bad_input.py: {unclassified}"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_usage_an_unknown_option(command, capsys, files):
    line = assert_refused(run_main(capsys, [*command.split(), *BASE[command], "--no-such-option"], files))
    assert "--no-such-option" in line and "--help" in line


NUMBER_CASES = []
for _command in sorted(COMMANDS):
    for _action in _actions(_command):
        if _is_number(_command, _action):
            values = ["nan", "1e999", "lots"] + (["1.5"] if _is_integer(_command, _action) else [])
            NUMBER_CASES += [(_command, _name(_action), v) for v in values]


@pytest.mark.parametrize(
    "command, option, value", NUMBER_CASES, ids=[f"{c}-{o}-{v}".replace(" ", "_") for c, o, v in NUMBER_CASES]
)
def test_numbers_nan_infinite_words_fractions(command, option, value, capsys, files):
    argv = [*command.split(), *_with(command, option, value)]
    assert_refused(run_main(capsys, argv, files), option, option.lstrip("-").replace("-", "_"), value)


INPUT_KINDS = {
    "missing": "{tmp}/no-such-file.yaml",
    "folder": "{tmp}/afolder",
    "device": "/dev/zero",
    "not-utf8": "{tmp}/latin1.yaml",
    "too-large": "{tmp}/big.yaml",
    "too-deep": "{tmp}/deep.yaml",
    "alias-bomb": "{tmp}/bomb.yaml",
    "includes-dev-zero": "{tmp}/include-zero.yaml",
}
#: What each reader cannot be given: a capture is binary (any bytes, any size, streamed), a walk-in is
#: CSV (its YAML-specific cases are just malformed CSV), an experiment file has no sound model to include.
INPUT_SKIP = {
    "kobuki decode": {"not-utf8", "too-large", "too-deep", "alias-bomb", "includes-dev-zero"},
    "calibrate fit": {"too-deep", "alias-bomb", "includes-dev-zero"},
    "calibrate threshold": {"includes-dev-zero"},
    # plan, layout and tracker files have no includes; a tracker file and --sim are CSV
    "trials run": {"includes-dev-zero"},
    "trials import-track": {"includes-dev-zero"},
    "trials analyze": {"includes-dev-zero"},
}
#: An experiment file includes a sound model inside its base.
INPUT_AS = {("reproduce", "includes-dev-zero"): "{tmp}/experiment-include-zero.yaml"}
INPUT_CASES = [(c, o, k) for c, o in sorted(INPUTS) for k in INPUT_KINDS if k not in INPUT_SKIP.get(c, ())]


@pytest.mark.parametrize(
    "command, option, kind", INPUT_CASES, ids=[f"{c}-{o}-{k}".replace(" ", "_") for c, o, k in INPUT_CASES]
)
def test_input_files(command, option, kind, capsys, files):
    path = INPUT_AS.get((command, kind), INPUT_KINDS[kind])
    argv = [*command.split(), *_with(command, option, path)]
    line = assert_refused(run_main(capsys, argv, files))
    if kind in ("device", "includes-dev-zero"):
        assert "/dev/zero" in line and "device" in line


OUTPUT_KINDS = {"no-folder": "/proc/no-such-dir/out", "below-a-file": "/dev/null/out"}


def _output_cases():
    for (command, option), force in sorted(OUTPUT_FILES.items()):
        suffix = (
            ".rrd" if "record" in option else ".csv" if option == "--log" else ".png" if option == "--plot" else ".yaml"
        )
        for kind, path in OUTPUT_KINDS.items():
            yield command, option, kind, path + suffix
        if force:
            yield command, option, "exists", "{tmp}/existing" + suffix
    for command, option in sorted(OUTPUT_DIRS):
        for kind, path in OUTPUT_KINDS.items():
            yield command, option, kind, path
        yield command, option, "is-a-file", "{tmp}/existing.out"


OUTPUT_CASES = list(_output_cases())


@pytest.mark.parametrize(
    "command, option, kind, path", OUTPUT_CASES, ids=[f"{c}-{o}-{k}".replace(" ", "_") for c, o, k, _ in OUTPUT_CASES]
)
def test_output_paths_are_checked_before_the_work(command, option, kind, path, capsys, files):
    target = path.replace("{tmp}", str(files))
    if kind == "exists":
        with open(target, "w") as fh:
            fh.write("keep me\n")
    before = sorted(os.listdir(files))
    argv = [*command.split(), *_with(command, option, path)]
    assert_refused(run_main(capsys, argv, files), option)
    if kind == "exists":  # nothing lost: the file is as it was
        with open(target) as fh:
            assert fh.read() == "keep me\n"
    assert sorted(os.listdir(files)) == before  # and nothing was started beside it


def _numeric_keys(cls, section: str) -> list[str]:
    keys = []
    for key, _, _ in describe(cls, section):
        node = cls
        for part in key.split(".")[1:]:
            node = typing.get_type_hints(node)[part] if dataclasses.is_dataclass(node) else None
        if node in (float, int, float | None, int | None):
            keys.append(key)
    return keys


SET_CASES = [("run", key) for section, cls in config_mod._SECTIONS.items() for key in _numeric_keys(cls, section)]
SET_CASES += [("swarm", key) for key in _numeric_keys(SwarmSection, "swarm")]


@pytest.mark.parametrize("value", ["nan", "1e999", "lots"])
@pytest.mark.parametrize("command, key", SET_CASES, ids=[f"{c}-{k}" for c, k in SET_CASES])
def test_set_numeric_keys(command, key, value, capsys, files):
    base = [] if key == "run.duration_s" else BASE[command]  # --duration would override it
    argv = [command, *base, "--set", f"{key}={value}"]
    if key.startswith("control.") and key.endswith(("work_area_radius_m", "threshold_level")):
        argv += [
            "--set",
            "control.work_area_radius_m=null",
            "--set",
            "control.threshold_level=null",
            "--set",
            f"{key}={value}",
        ]
    assert_refused(run_main(capsys, argv, files), key.split(".")[-1])


# ---------------------------------------------------------------------------------------------
# Representative cases of issue 14 (category, command line, words the message must contain)
# ---------------------------------------------------------------------------------------------

REPRESENTATIVE = [
    ("usage", ["run", "--start-pose", "1,2"], "X,Y,HEADING_DEG"),
    ("usage", ["run", "--start-pose", "1,nan,0"], "X,Y,HEADING_DEG"),
    # physically impossible settings, refused when the configuration is loaded
    ("physics", ["run", "--set", "control.work_area_radius_m=null", "--set", "control.threshold_level=500"], "A(0)"),
    (
        "physics",
        [
            "run",
            "--set",
            "world.walls.kind=rectangle",
            "--set",
            "world.walls.min_xy_m=[5, 5]",
            "--set",
            "world.walls.max_xy_m=[-5, -5]",
        ],
        "lower-left",
    ),
    (
        "physics",
        [
            "run",
            "--set",
            "world.walls.kind=circle",
            "--set",
            "world.walls.radius_m=5",
            "--set",
            "world.start_distance_m=[50, 60]",
        ],
        "outside the wall",
    ),
    ("physics", ["run", "--set", "world.walls.kind=circle", "--set", "world.walls.center_xy_m=[50, 0]"], "nest starts"),
    (
        "physics",
        [
            "run",
            "--set",
            "nest.motion=sweep",
            "--set",
            "nest.speed_fraction=0.1",
            "--set",
            "nest.sweep_min_xy_m=[10, 10]",
            "--set",
            "nest.sweep_max_xy_m=[0, 0]",
        ],
        "sweep_min_xy_m",
    ),
    ("physics", ["run", "--set", "control.rate_hz=1e-9"], "control step"),
    ("physics", ["run", "--set", "control.stale_sample_s=1e-6"], "stale"),
    ("physics", ["run", "--set", "control.work_area_radius_m=1e4"], "ambient"),
    ("physics", ["run", "--set", "run.duration_s=1.0e+300"], "run.duration_s"),
    ("physics", ["run", "--duration", "0.5"], "block mean"),
    ("physics", ["swarm", "--set", "control.rate_hz=1e-4"], "control step"),
    ("physics", ["swarm", "--set", "swarm.duration_s=1e12"], "swarm.duration_s"),
    ("physics", ["design", "--dw", "14", "--vn", "1e-9"], "line"),
    ("physics", ["calibrate", "threshold", "--model", "{tmp}/model.yaml", "--dw", "nan"], "--dw"),
    ("physics", ["calibrate", "threshold", "--model", "{tmp}/model.yaml", "--dw", "3"], "--dw"),
    # sizes that cannot fit in memory: refused with an estimate before anything is allocated
    ("memory", ["swarm", "--set", "swarm.robots=1e9"], "GB"),
    ("memory", ["swarm", "--reps", "1000000", "--set", "swarm.duration_s=1e6"], "TB"),
    ("memory", ["design", "--dw", "14", "--reps", "100000", "--duration", "1e6"], "memory"),
    # arguments out of range that used to hang or crash
    ("numbers", ["swarm", "--workers", "-1"], "--workers"),
    ("numbers", ["swarm", "--workers", "100000"], "--workers"),
    ("numbers", ["reproduce", "containment", "--chunk-reps", "0"], "--chunk-reps"),
    ("numbers", ["design", "--dw", "14", "--reps", "0"], "--reps"),
    ("numbers", ["design", "--dw", "14", "--vn", "-1"], "--vn"),
    ("numbers", ["swarm", "--seed", "-1"], "--seed"),
    ("numbers", ["kobuki", "emulate", "--duration", "-1"], "--duration"),
    ("numbers", ["kobuki", "emulate", "--duration", "nan"], "--duration"),
    ("numbers", ["kobuki", "monitor", "loop://", "--count", "-1"], "--count"),
    ("numbers", ["audio", "level", "--duration", "-1"], "--duration"),
    # resources that are not there, found before the work starts
    ("resources", ["swarm", "--scheduler", "nonsense"], "--scheduler"),
    ("resources", ["swarm", "--scheduler", "tcp://"], "--scheduler"),
    ("resources", ["design", "--dw", "14", "--scheduler", "tcp://127.0.0.1:1"], "no Dask scheduler"),
    ("resources", ["reproduce", "containment", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
    ("resources", ["kobuki", "monitor", "{tmp}/no-such-port"], "no-such-port"),
    ("resources", ["run", "--telemetry", "connect", "--telemetry-url", "ftp://x:1"], "--telemetry-url"),
    ("resources", ["run", "--robot-name", "a/b"], "--robot-name"),
    (
        "resources",
        [
            "run",
            "--set",
            "backends.base={backend: kobuki, port: {tmp}/no-such-port}",
            "--set",
            "control.turn_mode=rotate",
            "--clock",
            "wall",
        ],
        "no-such-port",
    ),
    ("resources", ["reproduce", "no-such-experiment"], "known experiments"),
    # --set text that is not KEY=VALUE or not YAML
    ("set", ["run", "--set", "noequals"], "KEY=VALUE"),
    ("set", ["run", "--set", "control.block_size=[1, 2"], "invalid YAML"),
    ("set", ["run", "--set", "run.duration_s=" + "[" * 100 + "]" * 100], "nested"),
]


@pytest.mark.parametrize(
    "category, argv, words", REPRESENTATIVE, ids=[f"{c}-{'_'.join(a)[:60]}" for c, a, _ in REPRESENTATIVE]
)
def test_representative_cases(category, argv, words, capsys, files):
    line = assert_refused(run_main(capsys, argv, files))
    assert words.replace("{tmp}", str(files)) in line, line


def test_numbers_in_exponent_form_are_numbers(capsys, files):
    """YAML 1.1 reads 1e5 as text; a configuration reads it as the number it is."""
    status, out, err = run_main(
        capsys,
        ["run", "--duration", "1e1", "--json", "--set", "control.multiplier_M=1e1", "--set", "control.divisor_D=1.0e3"],
        files,
    )
    assert status == 0, err
    cfg = config_mod.from_mapping(
        config_mod.apply_overrides(
            {}, ["control.multiplier_M=1e1", "run.seed=2E0", "control.divisor_D=1.0e3", "robot.speed_m_s=.5e0"]
        )
    )
    assert (cfg.control.multiplier_M, cfg.control.divisor_D, cfg.run.seed, cfg.robot.speed_m_s) == (10, 1000, 2, 0.5)


# ---------------------------------------------------------------------------------------------
# Issue 24: bad input that got a traceback, a hang or a silent misreading
# ---------------------------------------------------------------------------------------------


def test_rerun_switched_off_in_the_environment_is_refused_before_the_run(capsys, files, monkeypatch, tmp_path):
    pytest.importorskip("rerun")
    monkeypatch.setenv("RERUN", "off")
    line = assert_refused(run_main(capsys, ["run", "--duration", "5", "--record", str(tmp_path / "x.rrd")], files))
    assert "RERUN=off" in line and "--record" in line
    assert not (tmp_path / "x.rrd").exists()


def _experiment(tmp_path, text: str) -> str:
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    return str(path)


GENERIC = """\
name: {name}
report: generic
reps: 2
base: {{swarm: {{duration_s: 20, distances_m: [3]}}}}
axes:
  - {{name: M, key: control.multiplier_M, values: [2, 6]}}
"""

EXPERIMENT_CASES = {
    "name-parent": (GENERIC.format(name="'../../x'"), "plain name"),
    "name-absolute": (GENERIC.format(name="/tmp/x"), "plain name"),
    "name-empty": (GENERIC.format(name="''"), "plain name"),
    "set-not-a-mapping": (
        "name: x\nreport: generic\nreps: 2\nbase: {swarm: {duration_s: 20}}\n"
        "axes:\n  - {name: case, values: [{value: a, set: 5}, {value: b, set: {}}]}\n",
        "'set'",
    ),
    "axis-1-and-1.0": (
        "name: x\nreport: generic\nreps: 2\nbase: {swarm: {duration_s: 20}}\n"
        "axes:\n  - {name: M, key: control.multiplier_M, values: [1, 1.0]}\n",
        "more than once",
    ),
    "same-key-two-axes": (
        "name: x\nreport: generic\nreps: 2\nbase: {swarm: {duration_s: 20}}\n"
        "axes:\n  - {name: A, key: control.multiplier_M, values: [2, 3]}\n"
        "  - {name: B, key: control.multiplier_M, values: [4, 5]}\n",
        "both set",
    ),
    "negative-time": (
        "name: x\nreport: generic\nmeasure: found\nreps: 2\ntimes_s: [-5, 10]\n"
        "base: {swarm: {duration_s: 20, targets: {count: 5, radius_m: 3}}}\n"
        "axes:\n  - {name: M, key: control.multiplier_M, values: [2, 6]}\n",
        "times_s",
    ),
    "time-beyond-run": (
        "name: x\nreport: generic\nmeasure: found\nreps: 2\ntimes_s: [10, 50]\n"
        "base: {swarm: {duration_s: 20, targets: {count: 5, radius_m: 3}}}\n"
        "axes:\n  - {name: M, key: control.multiplier_M, values: [2, 6]}\n",
        "beyond",
    ),
    "paper-wrong-shape": (
        "name: x\nreport: containment\nreps: 2\n"
        "base: {swarm: {duration_s: 20, distances_m: [6, 8]}}\n"
        "axes:\n  - {name: dc, key: control.work_area_radius_m, values: [6, 8]}\n"
        "paper: {mean: [[1, 2, 3]]}\n",
        "paper.mean",
    ),
    "snapshot-cell-out-of-range": (GENERIC.format(name="x") + "snapshot_cell: 7\n", "snapshot_cell"),
    "window-longer-than-run": (GENERIC.format(name="x") + "measure: mean_distance\nwindow_s: 500\n", "window_s"),
    "a-million-cells": (
        "name: x\nreport: generic\nreps: 2\nbase: {swarm: {duration_s: 20}}\naxes:\n"
        f"  - {{name: M, key: control.multiplier_M, values: {list(range(1, 1001))}}}\n"
        f"  - {{name: D, key: control.divisor_D, values: {list(range(1, 1001))}}}\n",
        "1,000,000 cells",
    ),
    "duplicate-key-top": (GENERIC.format(name="x") + "reps: 3\n", "'reps' is given twice"),
    "duplicate-key-section": (
        "name: x\nreport: generic\nreps: 2\nbase:\n  swarm: {duration_s: 20}\n"
        "  swarm: {duration_s: 30}\naxes:\n  - {name: M, key: control.multiplier_M, "
        "values: [2, 6]}\n",
        "'swarm' is given twice",
    ),
}


@pytest.mark.parametrize("case", sorted(EXPERIMENT_CASES))
def test_experiment_files_that_are_meaningless_are_refused(case, capsys, files, tmp_path):
    text, words = EXPERIMENT_CASES[case]
    out = tmp_path / "out"
    line = assert_refused(run_main(capsys, ["reproduce", _experiment(tmp_path, text), "--out", str(out)], files))
    assert words in line, line
    assert not out.exists() or not any(out.rglob("*.json"))  # nothing written, inside --out or outside it


@pytest.mark.parametrize(
    "text, words",
    [
        ("control: {multiplier_M: 010}\n", "octal"),
        ("run: {duration_s: '1:00'}\ncontrol: {turn_angle_std_deg: 1:00}\n", "base-60"),
        ("control: {block_size: 1_000}\n", "underscores"),
        ("backends: {base: {backend: kobuki, guardian: yes}}\n", "boolean"),
        ("control: {multiplier_M: 5}\ncontrol: {divisor_D: 100}\n", "'control' is given twice"),
        ("control:\n  multiplier_M: 5\n  multiplier_M: 6\n", "'multiplier_M' is given twice"),
    ],
    ids=["octal", "sexagesimal", "underscores", "yes", "duplicate-top", "duplicate-in-section"],
)
def test_yaml_1_1_forms_and_duplicate_keys_are_refused(text, words, capsys, files, tmp_path):
    config = tmp_path / "c.yaml"
    config.write_text(text)
    line = assert_refused(run_main(capsys, ["run", "--config", str(config), "--duration", "5"], files))
    assert words in line and str(config) in line, line


def test_a_set_value_in_a_yaml_1_1_form_is_refused(capsys, files):
    line = assert_refused(run_main(capsys, ["run", "--set", "control.multiplier_M=010"], files))
    assert "octal" in line


def test_calibrate_fit_out_equal_to_plot_and_plot_not_an_image(capsys, files):
    walkin = str(files / "walkin.csv")
    line = assert_refused(
        run_main(capsys, ["calibrate", "fit", walkin, "--out", "{tmp}/same.png", "--plot", "{tmp}/same.png"], files)
    )
    assert "--out and --plot name the same file" in line
    line = assert_refused(
        run_main(capsys, ["calibrate", "fit", walkin, "--out", "{tmp}/m.yaml", "--plot", "{tmp}/fit.txt"], files)
    )
    assert "--plot" in line and "image format" in line


@pytest.mark.parametrize("row, words", [("1.0,1_000,50", "not a number"), ("1.0,5e6,50", "beyond 1000 m")])
def test_walkin_rows_misread_or_far_beyond_the_model_are_refused(row, words, capsys, files, tmp_path):
    path = tmp_path / "w.csv"
    path.write_text((files / "walkin.csv").read_text() + row + "\n")
    line = assert_refused(run_main(capsys, ["calibrate", "fit", str(path), "--out", str(tmp_path / "m.yaml")], files))
    assert words in line and "line" in line


@pytest.mark.parametrize("value", ["0", "abc", "-2"])
def test_numba_num_threads_that_numba_cannot_use_is_refused(value, capsys, files, monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", value)
    line = assert_refused(run_main(capsys, ["swarm", "--reps", "2", "--set", "swarm.duration_s=5"], files))
    assert "NUMBA_NUM_THREADS" in line


def test_an_ascii_terminal_without_utf8_mode_gets_the_report_not_a_traceback(cli):
    import os

    env = {
        **os.environ,
        "LANG": "C",
        "LC_ALL": "C",
        "PYTHONUTF8": "0",
        "PYTHONCOERCECLOCALE": "0",
        "PYTHONIOENCODING": "",
    }
    res = cli("swarm", "--reps", "2", "--set", "swarm.duration_s=5", env=env)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert "\\xb1" in res.stdout  # the ± escaped, since the terminal cannot show it


@pytest.mark.parametrize(
    "call, words",
    [
        ("run_study('containment', reps=2.5)", "reps must be a whole number"),
        ("run_study('containment', reps='10')", "reps must be a whole number"),
        ("run_study('containment', reps=0)", "reps must be at least 2"),
        ("run_study('containment', reps=2, seed=1.5)", "seed must be a whole number"),
        ("run_study('containment', reps=2, workers=-1)", "workers must be at least 0"),
        ("run_study('containment', reps=2, fmt='bmp')", "fmt must be one of"),
        ("run_study('containment', reps=2, dpi=0)", "dpi must be"),
        ("run_swarm(reps=1)", "reps must be at least 2"),
        ("run_robot(observers=[object()])", "observers must be RunObserver"),
    ],
    ids=[
        "reps-float",
        "reps-str",
        "reps-0",
        "seed-float",
        "workers-negative",
        "fmt",
        "dpi-0",
        "one-rep-swarm",
        "observers-wrong",
    ],
)
def test_api_arguments_are_checked_with_one_line(call, words):
    from robot_runtime import api  # noqa: F401 - the calls below name it
    from robot_runtime.core.errors import ConfigError

    with pytest.raises(ConfigError) as raised:
        eval(f"api.{call}")  # noqa: S307 - the test's own literal calls
    assert words in str(raised.value) and "\n" not in str(raised.value)


def test_api_observers_none_is_no_observers():
    from robot_runtime import api

    summary = api.run_robot({"run": {"duration_s": 5}}, observers=None)
    assert summary["steps"] == 200


def test_walkins_recorded_with_different_microphones_are_not_fitted_together(capsys, files, tmp_path):
    text = (files / "walkin.csv").read_text()
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("# microphone: sim\n" + text)
    b.write_text("# microphone: audio (gain=1000.0)\n" + text)
    line = assert_refused(
        run_main(capsys, ["calibrate", "fit", str(a), str(b), "--out", str(tmp_path / "m.yaml")], files)
    )
    assert "different microphones" in line and str(b) in line
