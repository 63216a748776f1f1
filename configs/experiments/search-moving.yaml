# The paper's experiment 4 (docs/model.md): 100 targets in a 100 m x 100 m square; the nest sweeps it (vertical
# lanes, then horizontal, inset d_c; lanes 18 m apart, inferred: see the note). Bounded (square wall) and Unbounded have a
# stationary nest at the centre and no chemotaxis.
name: search-moving
title: Targets found with a sweeping nest (100 targets in 100 m x 100 m, d_c = 12 m, M = 6, D = 1000)
report: search
reps: 200  # the paper ran 30; 200 make the report the model's mean (the joint fidelity study's runs)
notes:
  - >-
    Inferred, not stated by the paper: robots whose heading diffuses by 0.35 rad/sqrt(s) while
    driving (robot.motion.heading_noise_rad_per_sqrt_s) and whose level gives a block mean as noisy
    as sigma = 0.02 per sample (sound_model.sigma; the paper measured 0.06 on its hardware), and a
    nest whose sweep lanes are 18 m apart (nest.sweep_lane_spacing_m; five vertical lanes, a first
    pass of 432 m, where 2 d_c = 24 m gives four and 360 m); a square has no radius, so its targets
    stay uniform over the area: one simulated robot chosen on all three of the paper's simulated
    tables at once (containment, stationary search, moving search), the set-up with the best worst
    case of the joint fidelity study. How close each table comes, and which cells miss:
    docs/model.md, section "The inferred simulation set-up", and docs/fidelity.md.
snapshot_cell: 3   # the run shown in the snapshots: v_n = 0.125
times_s: [2000, 4000, 6000, 8000, 10000]
base:
  swarm:
    duration_s: 10000
    distances_m: [12]
    targets: {count: 100, area: rectangle, min_xy_m: [0, 0], max_xy_m: [100, 100]}
  control: {work_area_radius_m: 12, multiplier_M: 6, divisor_D: 1000}
  nest: {motion: sweep, sweep_min_xy_m: [0, 0], sweep_max_xy_m: [100, 100],
         sweep_lane_spacing_m: 18}                     # inferred (notes)
  robot: {motion: {heading_noise_rad_per_sqrt_s: 0.35}}   # inferred (notes); a square has no radius to place by
  sound_model: {sigma: 0.02}                             # inferred (notes)
axes:
  - name: case
    values:
      - {value: Bounded, set: {nest.motion: stationary, nest.start_xy_m: [50, 50], world.walls.kind: rectangle,
                               world.walls.min_xy_m: [0, 0], world.walls.max_xy_m: [100, 100],
                               control.multiplier_M: 1, control.divisor_D: 1}}
      - {value: Unbounded, set: {nest.motion: stationary, nest.start_xy_m: [50, 50], control.multiplier_M: 1,
                                 control.divisor_D: 1}}
      - {value: "v_n = 0.1", set: {nest.speed_fraction: 0.1}}
      - {value: "v_n = 0.125", set: {nest.speed_fraction: 0.125}}
      - {value: "v_n = 0.167", set: {nest.speed_fraction: 0.167}}
      - {value: "v_n = 0.25", set: {nest.speed_fraction: 0.25}}
paper:
  Bounded: [35.1, 56.0, 69.0, 78.6, 86.1]
  Unbounded: [21.3, 27.0, 31.4, 34.3, 36.9]
  "v_n = 0.1": [17.9, 34.8, 51.7, 72.5, 80.8]
  "v_n = 0.125": [19.3, 38.9, 57.9, 71.3, 78.4]
  "v_n = 0.167": [22.9, 45.2, 61.9, 72.4, 79.1]
  "v_n = 0.25": [21.9, 41.3, 55.2, 62.8, 70.9]
