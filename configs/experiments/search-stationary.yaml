# The paper's experiment 3 (docs/model.md): 100 targets uniform in a disc of 14 m around a stationary nest.
# Bounded: circular wall at 14 m, no chemotaxis; Unbounded: no wall, no chemotaxis.
name: search-stationary
title: Targets found around a stationary nest (100 targets in a 14 m disc)
report: search
reps: 200  # the paper ran 30; 200 make our side of each comparison about 2.6 times less noisy (fidelity study)
notes:
  - >-
    Inferred, not stated by the paper: robots whose heading diffuses by 0.35 rad/sqrt(s) while
    driving (robot.motion.heading_noise_rad_per_sqrt_s) and whose level gives a block mean as noisy
    as sigma = 0.02 per sample (sound_model.sigma; the paper measured 0.06 on its hardware), with
    targets that lie in a disc placed by r = R u^0.85 (swarm.targets.placement: radial-power,
    radius_exponent 0.85; 0.5 would be uniform over the area, 1 uniform in radius): one
    simulated robot chosen on all three of the paper's simulated tables at once (containment,
    stationary search, moving search), the set-up with the best worst case of the joint fidelity
    study. How close each table comes, and which cells miss: docs/model.md, section "The inferred
    simulation set-up", and docs/fidelity.md.
snapshot_cell: 3   # the run shown in the snapshots: d_c = 12
times_s: [200, 400, 600, 800, 1000]
base:
  swarm:
    duration_s: 1000
    distances_m: [14]
    targets: {count: 100, area: circle, center_xy_m: [0, 0], radius_m: 14,
              placement: radial-power, radius_exponent: 0.85}  # inferred (notes)
  control: {multiplier_M: 10, divisor_D: 1000}
  robot: {motion: {heading_noise_rad_per_sqrt_s: 0.35}}   # inferred (notes)
  sound_model: {sigma: 0.02}                             # inferred (notes)
axes:
  - name: case
    values:
      - {value: Bounded, set: {world.walls.kind: circle, world.walls.radius_m: 14, control.multiplier_M: 1,
                               control.divisor_D: 1}}
      - {value: Unbounded, set: {control.multiplier_M: 1, control.divisor_D: 1}}
      - {value: "d_c = 10", set: {control.work_area_radius_m: 10}}
      - {value: "d_c = 12", set: {control.work_area_radius_m: 12}}
      - {value: "d_c = 14", set: {control.work_area_radius_m: 14}}
paper:
  Bounded: [49.4, 71.2, 84.5, 91.2, 95.2]
  Unbounded: [34.0, 39.0, 43.9, 47.0, 50.5]
  "d_c = 10": [49.2, 69.1, 79.3, 85.5, 88.7]
  "d_c = 12": [46.7, 68.3, 81.1, 88.4, 93.5]
  "d_c = 14": [45.3, 64.7, 77.0, 85.7, 90.7]
