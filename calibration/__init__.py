"""Calibration: record the walk-in experiment and fit the sound model A(d) = A0 exp(-alpha d) + Ae."""
