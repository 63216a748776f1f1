"""How much memory a sweep needs, estimated before it starts, so an impossible size is refused at once.

The estimate follows what the simulator allocates (``world`` and ``kernel``): per chunk of
repetitions the robots' start state, their random streams and the working arrays of every run
that is stepped at the same time (about 200 bytes per robot and repetition, measured: 1e6 robots
x 2 repetitions took 253 MB above the interpreter's own); the plain path also holds robot x
target distances; a moving nest keeps its whole track; every repetition's results (the d_r
counts, target times and one mean distance per block) are kept until the end and copied once
when the chunks are joined. It is meant to be within a factor of two, which is enough to tell a
swarm that fits from one that needs 60 GB.
"""

from __future__ import annotations

import math

from robot_runtime.swarm.config import SwarmConfig

#: Bytes per robot and repetition of a chunk: start poses, seeds and the kernel's working arrays.
BYTES_PER_ROBOT_RUN = 200
#: Bytes per robot of a run the plain path or the recorder steps: its own state arrays.
BYTES_PER_ROBOT_FRAME = 24


def memory_estimate_bytes(
    cfg: SwarmConfig, reps: int, chunk_reps: int, *, parallel_chunks: int = 1, record_every: int = 0
) -> float:
    """Bytes a sweep of ``reps`` repetitions of ``cfg`` needs at its peak on this machine.

    ``parallel_chunks``: chunks held at once here (the local Dask workers); ``record_every``: the
    recording of one run every so many steps (``record_run``), 0 for none.
    """
    n, k = cfg.swarm.robots, cfg.swarm.targets.count
    steps = cfg.n_steps
    blocks = math.ceil(steps / cfg.control.block_size)
    per_chunk = min(reps, chunk_reps)
    chunk = per_chunk * n * BYTES_PER_ROBOT_RUN
    if not cfg.use_kernel and k:
        chunk += per_chunk * n * k * 9  # the plain path's robot x target distances and hits
    track = (steps + 1) * 40 if cfg.nest_moving else 0  # (x, y, heading, cos, sin) per step
    results = reps * (len(cfg.swarm.distances_m) + k + blocks + 2) * 8 * 2
    recording = (steps // record_every + 1) * (n + 1) * BYTES_PER_ROBOT_FRAME if record_every else 0
    return float(chunk * max(1, parallel_chunks) + track + results + recording)
