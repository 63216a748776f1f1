# The fidelity study (docs/fidelity.md): the paper's stationary-search and containment tables under
# each modelling choice the paper leaves open, one at a time and combined, and the sensitivity of
# the moving-nest search to the same choices and to the sweep geometry.
# Rerun: python scripts/fidelity_study.py --out results/fidelity
scored: [search-stationary, containment]
fit: search-stationary
moving: search-moving
reps: 200           # = search-stationary.yaml's reps: these are the runs of `reproduce search-stationary`
moving_reps: 10     # sensitivity only: nothing is fitted to the moving-nest search
seed: 1
containment_limit: 0.75

# Every open choice at its physically plain value: the variants start from here, whatever the
# experiment files say (the paper-reproduction files carry the fitted combination).
plain:
  swarm.targets.placement: uniform-area
  swarm.targets.radius_exponent: null
  robot.motion.heading_noise_rad_per_sqrt_s: 0.0
  robot.motion.speed_noise_rel: 0.0
  robot.motion.max_linear_accel_m_s2: null
  robot.motion.max_angular_accel_rad_s2: null
  sound_model.sigma: 0.06
  nest.sweep_lane_spacing_m: null   # 2 d_c

variants:
  - {group: baseline, label: plain, set: {}}
  - {group: placement, label: uniform-radius targets, set: {swarm.targets.placement: uniform-radius},
     skip: [search-moving]}
  - {group: placement, label: "radial-power targets, p = 0.9",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.9}, skip: [search-moving]}
  - {group: heading noise, label: "0.1 rad/sqrt(s)", set: {robot.motion.heading_noise_rad_per_sqrt_s: 0.1}}
  - {group: heading noise, label: "0.2 rad/sqrt(s)", set: {robot.motion.heading_noise_rad_per_sqrt_s: 0.2}}
  - {group: heading noise, label: "0.3 rad/sqrt(s)", set: {robot.motion.heading_noise_rad_per_sqrt_s: 0.3}}
  - {group: heading noise, label: "0.5 rad/sqrt(s)", set: {robot.motion.heading_noise_rad_per_sqrt_s: 0.5}}
  - {group: heading noise, label: "0.8 rad/sqrt(s)", set: {robot.motion.heading_noise_rad_per_sqrt_s: 0.8}}
  - {group: speed noise, label: "10 % per step", set: {robot.motion.speed_noise_rel: 0.1}}
  - {group: speed noise, label: "30 % per step", set: {robot.motion.speed_noise_rel: 0.3}}
  - {group: acceleration, label: "linear 1.0 m/s^2 (instant turns)", set: {robot.motion.max_linear_accel_m_s2: 1.0}}
  - {group: acceleration, label: "linear 0.3 m/s^2 (instant turns)", set: {robot.motion.max_linear_accel_m_s2: 0.3}}
  # A Kobuki velocity smoother's example limits: 0.3 m/s^2 and 3.5 rad/s^2 (angular limits need rotate turns).
  - {group: acceleration, label: "Kobuki: rotate pi rad/s, 0.3 m/s^2, 3.5 rad/s^2",
     set: {control.turn_mode: rotate, robot.motion.max_linear_accel_m_s2: 0.3,
           robot.motion.max_angular_accel_rad_s2: 3.5}}
  - {group: acceleration, label: "rotate pi rad/s, 3.5 rad/s^2 only",
     set: {control.turn_mode: rotate, robot.motion.max_angular_accel_rad_s2: 3.5}}
  - {group: start, label: "0 to 0.5 m", set: {world.start_distance_m: [0.0, 0.5]}}
  - {group: start, label: "0.5 to 6 m", set: {world.start_distance_m: [0.5, 6.0]}}
  - {group: start, label: "3 to 6 m", set: {world.start_distance_m: [3.0, 6.0]}}
  - {group: turn mode, label: "rotate at pi rad/s", set: {control.turn_mode: rotate}}
  - {group: turn mode, label: "rotate at 1.5 rad/s", set: {control.turn_mode: rotate, control.turn_rate_rad_s: 1.5}}
  - {group: sensor noise, label: "sigma = 0", set: {sound_model.sigma: 0.0}}
  - {group: sensor noise, label: "sigma = 0.03", set: {sound_model.sigma: 0.03}}
  # Samples behind one block mean (block = 40 control steps = 1 s): k level samples per control
  # step average into one, so the block mean's noise is that of sigma / sqrt(k) per step
  # (160 samples, a 160 Hz level, is sigma = 0.03 above).
  - {group: samples per block, label: "10 (10 Hz level)", set: {sound_model.sigma: 0.12}}
  - {group: samples per block, label: "20 (20 Hz level)", set: {sound_model.sigma: 0.0849}}
  - {group: samples per block, label: "400 (400 Hz level)", set: {sound_model.sigma: 0.019}}
  # The sweep geometry of the moving nest (d_c = 12 m there: lanes 24 m apart, inset 12 m).
  - {group: sweep geometry, label: "lanes 18 m apart", set: {nest.sweep_lane_spacing_m: 18.0},
     skip: [search-stationary, containment]}
  - {group: sweep geometry, label: "lanes 36 m apart", set: {nest.sweep_lane_spacing_m: 36.0},
     skip: [search-stationary, containment]}
  - {group: sweep geometry, label: "inset 6 m", set: {nest.sweep_inset_m: 6.0}, skip: [search-stationary, containment]}
  - {group: sweep geometry, label: "inset 18 m", set: {nest.sweep_inset_m: 18.0},
     skip: [search-stationary, containment]}
  - {group: pause region, label: "d_n = 0", set: {nest.pause_distance_m: 0.0}, skip: [search-stationary, containment]}
  - {group: pause region, label: "d_n = 0.5 m", set: {nest.pause_distance_m: 0.5},
     skip: [search-stationary, containment]}

