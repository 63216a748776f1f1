"""A sweep on a local Dask cluster gives exactly the numbers of the in-process run."""

from __future__ import annotations

import pytest

from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import distributed

pytest.importorskip("dask.distributed")

pytestmark = pytest.mark.realtime  # starts a local cluster of worker processes


def test_local_cluster_sweep_is_identical_to_in_process():
    cfgs = [swarm_config.load_config({"swarm": {"duration_s": 40, "distances_m": [2, 4],
                                         "targets": {"count": 10, "radius_m": 3}},
                               "control": {"work_area_radius_m": dc}}) for dc in (2.0, 3.0)]
    cfgs.append(swarm_config.load_config({"swarm": {"duration_s": 40, "distances_m": [2, 4]},  # motion noise
                                          "robot": {"motion": {"heading_noise_rad_per_sqrt_s": 0.35}}}))
    cfgs.append(swarm_config.load_config({"swarm": {"duration_s": 5, "engine": "plain", "distances_m": [2]}}))
    local = distributed.run_sweep(cfgs, 5, 6)
    ticks = []
    on_dask = distributed.run_sweep(cfgs, 5, 6, workers=2, chunk_reps=2, progress=ticks.append)
    assert distributed.results_equal(local, on_dask)
    assert len(ticks) == 4 * 3  # one progress tick per chunk
