"""``python -m robot_runtime`` is the same as the ``robot-runtime`` console script."""

import signal
import sys

# Before the imports below (a second or more on a busy machine): a SIGTERM or SIGHUP meanwhile
# interrupts as Ctrl-C does, and main() turns it into one line and status 130.
for _s in (signal.SIGTERM, signal.SIGHUP):
    signal.signal(_s, signal.default_int_handler)

try:
    from robot_runtime.cli import main
except KeyboardInterrupt:
    sys.stderr.write("robot-runtime: interrupted\n")
    sys.exit(130)

sys.exit(main())