# Candidates for the best fit of the stationary-search table: the two open choices that move it
# most, the radial law of the targets (r = R u^p; p = 1 is uniform in radius, the largest single
# effect, 0.5 uniform over the area) and the heading noise that brings Unbounded up without
# spoiling the chemotaxis rows. Sensor noise stays at the paper's fitted sigma = 0.06 (a measured
# value, not an open choice; the one-at-a-time rows show what it would change).
grid_fixed: {swarm.targets.placement: radial-power, sound_model.sigma: 0.06}
grid:
  robot.motion.heading_noise_rad_per_sqrt_s: [0.3, 0.35, 0.4]
  swarm.targets.radius_exponent: [0.8, 0.85, 0.9, 0.95, 1.0]

# The joint study (scripts/fidelity_study.py --joint): whole set-ups, each scored against all
# three of the paper's tables at once, with the limits a set-up must meet in each (largest
# |ours - paper| per cell, and the mean over the moving-nest table). Candidates are set on top of
# `plain`; the first is the set-up the reproduction files used before this study (fitted to the
# stationary-search table alone). Each candidate is written to OUT/joint/ as it completes.
joint_scored: [containment, search-stationary, search-moving]
joint_reps: 20
limits:
  containment: {max: 0.75}
  search-stationary: {max: 3.0}
  search-moving: {max: 5.0, mean: 2.5}
joint:
  - {group: stationary fit, label: "heading 0.35, p = 0.85, sigma 0.06",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35}}
  # One choice at a time on top of it: the sensor noise behind a block mean (sigma is the
  # per-sample noise; k samples per control step would act as sigma / sqrt(k)), the sweep's lane
  # spacing, what the nest does at the end of its first pass, and the heading noise.
  - {group: sensor noise, label: "stationary fit, sigma 0.03",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.03}}
  - {group: sensor noise, label: "stationary fit, sigma 0.02",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.02}}
  - {group: sweep geometry, label: "stationary fit, lanes 18 m apart",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, nest.sweep_lane_spacing_m: 18.0}}
  - {group: end of sweep, label: "stationary fit, nest stops after one pass",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, nest.sweep_passes: 1}}
  - {group: heading noise, label: "stationary fit, heading 0.25",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.25}}
  # Combined: a quieter block mean with denser lanes.
  - {group: combined, label: "sigma 0.03, lanes 18 m",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.03, nest.sweep_lane_spacing_m: 18.0}}
  - {group: combined, label: "sigma 0.02, lanes 18 m",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.02, nest.sweep_lane_spacing_m: 18.0}}
  # Lanes 15 m apart make the first (vertical) pass 525 m long (six lanes), lanes 12 m 576 m
  # (seven); the default 24 m makes it 360 m.
  - {group: combined, label: "sigma 0.03, lanes 15 m",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.03, nest.sweep_lane_spacing_m: 15.0}}
  - {group: combined, label: "sigma 0.03, lanes 12 m",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.03, nest.sweep_lane_spacing_m: 12.0}}
  - {group: combined, label: "sigma 0.02, lanes 15 m",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.35, sound_model.sigma: 0.02, nest.sweep_lane_spacing_m: 15.0}}
  - {group: combined, label: "sigma 0.03, lanes 15 m, heading 0.3",
     set: {swarm.targets.placement: radial-power, swarm.targets.radius_exponent: 0.85,
           robot.motion.heading_noise_rad_per_sqrt_s: 0.3, sound_model.sigma: 0.03, nest.sweep_lane_spacing_m: 15.0}}
