"""Running a sweep as chunks: in-process (default), on a local Dask cluster, or on a Dask scheduler.

The local cluster (``--workers N``) listens on loopback only, with mutual TLS from temporary
credentials held in memory (``_private_security``), so no other user of the machine can reach
its pickle-speaking scheduler or workers; it has no dashboard, and the HTTP servers dask starts
anyway listen on loopback with no routes.

A chunk is (configuration, seed, config index, some repetitions). Every run draws only from its
own seeds, so how the repetitions are cut into chunks and where the chunks run never changes a
number: in-process, ``--workers N`` and ``--scheduler ADDRESS`` give identical results.

With a ``checkpoint.ChunkStore`` every finished chunk is written to the study's folder as soon as
it is back (in this process, also on Dask), and a chunk already in the store is read instead of
run, so an interrupted sweep resumes where it stopped with the same numbers. ``progress`` is
called with the number of runs each finished chunk holds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from robot_runtime.core.errors import MissingDependencyError, RobotRuntimeError
from robot_runtime.core.extras import install_command
from robot_runtime.swarm import checkpoint, engine, world
from robot_runtime.swarm import config as swarm_config

if TYPE_CHECKING:
    from dask.distributed import Client, LocalCluster


@dataclass(frozen=True)
class Chunk:
    config: swarm_config.SwarmConfig
    seed: int
    config_index: int
    reps: tuple[int, ...]


def run_chunk(chunk: Chunk) -> world.RunResults:
    return engine.simulate(chunk.config, chunk.seed, chunk.config_index, chunk.reps)


def make_chunks(configs: Sequence[swarm_config.SwarmConfig], seed: int, reps: int, chunk_reps: int = 30) -> list[Chunk]:
    chunks = []
    for index, cfg in enumerate(configs):
        for start in range(0, reps, chunk_reps):
            chunks.append(Chunk(cfg, int(seed), index, tuple(range(start, min(reps, start + chunk_reps)))))
    return chunks


def _private_security():
    """Mutual TLS with a throw-away key and certificate that live only in this process's memory.

    The scheduler speaks pickle: anyone who can talk to it runs code as this user. Bound to
    loopback it is still open to every other account of a shared machine, so the local cluster
    uses dask's own ``Security.temporary()``: the scheduler and workers accept only peers holding
    this key, which never touches the disk (workers get it from the nanny, in memory). The
    dashboard stays off.
    """
    from distributed.security import Security

    try:
        return Security.temporary()
    except ImportError as err:  # Security.temporary needs the cryptography package
        raise MissingDependencyError(
            f"a private local Dask cluster needs the cryptography package: {install_command('cluster')}"
        ) from err


class Runner:
    """Where chunks run: in-process (default), a local Dask cluster (``workers``) or a scheduler.

    A context manager, so one cluster serves every sweep of a command (``reproduce all``).
    """

    def __init__(self, workers: int = 0, scheduler: str | None = None) -> None:
        self.workers = int(workers or 0)
        self.scheduler = scheduler
        self._client: Client | None = None
        self._cluster: LocalCluster | None = None

    def __enter__(self) -> Runner:
        if not (self.scheduler or self.workers):
            return self
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as err:
            raise MissingDependencyError(
                f"Dask scale-out needs dask[distributed]: {install_command('cluster')}"
            ) from err
        try:
            if self.scheduler:
                self._client = Client(self.scheduler, timeout=10)
            else:
                import dask

                # dask starts an HTTP server beside every scheduler and worker whatever the
                # dashboard setting (status pages, metrics, on every interface); with no routes
                # and bound to loopback it answers nothing to anybody.
                with dask.config.set({"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}):
                    self._cluster = LocalCluster(
                        n_workers=self.workers,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        security=_private_security(),
                        dashboard_address="127.0.0.1:0",
                        scheduler_kwargs={"dashboard": False},
                    )
                self._client = Client(self._cluster)
        except (OSError, TimeoutError) as err:
            self.__exit__(None, None, None)
            where = self.scheduler or "(local cluster)"
            raise RobotRuntimeError(f"cannot reach the Dask scheduler {where}: {err}") from err
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def run(
        self,
        chunks: list[Chunk],
        progress: Callable[[int], None] | None = None,
        store: checkpoint.ChunkStore | None = None,
    ) -> list:
        outputs: list = [None] * len(chunks)
        names = [checkpoint.chunk_key(c.config, c.seed, c.config_index, c.reps) for c in chunks] if store else []
        todo = []
        for i in range(len(chunks)):
            if store is not None and store.has(names[i]):
                outputs[i] = store.load(names[i])  # done before an interruption: not run again
            else:
                todo.append(i)

        def finished(i: int, result: world.RunResults) -> None:
            outputs[i] = result
            if store is not None:
                store.save(names[i], result)
            if progress:
                progress(len(chunks[i].reps))

        if self._client is None:
            for i in todo:
                finished(i, run_chunk(chunks[i]))
            return outputs
        from dask.distributed import as_completed

        futures = self._client.map(run_chunk, [chunks[i] for i in todo], pure=False)
        index = {f.key: i for i, f in zip(todo, futures, strict=True)}
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as err:  # a worker lost too often (KilledWorker), a task that raised
                    kept = f"; the {store.done_runs} finished runs are kept in {store.folder}" if store else ""
                    raise RobotRuntimeError(f"a Dask task failed ({type(err).__name__}: {err}){kept}") from err
                finished(index[future.key], result)
        finally:
            self._client.cancel([f for f in futures if not f.done()])  # an interruption leaves no work queued
        return outputs


def run_sweep(
    configs: Sequence[swarm_config.SwarmConfig],
    seed: int,
    reps: int,
    *,
    workers: int = 0,
    scheduler: str | None = None,
    chunk_reps: int = 30,
    progress: Callable[[int], None] | None = None,
    runner: Runner | None = None,
    store: checkpoint.ChunkStore | None = None,
) -> list[world.RunResults]:
    """Results per configuration (repetitions in order), however and wherever the chunks ran."""
    chunks = make_chunks(configs, seed, reps, chunk_reps)
    if runner is None:
        with Runner(workers, scheduler) as own:
            outputs = own.run(chunks, progress, store)
    else:
        outputs = runner.run(chunks, progress, store)
    per_config: list[list[world.RunResults]] = [[] for _ in configs]
    for chunk, out in zip(chunks, outputs, strict=True):
        per_config[chunk.config_index].append(out)
    return [world.RunResults.concat(parts) for parts in per_config]


def results_equal(a: list[world.RunResults], b: list[world.RunResults]) -> bool:
    fields = ("within", "found_time_s", "mean_distance", "nest_end", "reps")
    return len(a) == len(b) and all(
        np.array_equal(getattr(x, f), getattr(y, f)) for x, y in zip(a, b, strict=True) for f in fields
    )
