# The nest robot: a TurtleBot2 with a speaker pointing up into a cone, playing white noise.
# Stationary by default; for the paper's moving-nest validation set motion: line and
# speed_fraction: 0.125 (it then drives 10 m at 0.125 x 0.1 m/s, pausing while its bumper is pressed).
robot:
  name: nest
  speed_m_s: 0.1            # the explorers' v_r; the nest moves at speed_fraction * this
control:
  threshold_level: 180
  turn_mode: rotate
nest:
  motion: stationary        # stationary | line | sweep
  start_xy_m: [0.0, 0.0]
  heading_deg: 0
  speed_fraction: 0.0
  line_length_m: 10
  volume: 1.0
backends:
  base: {backend: kobuki, port: /dev/kobuki}
  speaker: {backend: sounddevice}
run:
  duration_s: 600
  clock: wall
