"""``python -m robot_runtime`` is the same as the ``robot-runtime`` console script."""

import sys

from robot_runtime.cli import main

sys.exit(main())
