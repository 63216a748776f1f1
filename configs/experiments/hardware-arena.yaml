# PAPER.md experiment 5 in simulation: one explorer (v_r = 0.1 m/s) and the nest in the 3 m x 6.4 m
# walled arena, A_th = 180 (d_c about 0.54 m), M = 6, D = 1000, 600 s (the paper ran 5 runs).
# "moving corridor": the nest drives 10 m at v_n = 0.125 down a 3 m wide corridor; the open end is
# modelled as a corridor long enough never to be reached.
name: hardware-arena
title: Hardware arena in simulation (one explorer, v_r = 0.1 m/s, A_th = 180)
report: distance
reps: 30
snapshot_cell: 1   # the run shown in the snapshots: the moving corridor
window_s: 100
base:
  duration_s: 600
  distances_m: [0.5, 1.0, 1.5, 2.0, 3.0]
  robots: {count: 1, speed_m_s: 0.1, start_min_m: 0.5, start_max_m: 1.2}
  control: {multiplier_m: 6, divisor_d: 1000, threshold_level: 180, work_area_radius_m: 0.54}
  wall: {kind: rectangle, min_xy: [-1.5, -3.2], max_xy: [1.5, 3.2]}
axes:
  - name: case
    values:
      - {value: stationary, set: {}}
      - {value: moving corridor, set: {duration_s: null, nest.path: line, nest.position: [0, -2],
                                       nest.line_heading_deg: 90, nest.line_length_m: 10,
                                       nest.speed_fraction: 0.125, wall.min_xy: [-1.5, -3.2],
                                       wall.max_xy: [1.5, 60]}}
paper:
  stationary: [0.9, 1.2]
