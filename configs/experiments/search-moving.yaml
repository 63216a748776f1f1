# PAPER.md experiment 4: 100 targets in a 100 m x 100 m square; the nest sweeps it (vertical
# lanes, then horizontal, lanes 2 d_c apart, inset d_c). Bounded (square wall) and Unbounded have a
# stationary nest at the centre and no chemotaxis.
name: search-moving
title: Targets found with a sweeping nest (100 targets in 100 m x 100 m, d_c = 12 m, M = 6, D = 1000)
report: search
reps: 30
snapshot_cell: 3   # the run shown in the snapshots: v_n = 0.125
times_s: [2000, 4000, 6000, 8000, 10000]
base:
  duration_s: 10000
  distances_m: [12]
  control: {work_area_radius_m: 12, multiplier_m: 6, divisor_d: 1000}
  nest: {path: sweep, area_min: [0, 0], area_max: [100, 100]}
  targets: {count: 100, area: rectangle, min_xy: [0, 0], max_xy: [100, 100]}
axes:
  - name: case
    values:
      - {value: Bounded, set: {nest.path: stationary, nest.position: [50, 50], wall.kind: rectangle,
                               wall.min_xy: [0, 0], wall.max_xy: [100, 100], control.multiplier_m: 1,
                               control.divisor_d: 1}}
      - {value: Unbounded, set: {nest.path: stationary, nest.position: [50, 50], control.multiplier_m: 1,
                                 control.divisor_d: 1}}
      - {value: "v_n = 0.1", set: {nest.speed_fraction: 0.1}}
      - {value: "v_n = 0.125", set: {nest.speed_fraction: 0.125}}
      - {value: "v_n = 0.167", set: {nest.speed_fraction: 0.167}}
      - {value: "v_n = 0.25", set: {nest.speed_fraction: 0.25}}
