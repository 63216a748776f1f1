# The real explorer: TurtleBot2 (Kobuki base over USB serial) with one microphone.
# The paper's hardware setting: v_r = 0.1 m/s, M = 6, D = 1000, A_th = 180, turns rotated in place.
# A_th is a level on YOUR microphone's scale: calibrate first (docs/calibration.md) and put the fitted
# model below (sound_model: {include: ../sound_model.yaml}) and `robot-runtime calibrate threshold`'s
# answer in threshold_level.
robot:
  name: explorer
  speed_m_s: 0.1
  radius_m: 0.176
control:
  multiplier_M: 6
  divisor_D: 1000
  threshold_level: 180      # A_th (about d_c = 0.54 m with the paper's model)
  turn_mode: rotate
  turn_rate_rad_s: 3.14159
  stale_sample_s: 0.5
sound_model:
  A0: 140.5193
  alpha_per_m: 0.1193
  Ae: 48.1824
  sigma: 0.06
backends:
  base: {backend: kobuki, port: /dev/kobuki}
  microphone: {backend: sounddevice}
run:
  duration_s: 600
  clock: wall
