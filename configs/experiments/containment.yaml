# The paper's experiment 1 (docs/model.md, "The experiments"): containment around a stationary nest.
# Statistic: robots within d_r of the nest, averaged over the run, then over the repetitions.
name: containment
title: Containment around a stationary nest (M = 10, D = 1000, 1500 s)
report: containment
reps: 30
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
base:
  swarm: {duration_s: 1500, distances_m: [6, 8, 10, 12, 14, 16, 18, 20, 22]}
  control: {multiplier_M: 10, divisor_D: 1000}
  robot: {motion: {heading_noise_rad_per_sqrt_s: 0.35}}   # inferred (notes)
  sound_model: {sigma: 0.02}                             # inferred (notes)
axes:
  - name: dc
    key: control.work_area_radius_m
    values: [6, 8, 10, 12, 14]
paper:
  # rows d_r = 6 ... 22, columns d_c = 6 ... 14 (null where d_r < d_c)
  mean:
    - [4.4, null, null, null, null]
    - [7.9, 5.3, null, null, null]
    - [9.4, 8.3, 6.0, null, null]
    - [9.8, 9.5, 8.6, 6.5, null]
    - [10.0, 9.8, 9.6, 8.8, 6.7]
    - [10.0, 10.0, 9.9, 9.7, 8.7]
    - [10.0, 10.0, 10.0, 9.9, 9.6]
    - [10.0, 10.0, 10.0, 10.0, 9.9]
    - [10.0, 10.0, 10.0, 10.0, 10.0]
