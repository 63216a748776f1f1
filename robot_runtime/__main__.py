"""``python -m robot_runtime`` is the same as the ``robot-runtime`` console script."""

import os
import signal
import sys

# Before the imports below (a second or more on a busy machine): a SIGTERM or SIGHUP meanwhile
# interrupts as Ctrl-C does, and main() turns it into one line and status 130.
for _s in (signal.SIGTERM, signal.SIGHUP):
    signal.signal(_s, signal.default_int_handler)

try:
    from robot_runtime.cli import main
except (KeyboardInterrupt, RuntimeError) as err:  # RuntimeError: an interrupt inside a class being made
    if isinstance(err, RuntimeError) and not isinstance(err.__cause__ or err.__context__, KeyboardInterrupt):
        raise
    sys.stderr.write("robot-runtime: interrupted\n")
    sys.stderr.flush()
    # Nothing was started yet (no device, no file, no exit handler of ours); a plain exit here can
    # still end as "killed by SIGINT" when the interrupt landed inside an import, so leave now.
    os._exit(130)

status = main()
if status == 130:
    # CPython kills a process with SIGINT at exit (status -2, not 130) once an interrupt has
    # passed through exec() of a string at any time, even one caught (dataclasses do that while a
    # module loads). main() has closed every device and file by now: flush and leave with 130.
    import logging

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away; nothing more to say to it
            pass
    os._exit(status)
sys.exit(status)
