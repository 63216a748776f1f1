"""``robot-runtime audio``: list sound devices, watch a live microphone level, play the nest's noise.

    robot-runtime audio devices
    robot-runtime audio level [--device X] [--duration S] [--gain G] [--rate HZ] [--highpass HZ]
    robot-runtime audio noise [--device X] [--volume V] [--duration S] [--seed N]

sounddevice is imported inside the handlers only, so the CLI starts without PortAudio; every
command checks first that the ``robot`` extra is installed. Each takes ``--json`` for its result
(the device list, the level or playback statistics) as JSON on stdout.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from robot_runtime.app.config import MAX_DURATION_S
from robot_runtime.cli import checks, logs
from robot_runtime.cli.shared_options import add_json, print_json
from robot_runtime.core import extras

#: ``--duration``: checked before a device is opened, so a typo never starts an endless meter.
DURATION = checks.number(0.0, MAX_DURATION_S, lo_open=True)


def register(sub) -> None:
    audio = sub.add_parser(
        "audio",
        help="sound devices: list them, meter a microphone, play noise",
        description="Check the real audio path of a robot before a run.",
    )
    cmds = audio.add_subparsers(dest="audio_command", metavar="AUDIO_COMMAND")
    audio.set_defaults(func=lambda args: (audio.print_help(), 2)[1])

    p = cmds.add_parser("devices", help="table of sound devices, their channels and default rates")
    add_json(p, "the devices")
    p.set_defaults(func=cmd_devices)

    p = cmds.add_parser("level", help="live level meter of a microphone (bar, level, samples/s, overflows)")
    p.add_argument("--device", default=None, help="name part or index (default: the system's input)")
    p.add_argument("--duration", type=DURATION, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--gain", type=float, default=None, help="level per RMS unit (default: the backend's)")
    p.add_argument("--rate", type=int, default=None, metavar="HZ", help="sample rate (default 48000)")
    p.add_argument("--channel", type=int, default=None, help="input channel, from 0")
    p.add_argument("--highpass", type=float, default=None, metavar="HZ", help="high-pass corner")
    add_json(p, "the final statistics (the meter then goes to stderr, on a terminal only)")
    p.set_defaults(func=cmd_level)

    p = cmds.add_parser("noise", help="play the nest's white noise")
    p.add_argument("--device", default=None, help="name part or index (default: the system's output)")
    p.add_argument("--volume", type=float, default=0.5, help="0..1 (default 0.5)")
    p.add_argument("--duration", type=DURATION, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--seed", type=checks.seed, default=None, help="seed of the noise")
    p.add_argument("--distribution", default=None, help="gaussian or uniform")
    add_json(p, "the playback statistics")
    p.set_defaults(func=cmd_noise)


def _require(args: argparse.Namespace, *, realtime: bool = True) -> None:
    needs = ("sounddevice", "scipy") if getattr(args, "highpass", None) else ("sounddevice",)
    extras.require("robot", f"audio {args.audio_command}", needs)
    if realtime:
        logs.wall_clock()


def _config(cls, args: argparse.Namespace, keys: dict[str, str]):
    from robot_runtime.core.schema import build

    data = {key: getattr(args, opt) for key, opt in keys.items() if getattr(args, opt) is not None}
    return build(cls, data, source="command line")


def cmd_devices(args: argparse.Namespace) -> int:
    from robot_runtime.drivers.audio.devices import device_table, import_sounddevice, list_devices

    _require(args, realtime=False)
    devices = list_devices(import_sounddevice())
    if args.json:
        print_json({"devices": devices})
    else:
        print(device_table(devices))
    if not devices:
        from robot_runtime.drivers.audio.devices import server_hint

        print(server_hint(), file=sys.stderr)
        return 1
    return 0


def meter_line(level: float, gain: float, rate_hz: float, overflows: int, width: int = 30) -> str:
    """One meter line: a bar on a dB scale of the RMS (-60..0 dBFS), the level, rate, overflows."""
    rms = level / gain if gain > 0 else 0.0
    db = 20 * math.log10(rms) if rms > 0 else -math.inf
    filled = 0 if db == -math.inf else max(0, min(width, round((db + 60) / 60 * width)))
    db_text = "  -inf" if db == -math.inf else f"{db:6.1f}"
    return (
        f"[{'#' * filled}{' ' * (width - filled)}] level {level:10.3f}  {db_text} dBFS  "
        f"{rate_hz:5.1f} samples/s  overflows {overflows}"
    )


def cmd_level(args: argparse.Namespace) -> int:
    from robot_runtime.drivers.audio.config import MicrophoneConfig
    from robot_runtime.drivers.audio.microphone import SoundDeviceMicrophone

    _require(args)
    config = _config(
        MicrophoneConfig,
        args,
        {"device": "device", "gain": "gain", "sample_rate_hz": "rate", "channel": "channel", "highpass_hz": "highpass"},
    )
    # With --json the meter goes to stderr, and only to a terminal (a log gets the result alone).
    meter = sys.stderr if args.json else sys.stdout
    tty = meter.isatty()
    show = tty or not args.json
    levels: list[float] = []
    with SoundDeviceMicrophone(config) as mic:
        if show:
            print(
                f"metering {mic.device.label()} at {config.sample_rate_hz} Hz, {mic.block_frames} frames "
                f"per sample; Ctrl-C stops",
                file=meter,
                flush=True,
            )
        start = time.monotonic()
        window: list[tuple[float, int]] = [(start, 0)]
        next_print = start + (0.1 if tty else 1.0)
        try:
            while args.duration is None or time.monotonic() - start < args.duration:
                time.sleep(0.05)
                new = mic.drain()
                levels.extend(s.level for s in new)
                now = time.monotonic()
                if now < next_print or not levels:
                    continue
                next_print = now + (0.1 if tty else 1.0)
                stats = mic.stats()
                window.append((now, stats["samples"]))
                # Keep the newest entry older than 1 s too, so the rate spans a full second.
                old = [i for i, w in enumerate(window) if now - w[0] > 1.0]
                window = window[old[-1] :] if old else window
                (t0, n0), (t1, n1) = window[0], window[-1]
                rate = (n1 - n0) / (t1 - t0) if t1 > t0 else 0.0
                line = meter_line(levels[-1], config.gain, rate, stats["overflows"])
                if show:
                    print(("\r" + line) if tty else line, end="" if tty else "\n", file=meter, flush=True)
        except KeyboardInterrupt:
            pass
        elapsed = time.monotonic() - start
        stats = mic.stats()
    if tty and show:
        print(file=meter)
    mean = sum(levels) / len(levels) if levels else math.nan
    if args.json:
        print_json(
            {
                "device": mic.device.label(),
                "samples": stats["samples"],
                "elapsed_s": elapsed,
                "mean_level": mean,
                "overflows": stats["overflows"],
                "underflows": stats["underflows"],
            }
        )
        return 0
    print(
        f"{stats['samples']} samples in {elapsed:.1f} s, mean level {mean:.3f}, "
        f"overflows {stats['overflows']}, underflows {stats['underflows']}"
    )
    return 0


def cmd_noise(args: argparse.Namespace) -> int:
    from robot_runtime.drivers.audio.config import SpeakerConfig
    from robot_runtime.drivers.audio.speaker import SoundDeviceSpeaker

    _require(args)
    config = _config(
        SpeakerConfig, args, {"device": "device", "volume": "volume", "seed": "seed", "distribution": "distribution"}
    )
    with SoundDeviceSpeaker(config) as speaker:
        how_long = f"for {args.duration:g} s" if args.duration is not None else "until Ctrl-C"
        print(
            f"playing {config.distribution} noise on {speaker.device.label()} at volume {config.volume:g} {how_long}",
            file=sys.stderr if args.json else sys.stdout,
            flush=True,
        )
        speaker.start()
        start = time.monotonic()
        try:
            while args.duration is None or time.monotonic() - start < args.duration:
                time.sleep(0.05)
        except KeyboardInterrupt:
            pass
        speaker.stop()
        stats = speaker.stats()
    elapsed = time.monotonic() - start
    if args.json:
        print_json(
            {
                "device": speaker.device.label(),
                "blocks": stats["blocks"],
                "elapsed_s": elapsed,
                "underflows": stats["underflows"],
            }
        )
        return 0
    print(f"played {stats['blocks']} blocks in {elapsed:.1f} s, underflows {stats['underflows']}")
    return 0
