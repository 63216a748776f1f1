"""Simulated backends: a documented world and devices that behave like the real ones.

``SimWorld`` holds the nest (stationary or moving, with its pause rule), optional walls and the
sound field with its noise. ``SimBase`` drives a unicycle through it with a bumper at the walls
and the nest, ``SimMicrophone`` samples the field at the robot's pose, ``SimSpeaker`` scales the
field with its volume. Given the same seed, a run is the same run.
"""
