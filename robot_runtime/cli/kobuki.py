"""``robot-runtime kobuki ...``: decode and encode Kobuki frames, watch a live base, run the emulator.

- ``kobuki decode HEX... | --file capture.bin [--commands]``: JSON of every frame found plus the
  decoder's rejection counts (``--commands`` decodes host-to-base traffic); a file is read and
  written out in chunks, so its size does not matter;
- ``kobuki encode KIND ARGS``: one command frame as spaced upper-case hex on one line;
- ``kobuki monitor PORT``: live sensors, pose and link statistics;
- ``kobuki emulate``: start the firmware emulator, print its port, run until interrupted
  (SIGINT, SIGTERM or SIGHUP; its ``--link`` is removed on the way out, and a ``--link`` path
  that exists and is not a symlink, or is a live link to anything but a pseudo-terminal, is
  refused with exit status 2).

``serial`` is imported only inside ``monitor`` (through the driver), which first checks that the
``robot`` extra is installed; ``monitor`` and ``emulate`` run on the wall clock, so their log
lines carry the time.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time

from robot_runtime.app.config import MAX_DURATION_S
from robot_runtime.cli import checks, logs
from robot_runtime.core import extras
from robot_runtime.core.errors import InputError
from robot_runtime.core.provenance import json_safe


def register(sub) -> None:
    parser = sub.add_parser(
        "kobuki",
        help="Kobuki base tools: decode, encode, monitor, emulate",
        description="Tools for the TurtleBot2 Kobuki base and its serial protocol.",
    )
    kob = parser.add_subparsers(dest="kobuki_command", metavar="SUBCOMMAND", required=True)

    p = kob.add_parser("decode", help="decode frames from hex or a capture file, as JSON")
    p.add_argument("hex", nargs="*", help="bytes as hex, e.g. AA 55 03 04 01 03 05 (spaces optional)")
    p.add_argument("--file", help="a binary capture (e.g. from a spy:// URL or a serial logger)")
    p.add_argument("--commands", action="store_true", help="decode host-to-base commands, not feedback")
    p.set_defaults(func=_decode)

    p = kob.add_parser("encode", help="print one command frame as hex")
    enc = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    e = enc.add_parser("base-control", help="SPEED [mm/s] RADIUS [mm] (0 straight, 1 spin)")
    e.add_argument("speed", type=int)
    e.add_argument("radius", type=int)
    e = enc.add_parser("twist", help="V [m/s] W [rad/s], converted to speed and radius")
    e.add_argument("v", type=float)
    e.add_argument("w", type=float)
    e = enc.add_parser("sound", help="FREQ_HZ DURATION_MS (with --note, the first value is the raw note)")
    e.add_argument("frequency", type=float)
    e.add_argument("duration_ms", type=int)
    e.add_argument("--note", action="store_true", help="the first value is the firmware's note number")
    e = enc.add_parser("sequence", help="N: 0 on, 1 off, 2 recharge, 3 button, 4 error, 5/6 cleaning")
    e.add_argument("number")
    e = enc.add_parser("request-extra", help="FLAGS: 0x01 hardware, 0x02 firmware, 0x08 unique id")
    e.add_argument("flags")
    e = enc.add_parser("gp-output", help="BITS: the whole general-purpose output word (e.g. 0x00F0)")
    e.add_argument("bits")
    enc.add_parser("get-gain", help="ask for the wheel controller gains")
    e = enc.add_parser("set-gain", help="TYPE (0 factory, 1 user) P I D (x1000)")
    for name in ("type", "p", "i", "d"):
        e.add_argument(name)
    p.set_defaults(func=_encode)

    p = kob.add_parser("monitor", help="show live sensors and link statistics of a base")
    p.add_argument("port", help="device or pyserial URL, e.g. /dev/kobuki")
    p.add_argument(
        "--interval",
        type=checks.number(0.0, 3600.0, lo_open=True),
        default=0.5,
        help="seconds between refreshes (default 0.5)",
    )
    p.add_argument(
        "--count",
        type=checks.integer(0),
        default=0,
        help="stop after this many refreshes (0: until Ctrl-C, SIGTERM or SIGHUP, status 0)",
    )
    p.set_defaults(func=_monitor)

    p = kob.add_parser("emulate", help="run the firmware emulator on a pseudo-terminal")
    p.add_argument("--link", help="also make this symlink to the pty (what a udev rule does for a real base)")
    p.add_argument("--firmware", default="1.2.0", help="firmware version to report (default 1.2.0)")
    p.add_argument(
        "--fault-rate", type=checks.number(0.0, 1.0), default=0.0, help="fraction of frames given a random fault"
    )
    p.add_argument("--seed", type=checks.seed, default=0)
    p.add_argument(
        "--duration",
        type=checks.number(0.0, MAX_DURATION_S),
        default=0.0,
        help="stop after this many seconds (0: never)",
    )
    p.set_defaults(func=_emulate)


def _int(text: str, name: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise ValueError(f"{name} must be an integer (decimal or 0x hex), got {text!r}") from None


#: Bytes read from a capture file at a time: the decoder holds at most one frame beyond this.
READ_CHUNK = 1 << 16


class _StreamedJson:
    """Writes ``{"frames": [...], KEY: VALUE, ...}`` exactly as ``json.dumps(..., indent=1)`` would,
    one frame at a time, so a capture of any size is decoded in bounded memory."""

    def __init__(self, out) -> None:
        self.out = out
        self.count = 0
        out.write('{\n "frames": [')

    def frame(self, entry: dict) -> None:
        text = json.dumps(entry, indent=1).replace("\n", "\n  ")
        self.out.write(("\n  " if self.count == 0 else ",\n  ") + text)
        self.count += 1

    def finish(self, tail: dict) -> None:
        self.out.write("\n ]" if self.count else "]")
        for key, value in tail.items():
            self.out.write(f",\n {json.dumps(key)}: " + json.dumps(value, indent=1).replace("\n", "\n "))
        self.out.write("\n}\n")
        self.out.flush()


def _frame_entry(frame, commands: bool) -> dict:
    from robot_runtime.drivers.kobuki import codec

    entry = {"offset": frame.offset, "hex": codec.hex_string(frame.raw)}
    if commands:
        entry["commands"] = [{"name": c.name, **c.values} for c in codec.parse_commands(frame.subpayloads)]
    else:
        fb = codec.parse_feedback(frame.subpayloads)
        for f in dataclasses.fields(fb):
            value = getattr(fb, f.name)
            if value is not None and value != ():
                entry[f.name] = json_safe(value)
    return entry


def _chunks(path: str):
    with open(path, "rb") as fh:
        while chunk := fh.read(READ_CHUNK):
            yield chunk


def _decode(args) -> int:
    from robot_runtime.core.files import input_problem
    from robot_runtime.drivers.kobuki import codec
    from robot_runtime.drivers.kobuki.decoder import FrameDecoder

    if args.file and args.hex:
        raise InputError("give either hex bytes or --file, not both")
    if args.file:
        problem = input_problem(args.file, "capture file")
        if problem:  # a device such as /dev/zero never ends: a live base is watched with kobuki monitor
            raise InputError(
                problem
                + ("; to watch a live base use: robot-runtime kobuki monitor PORT" if "device" in problem else "")
            )
        chunks = _chunks(args.file)
    elif args.hex:
        try:
            chunks = iter([codec.parse_hex(" ".join(args.hex))])
        except ValueError as err:
            raise InputError(f"{err}; write bytes as hex pairs, e.g. AA 55 03 04 01 03 05") from None
    else:
        raise InputError("nothing to decode: give hex bytes (AA 55 ...) or --file capture.bin")
    decoder = FrameDecoder.for_commands() if args.commands else FrameDecoder()
    out = _StreamedJson(sys.stdout)
    error = None
    try:
        for chunk in chunks:
            for frame in decoder.feed(chunk):
                out.frame(_frame_entry(frame, args.commands))
    except OSError as err:  # the file went away or the disk failed mid-way: report what was read
        error = f"cannot read {args.file}: {err.strerror or err}"
    for frame in decoder.flush():  # the input is complete: nothing to wait for
        out.frame(_frame_entry(frame, args.commands))
    tail = {
        "frame_count": out.count,
        "rejected": dict(decoder.rejected),
        "bytes_in": decoder.bytes_in,
        "bytes_skipped": decoder.bytes_skipped,
        "incomplete_bytes": decoder.pending,
    }
    if error:
        tail["error"] = error
    out.finish(tail)
    if error:
        print(f"robot-runtime kobuki: {error} (after {decoder.bytes_in} bytes)", file=sys.stderr)
        return 1
    return 0


def _encode(args) -> int:
    from robot_runtime.drivers.kobuki import codec

    try:
        kind = args.kind
        if kind == "base-control":
            sub = codec.base_control(args.speed, args.radius)
        elif kind == "twist":
            sub = codec.base_control(*codec.twist_to_speed_radius(args.v, args.w))
        elif kind == "sound":
            if args.note:
                if not args.frequency.is_integer():
                    raise ValueError(f"a note number is an integer, got {args.frequency}")
                note = int(args.frequency)
            else:
                note = codec.note_for_frequency(args.frequency)
            sub = codec.sound(note, args.duration_ms)
        elif kind == "sequence":
            name = args.number.lower()
            number = codec.SOUND_SEQUENCES[name] if name in codec.SOUND_SEQUENCES else _int(name, "N")
            sub = codec.sound_sequence(number)
        elif kind == "request-extra":
            sub = codec.request_extra(_int(args.flags, "FLAGS"))
        elif kind == "gp-output":
            sub = codec.gp_output(_int(args.bits, "BITS"))
        elif kind == "get-gain":
            sub = codec.get_controller_gain()
        else:  # set-gain
            sub = codec.set_controller_gain(
                _int(args.type, "TYPE"), _int(args.p, "P"), _int(args.i, "I"), _int(args.d, "D")
            )
    except ValueError as err:
        raise InputError(f"encode {args.kind}: {err}") from None
    print(codec.hex_string(codec.frame(sub)))
    return 0


_CHARGER = {
    0: "discharging",
    2: "docked, charged",
    6: "docked, charging",
    0x12: "adapter, charged",
    0x16: "adapter, charging",
}


def _monitor_line(base, t0: float) -> str:
    s = base.stats()
    fb = base.latest()
    state = base.state()
    pose = state.pose
    parts = [
        f"{time.monotonic() - t0:6.1f}s",
        "link UP" if s["link_up"] else "link DOWN",
        f"{s['frames_per_s']:4.0f} fr/s",
        f"frames {s['frames']}",
        "rejected "
        + " ".join(f"{k[9:]}={s[k]}" for k in sorted(s) if k.startswith("rejected_") and k != "rejected_total"),
        f"reconnects {s['reconnects']}",
    ]
    if fb.basic is not None:
        b = fb.basic
        parts += [
            f"battery {b.battery_v:.1f} V",
            _CHARGER.get(b.charger, f"charger 0x{b.charger:02X}"),
            f"bumper {b.bumper:03b} cliff {b.cliff:03b} drop {b.wheel_drop:02b}",
            f"buttons {b.buttons:03b}",
            f"enc {b.left_encoder}/{b.right_encoder}",
        ]
    if fb.inertial is not None:
        parts.append(f"gyro {fb.inertial.angle_cdeg / 100:.2f} deg")
    parts.append(f"pose {pose.x_m:+.3f} {pose.y_m:+.3f} m {math.degrees(pose.heading_rad):+.1f} deg")
    return " | ".join(parts)


def _monitor(args) -> int:
    from robot_runtime.drivers.kobuki.config import KobukiConfig
    from robot_runtime.drivers.kobuki.driver import KobukiBase

    extras.require("robot", "kobuki monitor", ("serial",))
    logs.wall_clock()
    # Ctrl-C (or SIGTERM, SIGHUP: the command line makes them interrupt alike) is how a monitor
    # ends: the base is let go and the status is 0, whether it had connected yet or not.
    try:
        base = KobukiBase(KobukiConfig(port=args.port))
    except KeyboardInterrupt:  # the driver has closed the port and its guardian already
        return 0
    t0 = time.monotonic()
    try:
        hw, fw = base.hw_version, base.fw_version
        print(
            f"Kobuki on {args.port}: hardware {hw}, firmware {fw}, udid {base.udid}, gains {base.controller_info}",
            flush=True,
        )
        n = 0
        while args.count <= 0 or n < args.count:
            time.sleep(args.interval)
            print(_monitor_line(base, t0), flush=True)
            n += 1
    except KeyboardInterrupt:
        pass
    finally:
        base.close()
    return 0


def _check_link(link: str) -> None:
    """The emulator replaces an old link of its own, but never a file, and needs a folder that takes files."""
    import os
    from pathlib import Path

    from robot_runtime.core.errors import ConfigError
    from robot_runtime.core.files import writable_dir_problem

    path = Path(link)
    if os.path.lexists(path) and not path.is_symlink():
        raise ConfigError(f"{link} exists and is not a symlink: not replacing it, give a new name", key="--link")
    # A stale link (its pty is gone) or one to another pty is an earlier emulator's; a live link to
    # anything else is most likely a real base's udev link (/dev/kobuki -> ttyUSB0): never touch it.
    target = os.path.realpath(path)
    if path.is_symlink() and path.exists() and not target.startswith("/dev/pts/"):
        raise ConfigError(
            f"{link} links to {target}, which is not an emulator's pseudo-terminal (a real base's "
            "udev link?): not replacing it, give a new name",
            key="--link",
        )
    problem = writable_dir_problem(path.parent)
    if problem:
        raise ConfigError(problem, key="--link")


def _emulate(args) -> int:
    from robot_runtime.app.signals import StopSignals
    from robot_runtime.drivers.kobuki.emulator import KobukiEmulator

    logs.wall_clock()
    try:
        firmware = tuple(int(x) for x in args.firmware.split("."))
        if len(firmware) != 3:
            raise ValueError
    except ValueError:
        raise InputError(f"--firmware must look like 1.2.0, got {args.firmware!r}") from None
    if args.link:
        _check_link(args.link)
    emu = KobukiEmulator(link=args.link, firmware=firmware, seed=args.seed)
    # Every stop signal ends it like Ctrl-C does, so the link never outlives the emulator.
    try:
        with StopSignals():
            _serve_emulator(emu, args)
    except InputError as err:
        raise InputError(f"emulate --link: {err}") from None
    except KeyboardInterrupt:
        pass
    return 0


def _serve_emulator(emu, args) -> None:
    try:
        emu.start()
        emu.set_fault_rate(args.fault_rate)
        print(emu.port, flush=True)
        print(
            f"Kobuki emulator (firmware {args.firmware}) on {emu.pty_path}; "
            f"try: robot-runtime kobuki monitor {emu.port}   (Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )
        deadline = time.monotonic() + args.duration if args.duration > 0 else math.inf
        while time.monotonic() < deadline:
            time.sleep(min(0.2, max(0.0, deadline - time.monotonic())))
    finally:
        emu.close()
