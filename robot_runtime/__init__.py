"""robot_runtime: the chemotaxis virtual fence for a swarm of TurtleBot2 robots.

Pure logic (sound model, controller, nest paths) lives in modules with no I/O; the control loop
joins it to the devices chosen in the configuration (see ``drivers``).
"""

__version__ = "0.2.0"
