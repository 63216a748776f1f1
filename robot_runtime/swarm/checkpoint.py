"""Checkpoints: every finished chunk of a study on disk as it completes, with a manifest of what is done.

A study's folder gets ``NAME-chunks/``: one ``.npz`` file per finished chunk (its ``RunResults``,
no pickles) and ``manifest.json``, which says which study this is (``identity``: experiment,
resolved configurations, seed, repetitions, chunk size, package version), which chunks are done
and the SHA-256 of each chunk file. A chunk is written to a temporary name and renamed, and the
manifest (written the same way) lists it only after that, so a chunk cut short by a signal or a
full disk never looks done. The manifest carries a checksum of its own content, so a hand edit
is found.

A chunk is named by what decides its numbers (its configuration, the seed, its index in the
sweep and its repetitions), so a study that runs several sweeps one after another (``design``
scans d_c) finds its finished chunks again without knowing in which sweep they ran, and a
resumed study gives exactly the numbers of an uninterrupted one.

``ChunkStore.open`` refuses (``ConfigError``: one line, before any work) a folder made by another
study, configuration, seed or version, a damaged manifest and a chunk whose checksum differs.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
from pathlib import Path
from typing import Any

import numpy as np

from robot_runtime.core import provenance as prov
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import to_dict
from robot_runtime.swarm import world

FORMAT = 1
MANIFEST = "manifest.json"
_FIELDS = ("within", "found_time_s", "mean_distance", "nest_end", "reps")


def chunk_dir(folder: str | Path, stem: str) -> Path:
    """Where a study's chunks go: ``FOLDER/STEM-chunks``."""
    return Path(folder) / f"{stem}-chunks"


def _digest(data: Any) -> str:
    text = json.dumps(prov.json_safe(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def identity(name: str, configs: Any, *, seed: int, reps: int, chunk_reps: int, **more: Any) -> dict:
    """What makes two runs of a study the same study; ``configs`` is the resolved configuration data."""
    return {
        "study": name,
        "seed": int(seed),
        "reps": int(reps),
        "chunk_reps": int(chunk_reps),
        "version": prov.package_version(),
        "config_sha256": _digest(configs),
        **prov.json_safe(more),
    }


def chunk_key(config, seed: int, config_index: int, reps) -> str:
    """The name of one chunk: a digest of everything that decides its numbers."""
    reps = [int(r) for r in reps]
    return _digest({"config": to_dict(config), "seed": int(seed), "index": int(config_index), "reps": reps})[:32]


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)  # a reader sees the old file or the whole new one, never a part


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _describe(ident: dict) -> str:
    return (
        f"{ident.get('study')}, seed {ident.get('seed')}, {ident.get('reps')} runs per configuration, "
        f"--chunk-reps {ident.get('chunk_reps')}, robot-runtime {ident.get('version')}"
    )


class ChunkStore:
    """The finished chunks of one study in ``folder`` (see the module doc); ``total_runs`` for progress."""

    def __init__(self, folder: Path, ident: dict, chunks: dict[str, dict], *, total_runs: int = 0) -> None:
        self.folder = Path(folder)
        self.identity = ident
        self.chunks = chunks
        self.total_runs = int(total_runs)
        self.finished = False

    @classmethod
    def open(cls, folder: str | Path, ident: dict, *, total_runs: int = 0, key: str = "--out") -> ChunkStore:
        """The store of ``folder``, checked (refused with one line when it belongs to another study)."""
        folder = Path(folder)
        manifest = folder / MANIFEST
        if not manifest.exists():
            return cls(folder, ident, {}, total_runs=total_runs)
        where = f"{manifest}"
        try:
            data = json.loads(manifest.read_text(encoding="utf-8"))
            body = {k: v for k, v in data.items() if k != "checksum"}
            sound = data.get("format") == FORMAT and data.get("checksum") == _digest(body)
        except (OSError, ValueError, AttributeError):
            sound = False
        if not sound:
            raise ConfigError(
                f"{where} is damaged or was edited (its checksum does not match); nothing was "
                "changed: pass --force to start this study again from nothing",
                key=key,
            )
        if data["identity"] != ident:
            diff = [k for k in sorted(set(ident) | set(data["identity"])) if ident.get(k) != data["identity"].get(k)]
            raise ConfigError(
                f"{folder.parent} holds another study's runs ({_describe(data['identity'])}; "
                f"differs in {', '.join(diff)}); nothing was changed: use another --out, "
                "or --force to replace it",
                key=key,
            )
        chunks = data["chunks"]
        for entry in chunks.values():
            path = folder / entry["file"]
            if not path.is_file() or _sha256_file(path) != entry["sha256"]:
                raise ConfigError(
                    f"the finished chunk {path} is missing or damaged (its checksum differs from "
                    f"the manifest); nothing was changed: pass --force to start again",
                    key=key,
                )
        store = cls(folder, ident, chunks, total_runs=total_runs)
        store.finished = bool(data.get("finished"))
        return store

    @property
    def done_runs(self) -> int:
        return sum(int(e["runs"]) for e in self.chunks.values())

    def has(self, name: str) -> bool:
        return name in self.chunks

    def load(self, name: str) -> world.RunResults:
        with np.load(self.folder / self.chunks[name]["file"], allow_pickle=False) as data:
            return world.RunResults(*(np.array(data[f]) for f in _FIELDS))

    def save(self, name: str, result: world.RunResults) -> None:
        """Write one finished chunk (atomically), then list it in the manifest."""
        self.folder.mkdir(parents=True, exist_ok=True)
        import io

        buffer = io.BytesIO()
        np.savez(buffer, **{f: getattr(result, f) for f in _FIELDS})
        data = buffer.getvalue()
        file = f"chunk-{name}.npz"
        # A stop signal waits until the chunk, the manifest and the count in memory agree, so the
        # line that reports how many runs are kept says what the manifest on disk holds.
        with _signals_held():
            _atomic_write(self.folder / file, data)
            self.chunks[name] = {
                "file": file,
                "sha256": hashlib.sha256(data).hexdigest(),
                "runs": int(len(result.reps)),
            }
            self._write_manifest()

    def mark_finished(self) -> None:
        """Every result file of the study is written: re-running the command no longer resumes it."""
        self.finished = True
        self._write_manifest()

    def _write_manifest(self) -> None:
        body = {"format": FORMAT, "identity": self.identity, "finished": self.finished, "chunks": self.chunks}
        _atomic_write(
            self.folder / MANIFEST, (json.dumps({**body, "checksum": _digest(body)}, indent=1) + "\n").encode()
        )

    def remove(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(self.folder)


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT, SIGTERM and SIGHUP back (delivered on leaving) while a few writes must land together."""
    stops = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
