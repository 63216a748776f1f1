"""``--telemetry connect`` against a real, headless rerun process on loopback that saves to a file.

``rerun --port P --bind 127.0.0.1 --save FILE`` is the viewer's own gRPC server without a window:
what it saves is exactly what a viewer on the operator's laptop would have received.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import time

import numpy as np
import pytest
from test_telemetry import INFO, read_csv, read_rrd, scalar, synthetic_records

from robot_runtime.telemetry import RerunObserver, make_options
from robot_runtime.telemetry.streams import find_viewer_executable
from tests.support import free_port, run_cli

RERUN = find_viewer_executable()
pytestmark = [
    pytest.mark.realtime,  # a real rerun server process per test, and wall-clock waits
    pytest.mark.skipif(RERUN is None, reason="the rerun program (pip install rerun-sdk) is missing"),
    # the server is stopped by a signal, so its file has no footer; the reader scans it whole
    pytest.mark.filterwarnings("ignore:RRD file has no footer"),
]


class SavingServer:
    """A headless rerun server in its own process group (the ``rerun`` launcher starts a child)."""

    def __init__(self, path):
        self.path = path
        self.port = free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self.proc = subprocess.Popen(
            [RERUN, "--port", str(self.port), "--bind", "127.0.0.1", "--save", str(path)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        deadline = time.monotonic() + 20
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return
            except OSError:
                if time.monotonic() > deadline or self.proc.poll() is not None:
                    self.stop()
                    raise RuntimeError("the rerun server did not start") from None
                time.sleep(0.05)

    def stop(self, sig=signal.SIGINT) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)  # our own process group: the launcher and its child
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


@pytest.fixture
def server(tmp_path):
    srv = SavingServer(tmp_path / "received.rrd")
    yield srv
    srv.stop(signal.SIGKILL)


def test_connect_streams_the_same_data_as_the_csv_log(server, tmp_path):
    csv_path = tmp_path / "run.csv"
    out = run_cli(
        "run",
        "--duration",
        "20",
        "--log",
        str(csv_path),
        "--telemetry",
        "connect",
        "--telemetry-url",
        server.url,
        "--recording-id",
        "operator-view",
    )
    assert out.returncode == 0, out.stderr
    assert "telemetry" not in out.stderr
    time.sleep(0.5)  # let the server write what it received before it is asked to stop
    server.stop()
    data, _ = read_rrd(server.path)
    log = read_csv(csv_path)
    n = len(log["time_s"])
    root = "robots/explorer"
    assert data[f"{root}/pose"]["step"] == list(range(n))
    pos = np.array([row[0] for row in data[f"{root}/pose"]["Points2D:positions"]])
    np.testing.assert_allclose(pos, np.array([log["x_m"], log["y_m"]], dtype=float).T, atol=1e-5)
    for entity, column in (
        ("level/sample", "sample"),
        ("level/filtered", "filtered"),
        ("probability", "probability"),
        ("gradient", "gradient"),
    ):
        assert data[f"{root}/{entity}"]["step"] == list(range(n))
        np.testing.assert_array_equal(scalar(data, f"{root}/{entity}"), np.array(log[column], dtype=float))
    assert [row[0] for row in data[f"{root}/pose"]["Points2D:labels"]] == log["action"]

    from rerun.chunk import RrdReader

    assert [r.recording_id for r in RrdReader(str(server.path)).recordings()] == ["operator-view"]


def test_two_robots_share_one_recording(server):
    records = synthetic_records(100)
    for name in ("explorer_a", "explorer_b"):
        obs = RerunObserver(make_options(mode="connect", url=server.url, recording_id="swarm-day", robot_name=name))
        obs.on_start(INFO)
        for r in records:
            obs.on_step(r)
        obs.close()
        assert obs.warnings == []
    time.sleep(0.5)
    server.stop()
    data, _ = read_rrd(server.path)
    assert data["robots/explorer_a/pose"]["step"] == data["robots/explorer_b/pose"]["step"] == list(range(100))


def test_a_viewer_that_vanishes_mid_run_gives_one_warning(server, tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="robot_runtime.telemetry")
    record = tmp_path / "local.rrd"
    obs = RerunObserver(make_options(mode="connect", url=server.url, record_path=record))
    obs.on_start(INFO)
    records = synthetic_records(300)
    for r in records[:100]:
        obs.on_step(r)
    time.sleep(0.6)  # one batch window: the first part reaches the server
    server.stop(signal.SIGKILL)
    t = time.perf_counter()
    for r in records[100:]:
        obs.on_step(r)
        time.sleep(0.002)
    loop_time = time.perf_counter() - t
    t = time.perf_counter()
    obs.close()
    closing = time.perf_counter() - t
    print(f"after the viewer vanished: 200 steps in {loop_time:.2f} s, close {closing:.2f} s")
    assert closing < 3.0
    assert len([r for r in caplog.records if r.name == "robot_runtime.telemetry"]) == 1
    assert obs.dropped == 0
    assert read_rrd(record)[0]["robots/explorer_1/pose"]["step"] == list(range(300))  # file unaffected


def test_a_viewer_that_accepts_but_never_answers_cannot_hold_the_run_or_cost_the_file(tmp_path):
    """A hung peer (connection accepted, nothing read): rerun alone would wait forever at exit.

    600 simulated seconds, long enough for the viewer's stream to fill up: with one stream for both
    sinks the file lost 85 % of the steps; the file has its own stream now and keeps every one.
    """
    with socket.socket() as hung:
        hung.bind(("127.0.0.1", 0))
        hung.listen(16)  # the kernel completes the handshakes; nobody ever reads
        port = hung.getsockname()[1]
        record = tmp_path / "kept.rrd"
        t = time.perf_counter()
        out = run_cli(
            "run",
            "--duration",
            "600",
            "--telemetry",
            "connect",
            "--telemetry-url",
            f"127.0.0.1:{port}",
            "--record",
            str(record),
            timeout=120,
        )
        took = time.perf_counter() - t
    print(f"600 s run against a hung viewer: {took:.2f} s")
    assert out.returncode == 0, out.stderr  # the viewer is a warning; the file is complete
    ours = [line for line in out.stderr.splitlines() if line.startswith("robot-runtime: warning: telemetry:")]
    assert len(ours) == 1 and "viewer" in ours[0], out.stderr
    assert read_rrd(record)[0]["robots/explorer/pose"]["step"] == list(range(24000))
