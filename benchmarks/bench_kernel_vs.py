"""The compiled kernel of this checkout against another one (a previous release), in one sitting.

A shared machine's load changes from minute to minute, so two kernels are only comparable when
measured alternately: this script runs the containment workload (10 robots x 30 runs x 1500 s at
40 Hz) with motion noise off, with the reproduction files' heading noise (0.35 rad/sqrt(s)) and
with full motion realism, in a fresh process per checkout and round, and prints each round and
the medians per CPU-second with their ratios. Each process compiles or loads its own checkout's
kernel cache first (not timed).

Run from the repository root: ``python benchmarks/bench_kernel_vs.py OTHER_CHECKOUT [--rounds 3]``
(for example ``git worktree add --detach ../previous COMMIT`` of the release before).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKLOADS = {
    "noise off": {},
    "heading noise 0.35": {"heading_noise_rad_per_sqrt_s": 0.35},
    "full realism": {"heading_noise_rad_per_sqrt_s": 0.3, "speed_noise_rel": 0.1, "max_linear_accel_m_s2": 0.3},
}

# Run in the checkout under test, with only that checkout on the path: prints one JSON line of
# {workload: robot-steps per CPU-second}, the median of three repeats.
MEASURE = """
import json, statistics, sys, time
sys.path.insert(0, sys.argv[1])
from robot_runtime.swarm import config as swarm_config, engine
out = {}
for name, motion in json.loads(sys.argv[2]).items():
    cfg = swarm_config.load_config({"swarm": {"duration_s": 1500, "engine": "compiled"},
                                    "control": {"work_area_radius_m": 10}, "robot": {"motion": motion}})
    engine.simulate(cfg, 1, 0, range(2))  # compile or load the cache
    rates = []
    for r in range(3):
        c0 = time.process_time()
        engine.simulate(cfg, 100 + r, 0, range(30))
        rates.append(30 * cfg.swarm.robots * cfg.n_steps / (time.process_time() - c0))
    out[name] = statistics.median(rates)
print(json.dumps(out))
"""


def measure(checkout: Path) -> dict[str, float]:
    done = subprocess.run(
        [sys.executable, "-c", MEASURE, str(checkout), json.dumps(WORKLOADS)],
        cwd=checkout,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"bench_kernel_vs: {checkout} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the other checkout (its root folder)")
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds (default 3)")
    args = ap.parse_args()
    if not (args.other / "robot_runtime" / "swarm" / "kernel.py").is_file():
        print(f"bench_kernel_vs: {args.other} is not a checkout of this project (no robot_runtime/swarm/kernel.py)")
        return 2
    runs: dict[str, list[dict[str, float]]] = {"this": [], "other": []}
    for k in range(args.rounds):
        for side, tree in (("other", args.other.resolve()), ("this", ROOT)):
            runs[side].append(measure(tree))
            figures = ", ".join(f"{n} {v:.3g}" for n, v in runs[side][-1].items())
            print(f"round {k + 1}, {side}: {figures} robot-steps per CPU-second", flush=True)
    for name in WORKLOADS:
        this = statistics.median(r[name] for r in runs["this"])
        other = statistics.median(r[name] for r in runs["other"])
        print(f"{name}: this {this:.3g}, other {other:.3g} per CPU-second: {this / other:.2f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
