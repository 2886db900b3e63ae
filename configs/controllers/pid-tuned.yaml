# pid-tuned: the PID cascade's gains found by `gcs train` (gcs/tune.py: the ES over the
# training scenarios of configs/train/scenarios.yaml, seed 0, the same budget and margin
# constraint as the fuzzy-neural controller). Regenerate with `gcs train`.
onboard:
  rate_hz: 250.0
  position:
    kp_horizontal_1_s: 0.9
    kp_vertical_1_s: 2.0
    max_horizontal_speed_mps: 18.0
    max_climb_mps: 3.0
    max_descent_mps: 2.0
  velocity:
    kp_horizontal_1_s: 3.0
    ki_horizontal_1_s2: 0.3
    kp_vertical_1_s: 8.0
    ki_vertical_1_s2: 8.0
    max_integral_horizontal_mps2: 3.0
    max_integral_vertical_mps2: 4.0
    max_integrated_error_horizontal_mps: 0.1
    max_integrated_error_vertical_mps: 0.3
    max_tilt_deg: 28.0
    drag_feedforward: 1.0
    min_thrust_fraction_of_weight: 0.2
    max_thrust_fraction_of_max: 0.9
  attitude:
    kp_roll_pitch_1_s: 8.0
    kp_yaw_1_s: 3.0
    max_rate_roll_pitch_deg_s: 220.0
    max_rate_yaw_deg_s: 90.0
  rate:
    kp_roll_pitch_1_s: 25.0
    ki_roll_pitch_1_s2: 50.0
    kd_roll_pitch: 0.0
    kp_yaw_1_s: 10.0
    ki_yaw_1_s2: 10.0
    kd_yaw: 0.0
    max_integral_rad_s2: 20.0
    derivative_cutoff_hz: 30.0
  motor:
    lag_compensation: true
    closed_loop_time_constant_s: 0.03
    use_measured_speed: true
offboard_motors:
  rate_hz: 50.0
  position:
    kp_horizontal_1_s: 0.7633966346288744
    kp_vertical_1_s: 1.2374866889717877
    max_horizontal_speed_mps: 18.0
    max_climb_mps: 2.0
    max_descent_mps: 1.5
  velocity:
    kp_horizontal_1_s: 2.010438595648597
    ki_horizontal_1_s2: 0.10706416981097505
    kp_vertical_1_s: 4.018216777867567
    ki_vertical_1_s2: 1.3702156957891978
    max_integral_horizontal_mps2: 3.0
    max_integral_vertical_mps2: 4.0
    max_integrated_error_horizontal_mps: 0.10776548437742561
    max_integrated_error_vertical_mps: 0.3
    max_tilt_deg: 28.0
    drag_feedforward: 1.0
    min_thrust_fraction_of_weight: 0.2
    max_thrust_fraction_of_max: 0.9
  attitude:
    kp_roll_pitch_1_s: 2.977111496860372
    kp_yaw_1_s: 1.0
    max_rate_roll_pitch_deg_s: 120.0
    max_rate_yaw_deg_s: 60.0
  rate:
    kp_roll_pitch_1_s: 7.685220526801171
    ki_roll_pitch_1_s2: 1.5263988785143556
    kd_roll_pitch: 0.05
    kp_yaw_1_s: 3.0
    ki_yaw_1_s2: 1.0
    kd_yaw: 0.0
    max_integral_rad_s2: 10.0
    derivative_cutoff_hz: 8.0
  motor:
    lag_compensation: true
    closed_loop_time_constant_s: 0.04
    use_measured_speed: false
offboard_attitude:
  rate_hz: 50.0
  position:
    kp_horizontal_1_s: 0.7633966346288744
    kp_vertical_1_s: 1.2374866889717877
    max_horizontal_speed_mps: 18.0
    max_climb_mps: 2.0
    max_descent_mps: 1.5
  velocity:
    kp_horizontal_1_s: 2.010438595648597
    ki_horizontal_1_s2: 0.10706416981097505
    kp_vertical_1_s: 4.018216777867567
    ki_vertical_1_s2: 1.3702156957891978
    max_integral_horizontal_mps2: 3.0
    max_integral_vertical_mps2: 4.0
    max_integrated_error_horizontal_mps: 0.10776548437742561
    max_integrated_error_vertical_mps: 0.3
    max_tilt_deg: 28.0
    drag_feedforward: 1.0
    min_thrust_fraction_of_weight: 0.2
    max_thrust_fraction_of_max: 0.9
  attitude: null
  rate: null
  motor: null
