"""Benchmark of the swarm simulator on this machine: prints the figures quoted in the README and docs/swarm.md.

1. robot-steps per second of the compiled path on the containment workload (10 robots x 30 runs
   x 1500 s at 40 Hz), median of a few repeats after a warm-up compile, three times: motion noise
   off (the paper's kinematic model); the reproduction files' motion noise (``robot.motion`` of
   ``configs/experiments/containment.yaml``, read from the file: heading noise only); and full
   motion realism (heading noise 0.3 rad/sqrt(s), speed noise 0.1, linear acceleration limit
   0.3 m/s^2); with the ratio of each noisy figure to the noise-off one; then robots that
   interact: a moving nest (``nest.motion: line``, v_n = 0.25) without and with the reproduction
   files' motion noise, and robot contact;
2. the same for the plain step-by-step controller path (a shorter run, scaled), for comparison;
3. the wall time of ``reproduce all`` as shipped (each file's runs; a subprocess, so loading the
   compile cache counts) and its peak resident memory.

Run from the repository root: ``python benchmarks/bench_swarm.py [--repeats 5] [--skip-all]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


FULL_REALISM = {"heading_noise_rad_per_sqrt_s": 0.3, "speed_noise_rel": 0.1, "max_linear_accel_m_s2": 0.3}


def reproduction_noise() -> dict:
    """The motion keys the reproduction files set (those of the containment experiment)."""
    from robot_runtime.swarm import experiments

    return dict(experiments.load_experiment("containment").base.get("robot", {}).get("motion", {}))


MOVING_NEST = {"nest": {"motion": "line", "speed_fraction": 0.25}}
CONTACT = {"swarm": {"robot_contact": True}}


def robot_steps_per_s(
    repeats: int, motion: dict | None = None, extra: dict | None = None
) -> tuple[float, list[float], float]:
    """(median robot-steps per wall second, each repeat's, median per CPU-second) of the compiled path."""
    from robot_runtime.swarm import config as swarm_config
    from robot_runtime.swarm import engine

    data = {
        "swarm": {"duration_s": 1500, "engine": "compiled"},
        "control": {"work_area_radius_m": 10},
        "robot": {"motion": motion or {}},
    }
    for section, values in (extra or {}).items():
        data.setdefault(section, {}).update(values)
    cfg = swarm_config.load_config(data)
    engine.simulate(cfg, 1, 0, range(2))  # warm-up: compile or load the cache
    steps = 30 * cfg.swarm.robots * cfg.n_steps
    rates, cpu_rates = [], []
    for r in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        engine.simulate(cfg, 100 + r, 0, range(30))
        rates.append(steps / (time.perf_counter() - t0))
        cpu_rates.append(steps / (time.process_time() - c0))  # per CPU-second, all threads
    return statistics.median(rates), rates, statistics.median(cpu_rates)


def plain_steps_per_s() -> float:
    from robot_runtime.swarm import config as swarm_config
    from robot_runtime.swarm import engine

    cfg = swarm_config.load_config(
        {"swarm": {"duration_s": 60, "engine": "plain"}, "control": {"work_area_radius_m": 10}}
    )
    t0 = time.perf_counter()
    engine.simulate(cfg, 1, 0, range(30))
    return 30 * cfg.swarm.robots * cfg.n_steps / (time.perf_counter() - t0)


def reproduce_all() -> tuple[float, float, float]:
    """(wall time, CPU time, peak memory in MB) of ``reproduce all`` in a subprocess.

    The CPU time (user + system, all threads) is what a shared machine's load does not inflate
    much: on an otherwise idle machine the wall time is about it divided by the cores in use.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "robot_runtime", "reproduce", "all", "--out", out]
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return wall, cpu, after.ru_maxrss / 1024.0


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-all", action="store_true", help="skip the reproduce-all timing")
    args = ap.parse_args()
    import numba

    print(
        f"machine: {cpu_model()}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, "
        f"numba {numba.__version__} with {numba.config.NUMBA_NUM_THREADS} threads, Python "
        f"{platform.python_version()}"
    )
    repro = reproduction_noise()
    off = None
    for name, motion in (
        ("motion noise off", None),
        (f"the reproduction files' motion noise {repro}", repro),
        (f"full motion realism {FULL_REALISM}", FULL_REALISM),
    ):
        median, rates, cpu = robot_steps_per_s(args.repeats, motion)
        off = off or (median, cpu)
        ratio = "" if motion is None else f", {median / off[0]:.2f} x noise off ({cpu / off[1]:.2f} per CPU-second)"
        print(
            f"compiled path, containment workload (10 robots x 30 runs x 1500 s, 40 Hz), {name}: "
            f"{median:.3g} robot-steps/s{ratio} (median of {len(rates)}: {', '.join(f'{r:.3g}' for r in rates)}; "
            f"{cpu:.3g} per CPU-second)"
        )
    for name, motion, extra in (
        ("moving nest (v_n = 0.25), motion noise off", None, MOVING_NEST),
        (f"moving nest (v_n = 0.25), {repro}", repro, MOVING_NEST),
        ("robot contact, motion noise off", None, CONTACT),
    ):
        median, rates, cpu = robot_steps_per_s(args.repeats, motion, extra)
        print(
            f"compiled path, the same workload with {name}: {median:.3g} robot-steps/s (median of {len(rates)}; "
            f"{cpu:.3g} per CPU-second)"
        )
    print(f"plain controller path (same workload, 60 s): {plain_steps_per_s():.3g} robot-steps/s")
    if not args.skip_all:
        wall, cpu, peak = reproduce_all()
        print(
            f"reproduce all as shipped (each file's runs and motion noise): {wall:.1f} s wall time, "
            f"{cpu:.1f} s CPU time, peak memory {peak:.0f} MB (load average now {os.getloadavg()[0]:.1f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
