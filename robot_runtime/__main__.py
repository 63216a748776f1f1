"""``python -m robot_runtime`` is the same as the ``robot-runtime`` console script."""

import os
import sys

# Everything from the first handler on inside the try: a stop signal that lands between two lines
# is then still one line and status 130, never a traceback (or death by SIGINT, status -2).
try:
    # First, before the imports below (a second or more on a busy machine): from here on SIGTERM
    # and SIGHUP interrupt as Ctrl-C does, through a stop-signal scope that stays entered for the
    # whole process, so an interrupt some library swallows while it loads still ends the command.
    from robot_runtime.app.signals import StopSignals

    StopSignals().__enter__()
    from robot_runtime.cli import main

    status = main()
except (KeyboardInterrupt, RuntimeError) as err:  # RuntimeError: an interrupt inside a class being made
    if isinstance(err, RuntimeError) and not isinstance(err.__cause__ or err.__context__, KeyboardInterrupt):
        raise
    # Nothing of ours is open: main() closes what it opened before it returns, and an interrupt
    # that escaped it came before its command began or after it ended. (A signal meanwhile raises
    # nothing more: app.signals, while an interrupt is being handled.) A plain exit can still end
    # as "killed by SIGINT" when the interrupt landed inside an import, so leave now.
    sys.stderr.write("robot-runtime: interrupted\n")
    sys.stderr.flush()
    os._exit(130)

if status == 130:
    # CPython kills a process with SIGINT at exit (status -2, not 130) once an interrupt has
    # passed through exec() of a string at any time, even one caught (dataclasses do that while a
    # module loads). main() has closed every device and file by now, and a stop signal is ignored
    # from its end on: flush and leave with 130.
    import logging

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away; nothing more to say to it
            pass
    os._exit(status)
sys.exit(status)
