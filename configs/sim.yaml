# The paper's simulated setting: one explorer near a stationary nest at the origin.
# Every key is optional (defaults in `robot-runtime config-keys`); this file states them anyway
# so it can be copied and edited.
robot:
  name: explorer
  speed_m_s: 0.605          # v_r
  radius_m: 0.176           # Kobuki simulation model's collision radius
control:
  rate_hz: 40               # dt = 0.025 s
  block_size: 40            # n: one block mean per second
  base_turn_probability: 0.0025   # P_b per step (0.1 turns/s)
  multiplier_M: 10
  divisor_D: 1000
  work_area_radius_m: 10    # d_c; or give threshold_level (A_th) instead
  turn_mode: instant        # instant (simulation) | rotate
  turn_rate_rad_s: 3.14159
  turn_angle_mean_deg: 180
  turn_angle_std_deg: 90
  stale_sample_s: 0.5
sound_model:                # the paper's fit; or `include: sound_model.yaml` from `calibrate fit`
  A0: 140.5193
  alpha_per_m: 0.1193
  Ae: 48.1824
  sigma: 0.06
nest:
  motion: stationary        # stationary | line | sweep
  start_xy_m: [0.0, 0.0]
  speed_fraction: 0.0       # v_n
  pause_distance_m: 0.1     # d_n
world:
  walls: {kind: none}       # none | circle | rectangle
  start_distance_m: [0.5, 3.0]
backends:
  base: {backend: sim}
  microphone: {backend: sim}
  speaker: {backend: sim}
run:
  duration_s: 600
  clock: sim                # sim: faster than real time; wall: real time
  seed: 0
