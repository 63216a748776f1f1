"""``trials`` on the Kobuki emulator, on the wall clock: a short series stopped by Ctrl-C during a
trial (the wheels stop, the finished trial is kept, the cut trial is marked ``stopped``) and resumed
(the cut trial runs again as a new attempt; nothing is overwritten)."""

from __future__ import annotations

import csv
import json
import signal

import pytest

from robot_runtime.core.clock import wait_until
from tests.support import EMULATOR_CONFIG, reap, run_cli, start_cli


def _rows(out):
    path = out / "explorer" / "manifest.csv"
    return list(csv.DictReader(path.open())) if path.exists() else []


@pytest.mark.realtime
def test_trials_on_the_emulator_interrupted_and_resumed(kobuki_emulator, tmp_path):
    emu = kobuki_emulator(seed=2)
    out = tmp_path / "arena"
    args = [
        "trials",
        "--config",
        EMULATOR_CONFIG,
        "--set",
        f"backends.base.port={emu.port}",
        "--reps",
        "1",
        "--condition",
        "chemotaxis",
        "--condition",
        "random-walk",
        "--order",
        "fixed",
        "--duration",
        "3",
        "--start-pose",
        "1.5,0,180",
        "--yes",
        "--pause",
        "0",
        "--out",
        out,
    ]
    proc = start_cli(*args)
    try:
        # Ctrl-C once the second trial drives the base.
        assert wait_until(lambda: len(_rows(out)) == 2 and emu.command[0] != 0 or proc.poll() is not None, 90)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        reap(proc)
    assert proc.returncode == 130, err
    assert emu.wait_until(lambda: emu.command == (0, 0), 2.0)  # the wheels were stopped
    rows = _rows(out)
    assert [(r["condition"], r["status"]) for r in rows] == [("chemotaxis", "done"), ("random-walk", "stopped")]
    assert rows[1]["stop_reason"] == "SIGINT" and "stopped by SIGINT" in err
    log = out / "explorer" / rows[0]["log"]
    meta = json.loads(log.with_suffix(".meta.json").read_text())
    # The emulator in a simulated sound field: the world frame is the simulated start pose, and every
    # step carries its UTC time, inside the manifest's start and end.
    assert meta["frame"]["name"] == "world"
    steps = list(csv.DictReader(log.open()))
    assert float(steps[0]["utc_s"]) >= float(rows[0]["timeline_start_s"]) - 1.0
    # Each step with the next one (the shifted copy is one shorter).
    assert all(float(a["utc_s"]) < float(b["utc_s"]) for a, b in zip(steps, steps[1:], strict=False))

    res = run_cli(*args, timeout=120)
    assert res.returncode == 0, res.stderr
    rows = _rows(out)
    assert [(r["trial"], r["attempt"], r["status"]) for r in rows] == [
        ("1", "1", "done"),
        ("2", "1", "stopped"),
        ("2", "2", "done"),
    ]
    assert rows[2]["log"].endswith("-a2.csv") and (out / "explorer" / rows[1]["log"]).exists()
    assert emu.command == (0, 0)
