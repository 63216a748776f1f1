"""The installable package: one version, the shipped files found through the package, the extras.

The wheel itself is built and installed into fresh environments by ``.ci/run`` (every command
there runs from an empty directory); these tests check, without building, what that relies on:
the package-data globs cover every shipped file, names resolve to the shipped files, the extras
table of ``core.extras`` matches ``pyproject.toml``, the base install runs without any extra,
and a command whose extra is missing stops at once with one line naming it.
"""

from __future__ import annotations

import fnmatch
import os
import re
import tomllib

import pytest

from robot_runtime import __version__
from robot_runtime.core import extras, resources
from tests.support import ROOT, run_python

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
ALL_EXTRA_MODULES = sorted({m for mods in extras.EXTRAS.values() for m in mods} | {"dask_jobqueue", "pyarrow"})


def _requirement_names(requirements: list[str], keep_extras: bool = False) -> set[str]:
    """Distribution names without versions (``dask[distributed]>=1`` -> dask, or dask[distributed])."""
    cut = r"[<>=!~ ;]" if keep_extras else r"[\[<>=!~ ;]"
    return {re.split(cut, r, maxsplit=1)[0].lower() for r in requirements}


def _extra_distributions(extra: str) -> set[str]:
    """The distributions an extra installs, following its references to the project's other extras."""
    names = set()
    for req in PYPROJECT["project"]["optional-dependencies"][extra]:
        inner = re.fullmatch(r"robot-runtime\[([a-z,]+)\]", req)
        if inner:
            for other in inner.group(1).split(","):
                names |= _extra_distributions(other)
        else:
            names |= _requirement_names([req]) | _requirement_names([req], keep_extras=True)
    return names


