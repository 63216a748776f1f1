"""The public Python API (``robot_runtime.api``): studies from mappings and files, one robot with observers."""

from __future__ import annotations

import numpy as np
import pytest

from robot_runtime import api
from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import distributed, engine

STUDY = {
    "name": "api-study",
    "report": "generic",
    "reps": 3,
    "base": {"swarm": {"duration_s": 20, "robots": 4, "distances_m": [2, 4]}},
    "axes": [{"name": "M", "key": "control.multiplier_M", "values": [2, 8]}],
}


def test_run_study_from_a_mapping_gives_labelled_results_equal_to_the_simulator(tmp_path):
    study = api.run_study(STUDY, seed=6, out=tmp_path)
    within = study.array("within")
    assert within.dims == ("M", "rep", "dr") and within.shape == (2, 3, 2)
    assert {d: list(within.coords[d].values) for d in within.dims} == {"M": [2, 8], "rep": [0, 1, 2], "dr": [2.0, 4.0]}
    # The same numbers as the simulator itself: cell 1 (M = 8), every run, seed 6.
    direct = engine.simulate(study.cells[1].config, 6, 1, range(3))
    np.testing.assert_array_equal(within.sel(M=8).values, direct.within)
    assert (tmp_path / "api-study" / "seed-6" / "api-study-runs.csv").exists()
    with pytest.raises(ConfigError, match="already holds results"):
        api.run_study(STUDY, seed=6, out=tmp_path)  # checked before simulating
    assert api.run_study(STUDY, seed=6, reps=2, out=tmp_path, force=True).reps == 2


def test_the_api_and_the_command_line_agree(tmp_path):
    exp = api.load_experiment("containment")
    assert exp.axes[0].key == "control.work_area_radius_m" and exp.reps == 30
    study = api.run_study("containment", reps=2, seed=3)
    cfgs = [c.config for c in study.cells]
    (expected,) = [distributed.run_sweep(cfgs, 3, 2)]
    assert all(np.array_equal(a.within, b.within) for a, b in zip(study.run_results, expected, strict=True))
    with pytest.raises(ConfigError, match="lays out 3 axes"):
        api.load_experiment(
            {
                "name": "x",
                "report": "heatmap",
                "base": {"swarm": {"duration_s": 5}},
                "axes": [{"name": "M", "key": "control.multiplier_M", "values": [1]}],
            }
        )


def test_run_swarm_is_a_study_without_axes():
    study = api.run_swarm({"swarm": {"duration_s": 10, "robots": 3, "targets": {"count": 4}}}, reps=3, seed=2)
    summary = study.summary()
    assert summary["robots"] == 3 and len(summary["within"]["mean"]) == 9 and "found" in summary
    found = study.array("found")
    assert found.dims == ("rep", "t_s") and found.values.shape == (3, 5)
    with pytest.warns(DeprecationWarning, match="xarray"):
        api.LabelledArray(np.zeros(2), ("rep",), {"rep": [0, 1]})
    with pytest.warns(DeprecationWarning, match="run_results"):
        assert study.results is study.run_results  # the old name, kept for a release
    assert api.load_swarm_config(None, ["swarm.robots=7"]).swarm.robots == 7


class Recorder(api.RunObserver):
    def __init__(self) -> None:
        self.info = None
        self.steps: list = []
        self.summary = None

    def on_start(self, info):
        self.info = info

    def on_step(self, record):
        self.steps.append(record)

    def on_finish(self, summary):
        self.summary = summary


def test_run_robot_with_a_custom_observer():
    watch = Recorder()
    summary = api.run_robot({"run": {"duration_s": 5, "seed": 4}, "control": {"multiplier_M": 6}}, observers=[watch])
    assert watch.info.role == "explorer" and watch.info.config["control"]["multiplier_M"] == 6
    assert len(watch.steps) == summary["steps"] == 200 and watch.summary["steps"] == 200
    assert all(np.isfinite(r.nest_x_m) for r in watch.steps)  # the simulated nest's position is known
    again = Recorder()
    api.run_robot({"run": {"duration_s": 5, "seed": 4}, "control": {"multiplier_M": 6}}, observers=[again])
    assert [r.x_m for r in again.steps] == [r.x_m for r in watch.steps]  # same seed, same run
    nest = api.run_robot(role="nest", duration_s=2, overrides=["nest.motion=line", "nest.speed_fraction=0.2"])
    assert nest["nest_travelled_m"] > 0
    with pytest.raises(ValueError, match="role"):
        api.run_robot(role="drone")
