"""Memory and time of ``robot-runtime kobuki decode --file`` on a large capture (issue 14: bounded memory).

Writes a capture of ``--megabytes`` MB of feedback frames as the base sends them (basic sensors,
inertial, cliff, current, raw gyro; one fake header every 100 frames), decodes it in a child
process with the output thrown away, and prints the child's peak resident memory against the
capture's size, and the frames per second:

    python benchmarks/bench_decode.py --megabytes 100        (from the repository root)
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robot_runtime.drivers.kobuki import codec  # noqa: E402 - after the path fix, so this tree is measured


def write_capture(path: Path, megabytes: float) -> int:
    """Write the capture block by block (this process stays small, so the child's peak is its own);
    returns the number of valid frames."""
    basic = codec.BasicSensors(
        timestamp_ms=1,
        bumper=0,
        wheel_drop=0,
        cliff=0,
        left_encoder=100,
        right_encoder=200,
        left_pwm=0,
        right_pwm=0,
        buttons=0,
        charger=0,
        battery_raw=160,
        over_current=0,
    )
    frame = codec.frame(
        codec.fb_basic(basic),
        codec.fb_inertial(1234, -5),
        codec.fb_cliff_adc(1, 2, 3),
        codec.fb_current(4, 5),
        codec.fb_raw_gyro(7, [(1, 2, 3), (4, 5, 6)]),
    )
    block = frame * 100 + b"\xaa\x55\xff"
    n = max(1, int(megabytes * 1e6) // len(block))
    with open(path, "wb") as fh:
        for _ in range(n):
            fh.write(block)
    return 100 * n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=100.0, help="size of the capture (default 100 MB)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "capture.bin"
        frames = write_capture(path, args.megabytes)
        t0 = time.perf_counter()
        with open(os.devnull, "w") as sink:
            done = subprocess.run(
                [sys.executable, "-m", "robot_runtime", "kobuki", "decode", "--file", str(path)],
                cwd=ROOT,
                stdout=sink,
                stderr=subprocess.PIPE,
                text=True,
            )
        elapsed = time.perf_counter() - t0
        size = path.stat().st_size
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # kB on Linux; the child's own peak
    if done.returncode != 0:
        sys.exit(f"decode failed ({done.returncode}): {done.stderr.strip()}")
    print(
        f"capture {size / 1e6:.1f} MB, {frames} frames: decoded in {elapsed:.1f} s "
        f"({frames / elapsed:,.0f} frames/s), peak resident memory {peak / 1e6:.0f} MB "
        f"({peak / size:.2f} x the capture)"
    )


if __name__ == "__main__":
    main()
