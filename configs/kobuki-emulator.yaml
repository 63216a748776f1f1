# The simulated setting of configs/sim.yaml, but driving a Kobuki base over its serial protocol:
# the Kobuki firmware emulator (or a real base on blocks) with the simulated microphone. The
# emulator's odometry, placed at the world's start pose, feeds the simulated sound field, so the
# whole hardware path except audio runs. Start the emulator first and pass its port:
#   robot-runtime kobuki emulate --link /tmp/kobuki &
#   robot-runtime run --config configs/kobuki-emulator.yaml --set backends.base.port=/tmp/kobuki
robot:
  name: explorer
  speed_m_s: 0.605          # v_r
  radius_m: 0.176
control:
  rate_hz: 40               # dt = 0.025 s
  block_size: 40
  base_turn_probability: 0.0025
  multiplier_M: 10
  divisor_D: 1000
  work_area_radius_m: 10
  turn_mode: rotate         # a real base turns in place at turn_rate_rad_s
  turn_rate_rad_s: 3.14159
  turn_angle_mean_deg: 180
  turn_angle_std_deg: 90
  stale_sample_s: 0.5
sound_model:
  A0: 140.5193
  alpha_per_m: 0.1193
  Ae: 48.1824
  sigma: 0.06
nest:
  motion: stationary
  start_xy_m: [0.0, 0.0]
  speed_fraction: 0.0
  pause_distance_m: 0.1
world:
  walls: {kind: none}
  start_distance_m: [0.5, 3.0]
backends:
  base: {backend: kobuki, port: /dev/kobuki, dead_man_s: 0.6}
  microphone: {backend: sim}
  speaker: {backend: sim}
run:
  duration_s: 600
  clock: wall               # the base lives in real time
  seed: 0
