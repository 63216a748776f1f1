"""What the Kobuki guardian costs the 40 Hz control loop: step lateness with and without it.

Runs the explorer on the wall clock against the Kobuki emulator (``robot-runtime kobuki emulate``
in its own process, as a real base's firmware is), through the real serial driver, alternating
``guardian: true`` and ``guardian: false`` runs of ``--seconds`` each, ``--rounds`` times, and
prints the lateness of each control step (how long after its deadline it started) per setting:
median, p99 and worst over all steps, the loop's overruns, and the CPU time the guardian process
itself used. From the repository root:

    python benchmarks/bench_guardian.py --seconds 20 --rounds 3
"""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robot_runtime.app import config  # noqa: E402 - after the path fix, so this tree is measured
from robot_runtime.app.explorer import run_explorer  # noqa: E402
from robot_runtime.app.records import RunObserver  # noqa: E402


class Lateness(RunObserver):
    """Each step's lateness, and the CPU time the guardian process used from the first step to the end."""

    def __init__(self) -> None:
        self.values: list[float] = []
        self.guardian_pid = 0
        self.guardian_cpu_s = 0.0
        self._cpu_at_start = 0.0

    def on_step(self, record) -> None:
        if record.step > 0:  # the first step starts the clock: it cannot be late
            self.values.append(record.lateness_s)
        elif record.extra.get("guardian_pid"):
            self.guardian_pid = int(record.extra["guardian_pid"])
            self._cpu_at_start = cpu_seconds(self.guardian_pid)  # its start-up is not the loop's cost

    def on_finish(self, summary) -> None:
        if self.guardian_pid:  # still running: the driver closes after the loop
            self.guardian_cpu_s = cpu_seconds(self.guardian_pid) - self._cpu_at_start


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def start_emulator(link: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "robot_runtime", "kobuki", "emulate", "--link", str(link)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    if proc.stdout.readline().strip() != str(link):
        proc.kill()
        raise SystemExit("the emulator did not start")
    return proc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each run")
    parser.add_argument("--rounds", type=int, default=3, help="runs per setting, alternating")
    args = parser.parse_args()
    logging.getLogger("robot_runtime").setLevel(logging.ERROR)  # the "guardian is off" warning, every run
    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "kobuki"
        emulator = start_emulator(link)
        try:
            results: dict[bool, list[float]] = {True: [], False: []}
            overruns = {True: 0, False: 0}
            guardian_cpu_s = 0.0
            for k in range(args.rounds):
                for guarded in (True, False) if k % 2 else (False, True):  # neither always goes first
                    cfg = config.load(
                        ROOT / "configs" / "kobuki-emulator.yaml",
                        [
                            f"backends.base.port={link}",
                            f"backends.base.guardian={str(guarded).lower()}",
                            f"run.duration_s={args.seconds}",
                            "run.seed=1",
                        ],
                    )
                    probe = Lateness()
                    summary = run_explorer(cfg, [probe])
                    results[guarded] += probe.values
                    overruns[guarded] += summary["overruns"]
                    guardian_cpu_s += probe.guardian_cpu_s
                    time.sleep(0.5)
        finally:
            emulator.terminate()
            emulator.wait(timeout=10)
    print(f"explorer at 40 Hz on the Kobuki emulator, {args.rounds} x {args.seconds:g} s per setting")
    for guarded in (False, True):
        late = np.array(results[guarded]) * 1000.0
        name = "with the guardian" if guarded else "without guardian"
        print(
            f"  {name:<18} steps {late.size:6d}  lateness median {np.median(late):5.2f} ms  "
            f"p99 {np.percentile(late, 99):5.2f} ms  worst {late.max():6.2f} ms  overruns {overruns[guarded]}"
        )
    total_s = args.rounds * args.seconds
    print(
        f"  the guardian process used {guardian_cpu_s:.2f} s of CPU in {total_s:g} s "
        f"({100 * guardian_cpu_s / total_s:.2f} % of one core)"
    )


if __name__ == "__main__":
    main()
