"""A real-audio test bed: a private PulseAudio server with a silent 48 kHz mono null sink.

Whatever is played into the null sink can be recorded from its ``.monitor`` source, so the
speaker and microphone backends can be tested end to end with real streams and real timing on a
machine without a sound card. The server runs as the current user (root in CI) in a private
``XDG_RUNTIME_DIR``; ``PULSE_SERVER`` points clients at its socket. Both variables must be set
before sounddevice is imported, because PortAudio lists its devices once, when it starts
(``refresh_portaudio()`` restarts PortAudio for a process that imported it too early).

Needs the Debian packages ``pulseaudio``, ``pulseaudio-utils`` and ``libportaudio2`` (which bring
the ALSA pulse plugin that PortAudio's ALSA host API uses to reach the server).

Run by hand: ``python tests/audio_testbed.py`` starts a server, prints the variables to export
and keeps it running until Ctrl-C.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SINK = "testbed"
RATE_HZ = 48000


class TestbedUnavailable(RuntimeError):
    """The sound server cannot run on this machine (the message says why)."""


class SoundServer:
    """One private pulseaudio daemon; ``start()`` / ``stop()``, or use it as a context manager."""

    def __init__(self, sink: str = SINK, rate_hz: int = RATE_HZ) -> None:
        self.sink = sink
        self.rate_hz = rate_hz
        self.runtime_dir: Path | None = None
        self.pid: int | None = None

    @property
    def socket(self) -> Path:
        assert self.runtime_dir is not None
        return self.runtime_dir / "pulse" / "native"

    @property
    def env(self) -> dict[str, str]:
        """The variables a client needs to reach this server."""
        assert self.runtime_dir is not None
        return {"XDG_RUNTIME_DIR": str(self.runtime_dir), "PULSE_SERVER": f"unix:{self.socket}"}

    def start(self, timeout_s: float = 10.0) -> SoundServer:
        exe = shutil.which("pulseaudio")
        if exe is None:
            raise TestbedUnavailable(
                "pulseaudio is not installed (Debian: apt-get install pulseaudio pulseaudio-utils libportaudio2)"
            )
        self.runtime_dir = Path(tempfile.mkdtemp(prefix="audio-testbed-"))
        (self.runtime_dir / "pulse").mkdir()
        # HOME too, so the server keeps its cookie and state out of the real home directory.
        env = {**os.environ, **self.env, "HOME": str(self.runtime_dir)}
        cmd = [
            exe,
            "--daemonize=yes",
            "-n",
            "--exit-idle-time=-1",
            "--disable-shm=yes",
            "--log-target=file:" + str(self.runtime_dir / "pulseaudio.log"),
            "-L",
            f"module-native-protocol-unix auth-anonymous=1 socket={self.socket}",
            "-L",
            f"module-null-sink sink_name={self.sink} rate={self.rate_hz} channels=1 "
            f"sink_properties=device.description={self.sink}",
        ]
        proc = subprocess.run(cmd, env=env, cwd=self.runtime_dir, capture_output=True, text=True, timeout=timeout_s)
        if proc.returncode != 0:
            log = self._log_tail()
            self._cleanup()
            raise TestbedUnavailable(f"pulseaudio did not start (exit {proc.returncode}): {proc.stderr.strip() or log}")
        deadline = time.monotonic() + timeout_s
        while not self.socket.exists():
            if time.monotonic() > deadline:
                self.stop()
                raise TestbedUnavailable(f"pulseaudio started but opened no socket: {self._log_tail()}")
            time.sleep(0.02)
        self.pid = self._read_pid()
        self._set_defaults(env)
        return self

    def _set_defaults(self, env: dict) -> None:
        pactl = shutil.which("pactl")
        if pactl is None:  # the null sink is the only sink, so it is the default anyway
            return
        for what, name in (("set-default-sink", self.sink), ("set-default-source", f"{self.sink}.monitor")):
            subprocess.run([pactl, what, name], env=env, capture_output=True, timeout=10, check=True)

    def _read_pid(self) -> int | None:
        pid_file = self.runtime_dir / "pulse" / "pid"
        for _ in range(100):
            with contextlib.suppress(OSError, ValueError):
                return int(pid_file.read_text().split()[0])
            time.sleep(0.01)
        return None

    def _log_tail(self) -> str:
        with contextlib.suppress(OSError, TypeError):
            return " | ".join((self.runtime_dir / "pulseaudio.log").read_text().splitlines()[-5:])
        return ""

    @property
    def running(self) -> bool:
        if self.pid is None:
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        return True

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the daemon this object started (by its pid) and remove its directory."""
        if self.pid is not None and self.running:
            os.kill(self.pid, signal.SIGTERM)
            deadline = time.monotonic() + timeout_s
            while self.running and time.monotonic() < deadline:
                time.sleep(0.02)
            if self.running:
                os.kill(self.pid, signal.SIGKILL)
        self.pid = None
        self._cleanup()

    def _cleanup(self) -> None:
        if self.runtime_dir is not None:
            shutil.rmtree(self.runtime_dir, ignore_errors=True)

    def __enter__(self) -> SoundServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def refresh_portaudio() -> None:
    """Make an already imported sounddevice list the devices again (PortAudio lists them at start)."""
    sd = sys.modules.get("sounddevice")
    if sd is not None:
        sd._terminate()
        sd._initialize()


def main() -> int:
    server = SoundServer()
    try:
        server.start()
    except TestbedUnavailable as err:
        print(f"test bed unavailable: {err}", file=sys.stderr)
        return 1
    for key, value in server.env.items():
        print(f"export {key}={value}")
    print(
        f"# null sink {server.sink!r} ({server.rate_hz} Hz mono); record from {server.sink}.monitor. "
        f"Ctrl-C stops the server.",
        file=sys.stderr,
    )
    try:
        while server.running:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
