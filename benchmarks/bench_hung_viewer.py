"""How late ``run --record`` exits when the live viewer accepts the connection and never reads (issue 14).

Runs ``robot-runtime run --duration D --record FILE`` alone, then with ``--telemetry connect`` to a
socket that accepts and never reads, ``--repeat`` times each, and prints the process time outside
the control loop (process wall time minus the loop's ``wall_time_s``) for both, the extra delay the
hung viewer costs, and whether the .rrd file was complete (it has its own stream):

    python benchmarks/bench_hung_viewer.py --duration 20 --repeat 5      (from the repository root)
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def outside_loop_s(duration: float, record: Path, extra: list[str]) -> tuple[float, int]:
    record.unlink(missing_ok=True)
    t0 = time.perf_counter()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "robot_runtime",
            "run",
            "--duration",
            str(duration),
            "--json",
            "--record",
            str(record),
            *extra,
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    took = time.perf_counter() - t0
    return took - json.loads(done.stdout)["wall_time_s"], done.returncode


def steps_in(record: Path) -> int:
    from rerun.chunk import RrdReader

    steps = set()
    for chunk in RrdReader(str(record)).stream().to_chunks():
        if chunk.entity_path.lstrip("/") == "robots/explorer/pose":
            batch = chunk.to_record_batch()
            if "step" in batch.schema.names:
                steps.update(batch.column("step").to_pylist())
    return len(steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    alone, hung, codes = [], [], set()
    with tempfile.TemporaryDirectory() as tmp:
        record = Path(tmp) / "run.rrd"
        for _ in range(args.repeat):
            alone.append(outside_loop_s(args.duration, record, [])[0])
            with socket.socket() as peer:  # a fresh peer each time: its backlog never fills
                peer.bind(("127.0.0.1", 0))
                peer.listen(16)
                lag, code = outside_loop_s(
                    args.duration,
                    record,
                    ["--telemetry", "connect", "--telemetry-url", f"127.0.0.1:{peer.getsockname()[1]}"],
                )
            hung.append(lag)
            codes.add(code)
        kept = steps_in(record)
    expected = round(args.duration * 40)
    print(
        f"outside the loop, --record alone:         median {statistics.median(alone):.2f} s "
        f"(min {min(alone):.2f}, max {max(alone):.2f})"
    )
    print(
        f"outside the loop, --record + hung viewer: median {statistics.median(hung):.2f} s "
        f"(min {min(hung):.2f}, max {max(hung):.2f}), exit status {sorted(codes)}"
    )
    print(
        f"extra delay from the hung viewer: median {statistics.median(hung) - statistics.median(alone):+.2f} s, "
        f"worst {max(hung) - min(alone):.2f} s; the last file holds {kept} of {expected} steps"
    )


if __name__ == "__main__":
    main()