def test_the_version_has_one_source():
    project = PYPROJECT["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "robot_runtime.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+", __version__)


def test_package_data_covers_every_shipped_file():
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["robot_runtime"]
    shipped = [p.relative_to(ROOT).as_posix() for p in (ROOT / "configs").rglob("*") if p.is_file()]
    assert shipped
    uncovered = [f for f in shipped if not any(fnmatch.fnmatch(f, p) for p in patterns)]
    assert uncovered == []
    # The data is reached through the package (a link in the checkout, a real folder in a wheel).
    assert resources.shipped_dir().resolve() == (ROOT / "configs").resolve()


def test_every_shipped_name_is_a_file_and_every_file_has_a_name():
    folder = resources.shipped_dir()
    assert {p.stem for p in folder.glob("*.yaml")} == set(resources.CONFIG_NAMES)
    assert {p.stem for p in (folder / "experiments").glob("*.yaml")} == set(resources.EXPERIMENT_NAMES)
    assert (folder / resources.UDEV_RULE).is_file()


def test_names_resolve_to_shipped_files_and_paths_stay_the_users(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resources.config_path(None) == resources.shipped_file("sim.yaml")
    assert resources.config_path("turtlebot2") == resources.shipped_file("turtlebot2.yaml")
    assert resources.config_path("turtlebot2.yaml").resolve() == tmp_path / "turtlebot2.yaml"
    assert resources.config_path("mine") == tmp_path.joinpath("mine").relative_to(tmp_path)  # not shipped
    assert resources.experiment_path("heatmap") == resources.shipped_file("experiments", "heatmap.yaml")
    (tmp_path / "heatmap").write_text("base: {}\n")  # a file of that very name here is the user's
    assert resources.experiment_path("heatmap").resolve() == tmp_path / "heatmap"
    assert resources.experiment_path("my/heatmap").as_posix() == "my/heatmap"


def test_the_extras_table_matches_pyproject():
    optional = PYPROJECT["project"]["optional-dependencies"]
    for extra, modules in extras.EXTRAS.items():
        wanted = {extras.DISTRIBUTIONS.get(m, m) for m in modules}
        assert wanted <= _extra_distributions(extra), extra
    assert set(extras.EXTRAS) | {"all", "test"} == set(optional)
    every = set().union(*(_extra_distributions(e) for e in extras.EXTRAS))
    assert _extra_distributions("all") == every
    base = _requirement_names(PYPROJECT["project"]["dependencies"])
    assert base == {"numpy", "pyyaml", "tqdm"}
    assert not base & every  # nothing an extra adds is forced on every install
    assert {"rerun-sdk", "numba", "dask", "sounddevice", "pyserial", "scipy", "matplotlib"} <= every


BLOCKED_RUN = """
import sys
for name in {blocked!r}:
    sys.modules[name] = None  # import fails, importlib.util.find_spec says "not installed"
from robot_runtime.cli import main
for argv in {argvs!r}:
    code = main(argv)
    print("EXIT", argv[0], code, flush=True)
    if code:
        sys.exit(code)
"""


def run_without(blocked, *argvs, **kwargs):
    """The CLI with the ``blocked`` modules missing, one ``main(argv)`` after another, in one interpreter."""
    if "cwd" in kwargs:  # elsewhere than the checkout, the checkout's code must still be the one imported
        kwargs["env"] = {**os.environ, "PYTHONPATH": str(ROOT)}
    return run_python(
        BLOCKED_RUN.format(blocked=list(blocked), argvs=[list(map(str, a)) for a in argvs]), timeout=120, **kwargs
    )


def test_the_base_install_runs_without_any_extra(tmp_path):
    res = run_without(
        ALL_EXTRA_MODULES,
        ["config-keys"],
        ["run", "--duration", "5"],
        ["nest", "--duration", "5"],
        ["config", "init", "sim", tmp_path],
        ["run", "--config", tmp_path / "sim.yaml", "--duration", "5", "--log", tmp_path / "r.csv"],
        ["kobuki", "encode", "twist", "0.3", "0.5"],
        ["calibrate", "record", "--reps", "1", "--yes", "--start-distance", "3", "--out", tmp_path / "walkin"],
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("EXIT") == 7 and "Traceback" not in res.stderr
    assert (tmp_path / "r.csv").is_file() and list((tmp_path / "walkin").glob("walkin_*.csv"))


@pytest.mark.parametrize(
    "blocked, argv, extra, product",
    [
        (["rerun"], ["run", "--duration", "5", "--record", "{tmp}/run.rrd"], "telemetry", "run.rrd"),
        (["rerun"], ["nest", "--duration", "5", "--telemetry", "spawn"], "telemetry", None),
        (["numba"], ["reproduce", "containment", "--reps", "2", "--out", "{tmp}/results"], "swarm", "results"),
        (["scipy"], ["swarm", "--reps", "2", "--out", "{tmp}/swarm"], "swarm", "swarm"),
        (["distributed"], ["swarm", "--reps", "2", "--workers", "2", "--out", "{tmp}/swarm"], "cluster", "swarm"),
        (["scipy"], ["calibrate", "fit", "{tmp}", "--out", "{tmp}/model.yaml"], "calibration", "model.yaml"),
        (
            ["matplotlib"],
            ["calibrate", "fit", "{tmp}", "--out", "{tmp}/m.yaml", "--plot", "{tmp}/f.png"],
            "calibration",
            "m.yaml",
        ),
        (["serial"], ["run", "--config", "kobuki-emulator", "--duration", "5"], "robot", None),
        (["serial"], ["kobuki", "monitor", "/dev/null", "--count", "1"], "robot", None),
        (["sounddevice"], ["audio", "devices"], "robot", None),
        # the base (kobuki) is checked and fine, the microphone's library is not: nothing is opened
        (["sounddevice"], ["run", "--config", "turtlebot2"], "robot", None),
    ],
)
def test_a_missing_extra_stops_the_command_first_with_one_line(tmp_path, blocked, argv, extra, product):
    res = run_without(blocked, [a.format(tmp=tmp_path) for a in argv])
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert f"the {extra!r} extra" in lines[0] or f"robot-runtime[{extra}]" in lines[0]
    assert f"pip install 'robot-runtime[{extra}]'" in lines[0]
    assert res.stdout.strip() == f"EXIT {argv[0]} 2"  # no summary or other output: nothing ran
    if product:
        assert not (tmp_path / product).exists()
