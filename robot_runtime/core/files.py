"""Files the user names: read them within a size limit, check outputs before any work is done.

Every command reads and writes through these few checks, so the same mistake gets the same
one-line message whichever command meets it:

- ``read_limited(path, what, max_bytes)``: the bytes of an input file, refusing directories,
  devices (``/dev/zero`` never ends) and anything larger than ``max_bytes``;
- ``output_file_problem(path, force=...)`` / ``output_dir_problem(path)``: why an output cannot be
  written (its folder is missing or read-only, it is a folder, it exists and ``force`` is off, it
  is a FIFO, a device or a dangling link), or ``None``; they leave nothing behind.
- ``collision_problem(outputs, inputs)``: an output that is one of the command's inputs, or two
  outputs that are one file;
- ``OutputLock`` / ``hold_output``: one writer per output file or results folder (an exclusive
  ``flock`` on a lock file), a second writer refused with ``OutputBusyError``.

Writability is tried with a real file in the target folder, because permission bits say nothing
about read-only mounts or ``/proc``.

The functions return or raise plain ``InputError`` messages without the path's role; callers put
the option or the key in front (``--log``, ``sound_model.include``).
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from robot_runtime.core.errors import InputError

#: The largest input file read whole (configurations, sound models, experiments): 1 MiB.
MAX_TEXT_BYTES = 1 << 20


def _size_text(n: int) -> str:
    for unit, scale in (("GB", 1 << 30), ("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def _a(what: str) -> str:
    return f"an {what}" if what[:1] in "aeiou" else f"a {what}"


def input_problem(path: str | Path, what: str) -> str | None:
    """Why ``path`` cannot be read as a ``what`` (missing, a folder, a device), or ``None``."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        return f"{what} not found: {p}"
    except OSError as err:
        return f"cannot read the {what} {p}: {err.strerror or err}"
    if stat.S_ISDIR(st.st_mode):
        return f"{p} is a folder, not {_a(what)}"
    if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode):
        return f"{p} is a device, not {_a(what)}"
    return None


def read_limited(path: str | Path, what: str, max_bytes: int = MAX_TEXT_BYTES) -> bytes:
    """The whole content of ``path``, or ``InputError`` (missing, folder, device, too large).

    Pipes are read up to the limit too (``--config <(...)``); more than ``max_bytes`` is refused
    with the size, because no file of that kind is that large: it is the wrong file.
    """
    problem = input_problem(path, what)
    if problem:
        raise InputError(problem)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise InputError(f"cannot read the {what} {path}: {err.strerror or err}") from None
    if len(data) > max_bytes:
        try:
            size = _size_text(os.stat(path).st_size)
        except OSError:
            size = "more"
        raise InputError(
            f"the {what} {path} is {size}, more than the {_size_text(max_bytes)} {_a(what)} "
            "may have: is this the right file?"
        )
    return data


def writable_dir_problem(folder: str | Path) -> str | None:
    """Why no file can be created in ``folder`` (missing, not a folder, read-only, full), or ``None``."""
    d = Path(folder)
    if not d.exists():
        return f"folder {str(d)!r} does not exist"
    if not d.is_dir():
        return f"{str(d)!r} is not a folder"
    try:
        fd, probe = tempfile.mkstemp(prefix=".robot-runtime-probe-", dir=d)
    except OSError as err:
        return f"cannot create files in {str(d)!r}: {err.strerror or err}"
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass
    return None


def _special_problem(p: Path) -> str | None:
    """Why ``p`` (which may not exist) is no place for an output: a dangling link, a FIFO, a device."""
    if p.is_symlink() and not p.exists():
        return (
            f"{str(p)!r} is a symbolic link to a missing file: writing would create its target "
            f"{os.readlink(p)!r}; remove the link or give another name"
        )
    try:
        st = p.stat()
    except OSError:
        return None
    if stat.S_ISFIFO(st.st_mode) or stat.S_ISSOCK(st.st_mode):
        return f"{str(p)!r} is a pipe or socket, not a file: the run would hang waiting for a reader"
    if (stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)) and not _is_devnull(p):
        return f"{str(p)!r} is a device, not a file"
    return None


def _is_devnull(p: Path) -> bool:
    try:
        return os.path.samefile(p, os.devnull)
    except OSError:
        return False


def output_file_problem(path: str | Path, *, force: bool = False) -> str | None:
    """Why ``path`` cannot be written as a new output file, or ``None`` when it can.

    An existing regular file is kept unless ``force``; the folder must already exist. FIFOs,
    sockets, devices and dangling links are refused (a run would hang, or write somewhere the
    user did not name); ``/dev/null`` is the one device taken: it discards, and loses nothing.
    """
    p = Path(path)
    if p.is_dir():
        return f"{str(p)!r} is a folder: give a file name"
    special = _special_problem(p)
    if special:
        return special
    if p.exists():
        if p.is_file() and not force:
            return f"{str(p)!r} already exists: add --force to overwrite it, or choose another name"
        if not os.access(p, os.W_OK):
            return f"{str(p)!r} is not writable"
        return None
    return writable_dir_problem(p.parent if str(p.parent) else ".")


