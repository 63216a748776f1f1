"""Checkpointed studies: chunks kept as they finish, interrupted studies resumed to identical results.

The unit tests drive ``swarm.checkpoint`` and ``distributed.run_sweep`` in this process (the
plain engine: no compilation); the command tests interrupt a real ``reproduce`` with SIGTERM or
SIGINT at a random moment after its first chunk is on disk, in-process and on two Dask workers,
resume it and compare every table with an uninterrupted run of the same seed.
"""

from __future__ import annotations

import json
import os
import random
import signal
import textwrap
import time

import numpy as np
import pytest

from robot_runtime.core.clock import wait_until
from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import checkpoint, distributed, study
from robot_runtime.swarm import config as swarm_config
from tests.support import ROOT, reap, run_cli, start_cli

STUDY = textwrap.dedent("""\
    name: tiny-plain
    report: containment
    reps: 6
    base:
      swarm: {duration_s: 60, distances_m: [2, 3, 4], engine: plain, robots: 5}
    axes:
      - name: dc
        key: control.work_area_radius_m
        values: [2, 3]
    """)
NAME = "tiny-plain"


def _configs(n: int = 2) -> list:
    return [
        swarm_config.load_config(
            {"swarm": {"duration_s": 20, "robots": 3, "engine": "plain"}, "control": {"work_area_radius_m": 2.0 + i}},
            source="test",
        )
        for i in range(n)
    ]


def _store(tmp_path, **ident) -> checkpoint.ChunkStore:
    ident = checkpoint.identity("t", {"a": 1}, seed=1, reps=4, chunk_reps=1) | ident
    return checkpoint.ChunkStore.open(tmp_path / "t-chunks", ident)


def test_a_sweep_kept_in_chunks_and_read_back_gives_the_same_numbers_without_running_again(tmp_path):
    configs = _configs()
    plain = distributed.run_sweep(configs, 3, 4, chunk_reps=1)
    store = _store(tmp_path)
    first = distributed.run_sweep(configs, 3, 4, chunk_reps=1, store=store)
    assert distributed.results_equal(plain, first) and store.done_runs == 8
    again = _store(tmp_path)  # a new process would open the folder like this
    ran = []
    second = distributed.run_sweep(configs, 3, 4, chunk_reps=1, store=again, progress=ran.append)
    assert distributed.results_equal(plain, second) and ran == []  # every chunk read, none run


def test_a_partial_store_runs_only_the_missing_chunks(tmp_path):
    configs = _configs()
    plain = distributed.run_sweep(configs, 3, 4, chunk_reps=1)
    store = _store(tmp_path)
    chunks = distributed.make_chunks(configs, 3, 4, 1)
    for c in chunks[:3]:  # what an interrupted start had finished
        store.save(checkpoint.chunk_key(c.config, c.seed, c.config_index, c.reps), distributed.run_chunk(c))
    ran = []
    resumed = distributed.run_sweep(configs, 3, 4, chunk_reps=1, store=_store(tmp_path), progress=ran.append)
    assert distributed.results_equal(plain, resumed) and sum(ran) == len(chunks) - 3


def test_another_study_a_damaged_chunk_and_an_edited_manifest_are_refused(tmp_path):
    configs = _configs(1)
    store = _store(tmp_path)
    distributed.run_sweep(configs, 3, 2, chunk_reps=1, store=store)
    for other in ({"seed": 2}, {"version": "0.0.0"}, {"config_sha256": "0" * 64}, {"reps": 5}):
        with pytest.raises(ConfigError, match="another study"):
            _store(tmp_path, **other)
    manifest = store.folder / checkpoint.MANIFEST
    chunk = next(store.folder.glob("chunk-*.npz"))
    original = chunk.read_bytes()
    chunk.write_bytes(original[: len(original) // 2])  # truncated
    with pytest.raises(ConfigError, match="damaged"):
        _store(tmp_path)
    chunk.write_bytes(original)
    text = manifest.read_text()
    data = json.loads(text)
    next(iter(data["chunks"].values()))["runs"] = 7  # an edit by hand
    manifest.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="edited"):
        _store(tmp_path)
    manifest.write_text(text)
    assert _store(tmp_path).done_runs == 2


def _tiny_study(m_values: list) -> dict:
    """A two-cell plain-engine study of 10 s runs over M."""
    return {
        "name": "t",
        "report": "generic",
        "base": {"swarm": {"engine": "plain", "duration_s": 10}},
        "axes": [{"name": "M", "key": "control.multiplier_M", "values": m_values}],
    }


def test_claim_resumes_an_interrupted_study_and_refuses_a_finished_one(tmp_path):
    exp, cells = study.prepare(_tiny_study([4, 6]))
    ident = study.identity(exp, cells, 1, 2, 1)
    with pytest.raises(ConfigError, match="nothing to resume"):
        study.claim(tmp_path, "t", ident, 4, resume=True)
    store = study.claim(tmp_path, "t", ident, 4)
    store.save("x", distributed.run_chunk(distributed.make_chunks([cells[0].config], 1, 1)[0]))
    (tmp_path / "t-runs.csv").write_text("partial\n")  # what an interrupted write left
    resumed = study.claim(tmp_path, "t", ident, 4, resume=True)
    assert resumed.done_runs == 1 and not (tmp_path / "t-runs.csv").exists()
    resumed.mark_finished()
    with pytest.raises(ConfigError, match="already holds results"):
        study.claim(tmp_path, "t", ident, 4)
    assert study.claim(tmp_path, "t", ident, 4, force=True).done_runs == 0
    assert not store.folder.exists()


def _tables(folder) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.glob(f"{NAME}-*.csv"))}


