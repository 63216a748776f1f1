# The paper's experiment 2 (docs/model.md): M and D heat maps, d_c = 10 m. A moving nest drives 100 m in a straight
# line (the run lasts as long as that takes at full speed); a stationary nest runs 1500 s.
# The paper does not list its grid; this is the project's default grid (docs/model.md, defaults where the paper is silent).
name: heatmap
title: Robots within d_r = 10 and 16 m over M x D, for v_n = 0, 0.125, 0.25 (d_c = 10 m)
report: heatmap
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
snapshot_cell: 47  # the run shown in the snapshots: v_n = 0.125, M = 6, D = 1000
base:
  swarm: {duration_s: 1500, distances_m: [10, 16]}
  control: {work_area_radius_m: 10}
  nest: {line_length_m: 100, heading_deg: 0}
  robot: {motion: {heading_noise_rad_per_sqrt_s: 0.35}}   # inferred (notes)
  sound_model: {sigma: 0.02}                             # inferred (notes)
axes:
  - name: vn
    values:
      - {value: 0, set: {nest.motion: stationary}}
      - {value: 0.125, set: {nest.motion: line, nest.speed_fraction: 0.125, swarm.duration_s: null}}
      - {value: 0.25, set: {nest.motion: line, nest.speed_fraction: 0.25, swarm.duration_s: null}}
  - name: M
    key: control.multiplier_M
    values: [1, 2, 4, 6, 8, 10, 20, 50]
  - name: D
    key: control.divisor_D
    values: [1, 10, 100, 1000]
paper:
  # The paper gives the heat maps as figures without a table; its claims about their shape, stated on the figure.
  claims:
    - "Larger M holds more robots, up to about M = 10; M = 50 is worse."
    - "Larger D helps a little."
    - "Faster nests lose more robots and prefer smaller M."