def _same_path(a: str | Path, b: str | Path) -> bool:
    """Both name one file: the same inode when both exist, else the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def collision_problem(
    outputs: dict[str, str | Path | None], inputs: dict[str, str | Path | None] | None = None
) -> str | None:
    """Why these outputs of one command collide: one is an input, or two are the same file.

    ``outputs`` and ``inputs`` map what each is (``--log``, ``the configuration``) to its path
    (None: not given). Devnull is exempt: any number of outputs may discard into it.
    """
    given = [(k, v) for k, v in outputs.items() if v is not None and not _is_devnull(Path(v))]
    for what, path in given:
        for in_what, in_path in (inputs or {}).items():
            if in_path is not None and _same_path(path, in_path):
                return f"{what} {str(path)!r} is {in_what}: it would be overwritten; choose another name"
    for i, (a, pa) in enumerate(given):
        for b, pb in given[i + 1 :]:
            if _same_path(pa, pb):
                return f"{a} and {b} name the same file {str(pa)!r}: give each its own"
    return None


def output_dir_problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be used as an output folder, or ``None``; nothing is created.

    A missing folder is fine when its nearest existing parent is a writable folder (the command
    creates it when it writes).
    """
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            return f"{str(p)!r} exists and is not a folder"
        return writable_dir_problem(p)
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f"cannot create the folder {str(p)!r}: {str(parent)!r} is not a folder"
    problem = writable_dir_problem(parent)
    return f"cannot create the folder {str(p)!r}: {problem}" if problem else None


# -- one writer per output ---------------------------------------------------------------------

#: The lock file a folder lock keeps inside the folder it guards (a study's results folder).
FOLDER_LOCK_NAME = ".robot-runtime.lock"


class OutputBusyError(InputError):
    """Another process is writing the same output: refused before any work (exit status 2)."""


def _lock_file_for(path: Path, folder: bool) -> Path:
    return path / FOLDER_LOCK_NAME if folder else path.parent / f".{path.name}.lock"


class OutputLock:
    """An exclusive ``flock`` on an output (a file, or a folder of results), held as a context manager.

    The lock lives on a small lock file (``.NAME.lock`` beside an output file, ``.robot-runtime.lock``
    inside a folder), never on the output itself: writers may replace their file, and a refused
    second writer must not have created or truncated anything. The lock file holds the owner's
    pid for the refusal message; it is removed on release. The kernel releases the lock when the
    process dies however it dies, so a stale lock file never blocks anyone.

    ``OutputLock(path).acquire()`` raises ``OutputBusyError`` (one line) when another process holds
    it. A folder must exist; a study runner holds its folder's lock for its whole run.
    """

    def __init__(self, path: str | Path, *, folder: bool = False) -> None:
        self.path = Path(path)
        self.folder = folder
        self.lock_path = _lock_file_for(self.path, folder)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> OutputLock:
        import fcntl

        if self._fd is not None:
            return self
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
            except OSError as err:
                raise InputError(f"cannot lock {str(self.path)!r} for writing: {err.strerror or err}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _read_owner(fd)
                os.close(fd)
                who = f"another robot-runtime (pid {owner})" if owner else "another robot-runtime"
                raise OutputBusyError(
                    f"{who} is writing {str(self.path)!r} now: wait for it to finish, or choose another name"
                ) from None
            except OSError as err:
                os.close(fd)
                raise InputError(f"cannot lock {str(self.path)!r} for writing: {err.strerror or err}") from None
            # The previous holder may have removed the lock file between our open and our lock:
            # then we hold a lock on a file nobody else can find, and must start again.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path, follow_symlinks=False).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            os.unlink(self.lock_path)  # while still holding it: see acquire
        except OSError:
            pass
        os.close(fd)

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_owner(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return ""
    return text if text.isdigit() else ""


_HELD: dict[tuple[Path, bool], OutputLock] = {}


def hold_output(path: str | Path, *, folder: bool = False) -> OutputLock:
    """Lock ``path`` for the rest of this process (a command's outputs); the same path twice is one lock.

    ``release_output`` gives it back early (a library call that wrote its folder); at exit the
    lock files are removed.
    """
    key = (Path(os.path.abspath(path)), folder)
    lock = _HELD.get(key)
    if lock is None or not lock.held:
        lock = OutputLock(key[0], folder=folder).acquire()
        if not _HELD:
            import atexit

            atexit.register(release_all_outputs)
        _HELD[key] = lock
    return lock


def release_output(path: str | Path, *, folder: bool = False) -> None:
    lock = _HELD.pop((Path(os.path.abspath(path)), folder), None)
    if lock is not None:
        lock.release()


def release_all_outputs() -> None:
    """Give back every lock ``hold_output`` took (the end of a command; also at exit)."""
    for lock in list(_HELD.values()):
        lock.release()
    _HELD.clear()