def _interrupt_and_resume(tmp_path, signum: int, *extra: str) -> None:
    (tmp_path / "s.yaml").write_text(STUDY)
    args = ("reproduce", str(tmp_path / "s.yaml"), "--chunk-reps", "1", "--seed", "4", *extra)
    whole = run_cli(*args, "--out", str(tmp_path / "whole"), timeout=600)
    assert whole.returncode == 0, whole.stderr
    folder = tmp_path / "cut" / NAME / "seed-4"
    manifest = checkpoint.chunk_dir(folder, NAME) / checkpoint.MANIFEST
    proc = start_cli(*args, "--out", str(tmp_path / "cut"))
    try:
        assert wait_until(manifest.exists, timeout_s=300), "no chunk was ever finished"
        time.sleep(random.uniform(0.0, 1.0))  # a random moment after the first chunk (not a speed assumption)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=300)
    finally:
        reap(proc)
    assert proc.returncode == 128 + signum, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "runs done, kept in" in lines[0] and "run the same command again" in lines[0], err
    done = sum(e["runs"] for e in json.loads(manifest.read_text())["chunks"].values())
    assert f"{done} of 12 runs done" in lines[0]
    assert not list(folder.glob("*.csv"))  # no table of a study that did not finish
    again = run_cli(*args, "--out", str(tmp_path / "cut"), "--resume", timeout=600)
    assert again.returncode == 0, again.stderr
    assert _tables(folder) == _tables(tmp_path / "whole" / NAME / "seed-4")
    runs = json.loads((folder / f"{NAME}.json").read_text())["provenance"]
    assert runs["resumed_with_runs_done"] == done


@pytest.mark.realtime
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupted_reproduce_resumes_to_the_uninterrupted_results(tmp_path, signum):
    _interrupt_and_resume(tmp_path, signum)


@pytest.mark.realtime
def test_an_interrupted_reproduce_on_two_dask_workers_resumes_to_the_same_results(tmp_path):
    pytest.importorskip("dask.distributed")
    _interrupt_and_resume(tmp_path, signal.SIGTERM, "--workers", "2")


@pytest.mark.realtime
def test_a_killed_dask_worker_leaves_the_sweep_finished_and_its_chunks_kept(tmp_path):
    pytest.importorskip("dask.distributed")
    configs = _configs(2)
    plain = distributed.run_sweep(configs, 5, 6, chunk_reps=1)
    store = _store(tmp_path)
    with distributed.Runner(workers=2) as runner:
        pids = list(runner._client.run(os.getpid).values())
        killed = []

        def kill_one(_runs: int) -> None:  # after the first finished chunk: one worker dies mid-sweep
            if not killed:
                killed.append(pids[0])
                os.kill(pids[0], signal.SIGKILL)

        out = distributed.run_sweep(configs, 5, 6, chunk_reps=1, runner=runner, store=store, progress=kill_one)
    assert killed and distributed.results_equal(plain, out) and store.done_runs == 12


def test_resume_refusals_from_the_command_line_are_one_line_and_change_nothing(tmp_path):
    (tmp_path / "s.yaml").write_text(STUDY.replace("reps: 6", "reps: 2").replace("duration_s: 60", "duration_s: 10"))
    out = tmp_path / "o"
    res = run_cli("reproduce", str(tmp_path / "s.yaml"), "--resume", "--out", str(out))
    assert res.returncode == 2 and "nothing to resume" in res.stderr and len(res.stderr.splitlines()) == 1
    swarm = ["swarm", "--config", str(ROOT / "configs" / "sim.yaml"), "--set", "swarm.engine=plain"]
    swarm += ["--set", "swarm.duration_s=10", "--reps", "2", "--chunk-reps", "1", "--out", str(out)]
    res = run_cli(*swarm)
    assert res.returncode == 0, res.stderr
    chunks = checkpoint.chunk_dir(out, "swarm")
    before = {p.name: p.read_bytes() for p in chunks.iterdir()}
    for change in (["--seed", "9"], ["--reps", "3"], ["--set", "swarm.robots=4"]):
        res = run_cli(*swarm, *change)
        assert res.returncode == 2 and len(res.stderr.splitlines()) == 1, res.stderr
    manifest = chunks / checkpoint.MANIFEST
    manifest.write_text(manifest.read_text().replace('"finished": true', '"finished": false'))
    res = run_cli(
        "swarm",
        "--config",
        str(ROOT / "configs" / "sim.yaml"),
        "--set",
        "swarm.engine=plain",
        "--set",
        "swarm.duration_s=10",
        "--reps",
        "2",
        "--chunk-reps",
        "1",
        "--out",
        str(out),
    )
    assert res.returncode == 2 and "edited" in res.stderr and len(res.stderr.splitlines()) == 1
    manifest.write_text(before[checkpoint.MANIFEST].decode())
    assert {p.name: p.read_bytes() for p in chunks.iterdir()} == before
    assert np.load(next(chunks.glob("chunk-*.npz")))["within"].shape[0] == 1


def test_a_study_is_the_same_study_wherever_its_file_lies(tmp_path):
    # A study resumed after its experiment file moved (or the package was installed elsewhere) is
    # the same study; a change of what the file says is not.
    import dataclasses

    exp, cells = study.prepare(_tiny_study([4, 6]))
    here = dataclasses.replace(exp, source=str(tmp_path / "a" / "t.yaml"))
    there = dataclasses.replace(exp, source=str(tmp_path / "b" / "t.yaml"))
    assert study.identity(here, cells, 1, 2, 1) == study.identity(there, cells, 1, 2, 1)
    other, other_cells = study.prepare(_tiny_study([4, 8]))
    assert study.identity(other, other_cells, 1, 2, 1) != study.identity(exp, cells, 1, 2, 1)
