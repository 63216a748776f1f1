"""The shared checks behind the bad-input rule: option types, path checks, the memory estimate."""

from __future__ import annotations

import argparse

import pytest

from robot_runtime.cli import checks
from robot_runtime.core.errors import ConfigError, InputError
from robot_runtime.core.files import input_problem, output_dir_problem, output_file_problem, read_limited
from robot_runtime.swarm import budget, experiments
from robot_runtime.swarm import config as swarm_config


def test_integer_takes_whole_numbers_in_any_spelling_and_keeps_its_range():
    convert = checks.integer(1, 1000)
    assert [convert(t) for t in ("5", "1e3", "30.0", "0x10")] == [5, 1000, 30, 16]
    for text in ("0", "1001", "1.5", "nan", "inf", "five", "1e999"):
        with pytest.raises(argparse.ArgumentTypeError):
            convert(text)


def test_number_is_finite_and_open_or_closed_at_its_lower_end():
    assert checks.number(0.0, 1.0)("0") == 0.0
    with pytest.raises(argparse.ArgumentTypeError, match="above 0"):
        checks.number(0.0, 1.0, lo_open=True)("0")
    for text in ("nan", "inf", "-inf", "1.5", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            checks.number(0.0, 1.0)(text)


def test_output_file_problems(tmp_path):
    existing = tmp_path / "kept.csv"
    existing.write_text("x")
    assert output_file_problem(tmp_path / "new.csv") is None
    assert "--force" in output_file_problem(existing)
    assert output_file_problem(existing, force=True) is None
    assert "is a folder" in output_file_problem(tmp_path)
    assert "does not exist" in output_file_problem(tmp_path / "missing" / "x.csv")
    assert output_file_problem("/dev/null") is None  # a device is no file that could be lost
    assert "cannot create files" in output_file_problem("/proc/x.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.csv"]  # the probe leaves nothing behind


def test_output_dir_problems_create_nothing(tmp_path):
    assert output_dir_problem(tmp_path / "a" / "b") is None
    assert not (tmp_path / "a").exists()
    (tmp_path / "file").write_text("x")
    assert "not a folder" in output_dir_problem(tmp_path / "file")
    assert "not a folder" in output_dir_problem(tmp_path / "file" / "sub")
    assert "cannot create" in output_dir_problem("/proc/no-such-dir/sub")


def test_read_limited_refuses_devices_folders_and_large_files(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * 2000)
    assert read_limited(big, "file", max_bytes=2000) == b"#" * 2000
    with pytest.raises(InputError, match="is 1.95 kB, more than the 1.95 kB"):
        read_limited(big, "file", max_bytes=1999)
    assert "device" in input_problem("/dev/zero", "file")
    assert "folder" in input_problem(tmp_path, "file")
    assert "not found" in input_problem(tmp_path / "none", "file")


def test_scheduler_addresses(monkeypatch):
    for bad in ("nonsense", "tcp://", "http://h:1", "tcp://h:99999", "h:"):
        with pytest.raises(ConfigError, match="not a scheduler address"):
            checks.scheduler(bad, 0)
    with pytest.raises(ConfigError, match="not both"):
        checks.scheduler("tcp://127.0.0.1:8786", 2)
    with pytest.raises(ConfigError, match="no Dask scheduler at tcp://127.0.0.1:1"):
        checks.scheduler("tcp://127.0.0.1:1", 0)
    checks.scheduler(None, 4)


def test_memory_refuses_what_does_not_fit(monkeypatch):
    monkeypatch.setattr(checks, "available_memory_bytes", lambda: 8e9)
    checks.memory(7e9, "a job", "make it smaller")
    with pytest.raises(
        ConfigError, match="a job needs about 9 GB of memory, but only 8 GB is available here; make it smaller"
    ):
        checks.memory(9e9, "a job", "make it smaller")


def test_available_memory_is_known_and_positive_here():
    found = checks.available_memory_bytes()
    assert found is None or found > 0


def _swarm(**sets) -> swarm_config.SwarmConfig:
    overrides = [f"{k}={v}" for k, v in sets.items()]
    return swarm_config.load_config(
        swarm_config.runtime_config.apply_overrides({"swarm": {"duration_s": 100}}, overrides)
    )


def test_memory_estimate_grows_with_robots_and_repetitions():
    small = budget.memory_estimate_bytes(_swarm(**{"swarm.robots": 1000}), 30, 30)
    double_robots = budget.memory_estimate_bytes(_swarm(**{"swarm.robots": 2000}), 30, 30)
    assert double_robots > 1.9 * small - 1e6
    reps = budget.memory_estimate_bytes(_swarm(**{"swarm.robots": 1000}), 3000, 30)
    assert reps > small  # every repetition's results are kept
    chunked = budget.memory_estimate_bytes(_swarm(**{"swarm.robots": 1000}), 3000, 5)
    assert chunked < reps  # smaller chunks hold fewer robots at once


def test_every_shipped_experiment_fits_well_within_a_laptop():
    for name in experiments.EXPERIMENT_NAMES:
        exp = experiments.load_experiment(name)
        worst = max(
            budget.memory_estimate_bytes(c.config, exp.reps, 30, record_every=40) for c in experiments.cells(exp)
        )
        assert worst < 2e9, (name, worst)
